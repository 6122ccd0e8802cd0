"""Run the perf sections and write ``perf.json`` and ``perf.md``."""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.perf.common import SECTIONS, TRAIN_EPISODES_TARGET
from benchmarks.perf.evaluation import eval_figures
from benchmarks.perf.hot_path import control_figures, hot_path_figures
from benchmarks.perf.scaling import memory_figures, suite_scaling
from benchmarks.perf.table import build_rows, format_table, markdown_report
from benchmarks.perf.throughput import throughput_figures
from benchmarks.perf.training import training_figures

_DESCRIPTION = "Performance figures of the harness, each against a limit measured in the same run."


def run_perf(
    out_dir: str | Path | None = None,
    quick: bool = False,
    sections: Sequence[str] = SECTIONS,
    sizes: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Measure every figure; write ``perf.json`` and ``perf.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir
        Where to write the files (nothing is written when None).
    quick
        Fewer training episodes (300, extrapolated and labelled so), shorter controller and
        scaling runs, one repeat less of the evaluation.
    sections
        Which of ``eval``, ``training``, ``hot_path``, ``control``, ``suite``, ``memory``.
    sizes
        Keyword arguments per section function, overriding the mode's (tests use tiny ones).

    Returns
    -------
    dict
        The figures by section, ``rows`` (the table), ``errors`` (a section that raised is
        recorded there and the others still run), machine information.
    """
    defaults: dict[str, dict[str, Any]] = {
        # 1000 x 1000 on the drone and the walker takes 10-40 min on a loaded 2-core machine
        # (one repeat): the quick mode uses their first 100 states (labelled in the table).
        "eval": {
            "episodes": {
                "cartpole": 1000,
                "crazyflie": 100 if quick else 1000,
                "walker": 100 if quick else 1000,
            },
            "repeats": {"cartpole": 2 if quick else 3, "crazyflie": 1, "walker": 1},
        },
        "training": (
            {"episodes": 300, "raw_steps": 50_000}
            if quick
            else {"episodes": TRAIN_EPISODES_TARGET, "profile_episodes": 1000}
        ),
        # The drone's paper budget (279 episodes, ~1 min) runs in both modes; the walker's
        # (2000 episodes, K = 200) only in the full mode, quick mode measures its throughput
        # on 30 episodes at K = 20.
        "throughput": {
            "runs": {
                "crazyflie": ("pi", 279, {}),
                "walker": ("gait", 30, {"reward_steps": 20})
                if quick
                else ("gait", 2000, {"reward_steps": 200}),
            },
        },
        "hot_path": {"steps": 10_000 if quick else 30_000},
        "control": {"mpc_states": 2 if quick else 5, "walker_steps": 300 if quick else 1000},
        "suite": {
            "cells": 4,
            "episodes": 200 if quick else 500,
            "eval_states": 100 if quick else 1000,
        },
        "memory": {"train_episodes": 100 if quick else 300},
    }
    for k, v in (sizes or {}).items():
        defaults[k] = {**defaults.get(k, {}), **v}
    functions: dict[str, Callable[..., dict[str, Any]]] = {
        "eval": eval_figures,
        "training": training_figures,
        "throughput": throughput_figures,
        "hot_path": hot_path_figures,
        "control": control_figures,
        "suite": suite_scaling,
        "memory": memory_figures,
    }
    unknown = sorted(set(sections) - set(functions))
    if unknown:
        raise ValueError(f"unknown perf section(s) {unknown}; choose from {list(functions)}")
    import mujoco
    import torch

    fig: dict[str, Any] = {
        "quick": quick,
        "machine": {
            "cpu_count": os.cpu_count(),
            "load_average_start": [round(x, 2) for x in os.getloadavg()],
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "torch": torch.__version__,
            "mujoco": mujoco.__version__,
        },
        "sizes": {k: defaults[k] for k in sections},
        "errors": {},
    }
    start = time.perf_counter()
    for name in sections:
        t = time.perf_counter()
        print(f"[perf] {name} ...", file=sys.stderr, flush=True)
        try:
            fig[name] = functions[name](**defaults[name])
        except Exception as exc:
            fig["errors"][name] = f"{type(exc).__name__}: {exc}"
        print(f"[perf] {name}: {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
    fig["wall_time_s"] = time.perf_counter() - start
    fig["machine"]["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    fig["machine"]["max_rss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    fig["rows"] = build_rows(fig)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "perf.json").write_text(json.dumps(fig, indent=1, default=_json_default))
        (out / "perf.md").write_text(markdown_report(fig, fig["rows"]))
    return fig


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.perf [--out DIR] [--quick] [--only SECTIONS]``; 1 when a
    section raised, 2 on an unknown section."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.perf", description=_DESCRIPTION)
    parser.add_argument("--out", default=None, help="write perf.json and perf.md here")
    parser.add_argument("--quick", action="store_true", help="fewer episodes (extrapolated)")
    parser.add_argument("--only", default=None, help=f"comma-separated subset of {SECTIONS}")
    args = parser.parse_args(argv)
    sections = SECTIONS if not args.only else tuple(s.strip() for s in args.only.split(","))
    try:
        fig = run_perf(args.out, quick=args.quick, sections=sections)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_table(fig["rows"]))
    if args.out:
        print(f"\nwritten: {Path(args.out) / 'perf.json'}, {Path(args.out) / 'perf.md'}")
    return 1 if fig["errors"] else 0
