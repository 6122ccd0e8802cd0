"""Choose a configuration by a stated rule, on validation states only.

``python -m benchmarks.select DIR [--method rpcl] [--json FILE]`` reads a suite's store
(e.g. ``results/reward-select``) and ranks the variants of one method by what each final
policy did on the validation states (``Task.validation_states``: the training distribution
on a stream of its own, stored by the runner as ``train["validation"]``). The 1000
evaluation states are never read here.

The rule (applied in this order, over every task and seed the variants share):

1. *Successes*: the number of (task, seed) cells whose validation success rate is at least
   :data:`SUCCESS_RATE` (a seed "succeeds" on the task).
2. *Shape*: fewer cells whose final learned reward is degenerate (``rpcl.diagnostics``:
   saturated or near-constant), since such a success is the episode ends' doing.
3. *Score*: the mean over tasks of the variant's mean validation score, ranked per task
   (rank 1 = best in the task's direction), lower mean rank first.

A cell that diverged or failed counts as no success and as degenerate.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.commands import on_store, results_parser
from benchmarks.results import SUCCESS_RATE
from benchmarks.store import ResultStore
from benchmarks.tabular import markdown_table


def validation_rows(out: str | Path, method: str = "rpcl") -> list[dict[str, Any]]:
    """One row per stored (task, variant, seed) cell of ``method``: its validation result
    and reward diagnostics (failed cells too)."""
    store = ResultStore(Path(out), readonly=True)  # reading a store never changes it
    try:
        records = [*store.latest(status="done").values(), *store.latest(status="failed").values()]
    finally:
        store.close()
    rows = []
    for r in records:
        if r.method != method:
            continue
        train = r.train or {}
        val = train.get("validation") or {}
        diag = train.get("reward_diagnostics") or {}
        final = r.evaluations.get("final")
        higher = (final.summary or {}).get("higher_is_better", True) if final else True
        rows.append(
            {
                "task": r.robot,
                "variant": r.variant,
                "seed": r.seed,
                "status": r.status,
                "validation_score": val.get("score_mean"),
                "validation_success": val.get("success_rate"),
                "reward_degenerate": diag.get("reward_degenerate", r.status != "done"),
                "reward_spread": diag.get("reward_spread"),
                "reward_saturated_frac": diag.get("reward_saturated_frac"),
                "reward_rank_corr": diag.get("reward_rank_corr"),
                "higher_is_better": higher,
            }
        )
    return sorted(rows, key=lambda x: (x["task"], x["variant"], x["seed"]))


def rank_variants(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Apply the module's rule; return one entry per variant, best first."""
    variants = sorted({r["variant"] for r in rows})
    cells = {(r["task"], r["seed"]) for r in rows}
    shared = [c for c in sorted(cells) if all(_row(rows, v, *c) is not None for v in variants)]
    out = []
    for v in variants:
        mine = [_row(rows, v, *c) for c in shared]
        ok = [r for r in mine if r["status"] == "done" and r["validation_score"] is not None]
        successes = sum((r["validation_success"] or 0.0) >= SUCCESS_RATE for r in ok)
        degenerate = sum(bool(r["reward_degenerate"]) for r in mine) + (len(mine) - len(ok))
        out.append(
            {
                "variant": v,
                "successes": successes,
                "degenerate": degenerate,
                "cells": len(mine),
                "mean_rank": 0.0,
            }
        )
    tasks = sorted({t for t, _ in shared})
    for task in tasks:
        means = {}
        for v in variants:
            vals = [
                r["validation_score"]
                for r in rows
                if r["task"] == task and r["variant"] == v and r["validation_score"] is not None
            ]
            higher = next((r["higher_is_better"] for r in rows if r["task"] == task), True)
            worst = -np.inf if higher else np.inf
            means[v] = float(np.mean(vals)) if vals else worst
        order = sorted(variants, key=lambda v: -means[v] if higher else means[v])
        for entry in out:
            entry["mean_rank"] += (order.index(entry["variant"]) + 1) / max(len(tasks), 1)
    return sorted(out, key=lambda e: (-e["successes"], e["degenerate"], e["mean_rank"]))


def _row(rows: list[dict[str, Any]], variant: str, task: str, seed: int) -> dict[str, Any] | None:
    for r in rows:
        if r["variant"] == variant and r["task"] == task and r["seed"] == seed:
            return r
    return None


def markdown(rows: list[dict[str, Any]], ranking: list[dict[str, Any]]) -> str:
    """The per-cell validation table and the ranking, as Markdown."""

    def num(x: Any, fmt: str = ".3g") -> str:
        return "–" if x is None else format(x, fmt)

    cells = [
        [
            r["task"],
            r["variant"],
            r["seed"],
            r["status"],
            num(r["validation_score"]),
            num(r["validation_success"], ".0%"),
            "yes" if r["reward_degenerate"] else "no",
            num(r["reward_spread"], ".2f"),
            num(r["reward_saturated_frac"], ".0%"),
            num(r["reward_rank_corr"], ".2f"),
        ]
        for r in rows
    ]
    ranks = [
        [
            i,
            e["variant"],
            f"{e['successes']} / {e['cells']}",
            f"{e['degenerate']} / {e['cells']}",
            f"{e['mean_rank']:.2f}",
        ]
        for i, e in enumerate(ranking, 1)
    ]
    header = ["task", "variant", "seed", "status", "validation score", "success", "degenerate"]
    header += ["spread", "saturated", "rank corr"]
    rank_header = ["rank", "variant", "successes", "degenerate", "mean score rank"]
    return markdown_table(header, cells) + "\n\n" + markdown_table(rank_header, ranks)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.select DIR``: rank a suite's variants on validation states."""
    prog = "python -m benchmarks.select"
    p = results_parser(prog, __doc__)
    p.add_argument("--method", default="rpcl")
    p.add_argument("--json", metavar="FILE", help="also write the rows and the ranking")
    args = p.parse_args(argv)

    def select() -> int:
        rows = validation_rows(args.out, args.method)
        if not rows:
            print(f"{prog}: no {args.method} cells in {args.out}", file=sys.stderr)
            return 2
        ranking = rank_variants(rows)
        print(markdown(rows, ranking))
        print(f"\nchosen by the rule: {ranking[0]['variant']}")
        if args.json:
            Path(args.json).write_text(json.dumps({"rows": rows, "ranking": ranking}, indent=1))
        return 0

    return on_store(prog, args.out, select)


if __name__ == "__main__":
    sys.exit(main())
