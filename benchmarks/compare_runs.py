"""Paired comparison of ``rpcl eval --json`` records: one policy against others, state by
state, on the same initial states. The measurements of docs/protocol.md, "Policy learners",
that compare single runs outside a suite (the suite's own verdict is ``benchmarks.verdict``).

``python -m benchmarks.compare_runs NAME=FILE[,FILE ...] NAME=FILE[,FILE ...] ...`` reads
each ``FILE`` (written by ``rpcl eval ROBOT --policy P --json FILE``; several files for one
name are its seeds, paired in the order given) and prints a markdown table: per name, the
mean ± standard deviation of the score over every (seed, state), the success rate, for the
walker the share of episodes that walked (:func:`benchmarks.measure_policy_learners.walked`),
and for every name after the first the first's mean paired difference with its 95 %
two-stage bootstrap interval (seeds, then states: as the verdict's "RPCL beats it?",
:func:`benchmarks.verdict.beats`) and the first's win / tie / loss share. Positive
differences mean the first is better, whichever way the task's score points.

Records pair when they score the same robot from the same initial states: a reward version
(``walker-fallcost``) or the termination-free version (``-absorbing``) of a task is scored
as the task is (robots/README.md), so their records pair with the task's.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.measure_policy_learners import walked
from benchmarks.stats import DEFAULT_REPS, hierarchical_bootstrap_ci
from benchmarks.tabular import markdown_table
from robots import load_task
from robots.base import states_hash


@dataclass
class Entry:
    """One named policy: its records' per-state arrays, one row per seed (file)."""

    name: str
    robot: str
    initial_states: str  # the hash of the states, keyed by the robot's name
    scored: tuple[str, str, str]  # what its scores pair by (:func:`scored_on`)
    higher_is_better: bool
    scores: np.ndarray  # (S, N)
    success: np.ndarray  # (S, N)
    final_states: np.ndarray  # (S, N, state dim)


def load_entry(spec: str) -> Entry:
    """``NAME=FILE[,FILE ...]`` as an :class:`Entry`; files of one name must share the robot
    and the initial states."""
    name, sep, files = spec.partition("=")
    if not sep or not name or not files:
        raise ValueError(f"{spec!r}: expected NAME=FILE[,FILE ...]")
    paths = files.split(",")
    records = []
    for file in paths:
        try:
            records.append(json.loads(Path(file).read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{file}: not a readable `rpcl eval --json` record ({exc})") from exc
        missing = {"robot", "initial_states", "scores", "success", "final_states"} - set(
            records[-1]
        )
        if missing:
            raise ValueError(f"{file}: not an `rpcl eval --json` record (no {sorted(missing)})")
    first = records[0]
    scored = scored_on(first["robot"], first["initial_states"])
    for file, r in zip(paths[1:], records[1:], strict=True):
        if scored_on(r["robot"], r["initial_states"]) != scored:
            raise ValueError(f"{file}: another robot or other initial states than {name}'s first")
    return Entry(
        name=name,
        robot=first["robot"],
        initial_states=first["initial_states"],
        scored=scored,
        higher_is_better=bool(first["higher_is_better"]),
        scores=np.array([r["scores"] for r in records], dtype=np.float64),
        success=np.array([r["success"] for r in records], dtype=bool),
        final_states=np.array([r["final_states"] for r in records], dtype=np.float64),
    )


def scored_on(task_id: str, initial_states: str) -> tuple[str, str, str]:
    """What a record's scores are paired by: the robot, its action variant and the initial
    states; not the reward version or the termination-free suffix, which score the same."""
    task = load_task(task_id)
    return task.name, task.variant, initial_states


def entry_walked(entry: Entry) -> np.ndarray | None:
    """Per (seed, state): went ``WALK_M`` forward and stayed up (the walker only), else None;
    a walker's success is that it did not fall."""
    task = load_task(entry.robot)
    if task.name != "walker":
        return None
    states = task.evaluation_states(entry.scores.shape[1])
    if states_hash(task.name, states) != entry.initial_states:
        raise ValueError(f"{entry.name}: its initial states are not the evaluation set's first N")
    return walked(task, states, entry.final_states, entry.success)


def compare_rows(entries: list[Entry], reps: int = DEFAULT_REPS) -> tuple[list[str], list[list]]:
    """Header and rows of the comparison table (see the module docstring)."""
    base = entries[0]
    for e in entries[1:]:
        if e.scored != base.scored:
            raise ValueError(f"{e.name}: another robot or other initial states than {base.name}")
    S, N = base.scores.shape
    walk = [entry_walked(e) for e in entries]
    header = ["policy", "seeds × states", "score mean ± sd", "success"]
    header += ["walked ≥ 5 m"] if walk[0] is not None else []
    header += [f"{base.name} − it [95 % CI]", f"{base.name} win / tie / loss"]
    rows = []
    for e, w in zip(entries, walk, strict=True):
        row = [
            e.name,
            f"{e.scores.shape[0]} × {e.scores.shape[1]}",
            f"{e.scores.mean():.4g} ± {e.scores.std():.3g}",
            f"{100 * e.success.mean():.1f} %",
        ]
        row += [] if w is None else [f"{100 * w.mean():.1f} %"]
        if e is base:
            rows.append([*row, "", ""])
            continue
        # A deterministic demonstrator is one record; it pairs with every seed of the base.
        other = np.broadcast_to(e.scores, (S, N)) if e.scores.shape[0] == 1 else e.scores
        if other.shape != (S, N):
            raise ValueError(f"{e.name}: {e.scores.shape[0]} seeds, {base.name} has {S}")
        diff = base.scores - other if base.higher_is_better else other - base.scores
        low, high = hierarchical_bootstrap_ci(diff, "mean", reps=reps)
        shares = [100 * np.mean(x) for x in (diff > 0, diff == 0, diff < 0)]
        rows.append(
            [
                *row,
                f"{diff.mean():+.4g} [{low:+.3g}, {high:+.3g}]",
                " / ".join(f"{x:.1f}" for x in shares) + " %",
            ]
        )
    return header, rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("entries", nargs="+", metavar="NAME=FILE[,FILE ...]")
    parser.add_argument("--reps", type=int, default=DEFAULT_REPS, help="bootstrap replicates")
    args = parser.parse_args(argv)
    if len(args.entries) < 2:
        parser.error("give at least two NAME=FILE entries: the first is compared to the rest")
    if args.reps < 100:
        parser.error(f"--reps {args.reps}: at least 100 bootstrap replicates")
    try:
        header, rows = compare_rows([load_entry(s) for s in args.entries], args.reps)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(markdown_table(header, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
