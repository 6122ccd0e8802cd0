"""Entry points of ``rpcl bench`` and ``rpcl bench check`` (parsed by ``rpcl.cli``).

::

    rpcl bench [--preset quick|paper|FILE.toml] [--backend local|ray] [--workers W]
               [--out DIR] [--address RAY_ADDRESS]
    rpcl bench --preset perf|perf-quick [--out DIR]   (benchmarks.perf: not a suite)
    rpcl bench check --against FILE [--results DIR | --out DIR]

``--preset`` defaults to ``quick`` and ``--out`` to ``results/<suite name>``. Re-running
the same command resumes: finished cells are read from ``DIR/results.sqlite``, unfinished
training cells continue from their checkpoints, and the report is rewritten.
"""

from __future__ import annotations

import shlex
import signal
import sys
from pathlib import Path
from typing import Any

from benchmarks.check import cli_check as _cli_check
from benchmarks.suite import load_suite

__all__ = ["cli_bench", "cli_check"]


def _command(args: Any, preset: str, out: Path, workers: int | None) -> str:
    parts = ["rpcl", "bench", "--preset", preset]
    backend = getattr(args, "backend", None) or "local"
    if backend != "local":
        parts += ["--backend", backend]
    if workers:
        parts += ["--workers", str(workers)]
    parts += ["--out", str(out)]
    return shlex.join(parts)


def cli_bench(args: Any) -> int:
    """Run a suite: ``args.preset``, ``args.backend``, ``args.workers``, ``args.out``
    (and optionally ``args.address`` for Ray). Returns 0 when every cell is done or its
    training diverged, 1 when some failed otherwise, 130 when interrupted by Ctrl-C and 143
    by SIGTERM."""
    preset = getattr(args, "preset", None) or "quick"
    # -- perf hook (benchmarks/perf/): not a suite, the performance figures ----------------
    if preset in ("perf", "perf-quick"):
        # Imported here, as the runner below: `rpcl bench check` then loads neither (the
        # runner and the figures pull in torch and matplotlib, ~2 s).
        from benchmarks.perf import main as perf_main

        out_perf = getattr(args, "out", None) or "results/perf"
        return perf_main(["--out", str(out_perf), *(["--quick"] if preset == "perf-quick" else [])])
    # -- end perf hook ---------------------------------------------------------------------
    suite = load_suite(preset)
    out = Path(getattr(args, "out", None) or f"results/{suite.name}")
    workers = getattr(args, "workers", None)
    from benchmarks.runner import run_suite

    stats = run_suite(
        suite,
        out,
        backend=getattr(args, "backend", None) or "local",
        workers=workers,
        address=getattr(args, "address", None),
        command=_command(args, preset, out, workers),
    )
    diverged = getattr(stats, "diverged", 0)
    print(
        f"rpcl bench: suite {suite.name!r}: {stats.done} cells run, {stats.skipped} already "
        f"stored, {stats.failed} failed ({diverged} of them diverged in training), "
        f"{stats.wall_time_s / 60:.1f} min; report {out / 'report.md'}"
    )
    if stats.interrupted:
        name = signal.Signals(stats.exit_code - 128).name
        print(
            f"rpcl bench: interrupted ({name}); run the same command again to resume",
            file=sys.stderr,
        )
        return stats.exit_code
    # A diverged training is a result (shown as "diverged" in the tables), not an error.
    return 1 if stats.failed - diverged else 0


def cli_check(args: Any) -> int:
    """``rpcl bench check --against FILE``: 0 when every expectation holds, else 1."""
    return _cli_check(args)
