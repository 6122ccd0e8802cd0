"""The seeds table: per learner row and task, how many seeds' policies succeed.

A mean success rate hides how it is made: 50 % can be every seed half-way or half the seeds
all the way. The seeds table counts the seeds whose policy succeeds from at least
:data:`~benchmarks.results.SUCCESS_RATE` of the task's evaluation states, for the final
policy (the paper's protocol) and, where the suite ran ``early_stop``, for the policy chosen
on validation states.
"""

from __future__ import annotations

from typing import Any

from benchmarks.results import CONTROLS, IRL_BASELINES, SUCCESS_RATE, GroupResult, Results
from benchmarks.tables.format import learning_rows
from benchmarks.tables.table import Table

SEED_METHODS = ("rpcl", *CONTROLS, *IRL_BASELINES)


def succeeding_seeds(g: GroupResult) -> list[int]:
    """The seeds of ``g`` whose policy succeeds from ≥ ``SUCCESS_RATE`` of its states."""
    rates = g.success.mean(axis=1)  # (seeds, states) -> per seed
    return [r.seed for r, rate in zip(g.records, rates, strict=True) if rate >= SUCCESS_RATE]


class SeedsTable(Table):
    """Its CSV rows carry the succeeding seeds (final and early-stopped)."""

    early: dict[tuple[str, str, str], GroupResult]

    def _csv_extra(self, row: str, col: str, g: GroupResult) -> dict[str, Any]:
        es = self.early.get((g.robot, g.method, g.variant))
        return {
            "seeds_succeeding": ";".join(map(str, succeeding_seeds(g))),
            "seeds_succeeding_early_stop": (
                ";".join(map(str, succeeding_seeds(es))) if es is not None else None
            ),
        }


def seeds_text(g: GroupResult | None, early: GroupResult | None) -> str:
    """``k / n`` seeds succeeding (final policy), with ``(es k')`` for the early-stopped."""
    if g is None:
        return "–"
    text = f"{len(succeeding_seeds(g))} / {len(g.records)}"
    if early is not None:
        text += f" (es {len(succeeding_seeds(early))})"
    return text


def table_seeds(res: Results) -> Table:
    """Rows: RPCL, its variants, the controls and the IRL baselines; columns: the tasks."""
    rows_of = learning_rows(res, list(SEED_METHODS))
    robots = [r for r in res.robots if any((r, m, v) in res.groups for _, m, v in rows_of)]
    header = ["Method", *robots]
    rows, groups = [], []
    for label, m, v in rows_of:
        cells = [
            seeds_text(res.groups.get((r, m, v)), res.early_stop.get((r, m, v))) for r in robots
        ]
        if all(c == "–" for c in cells):
            continue
        rows.append([label, *cells])
        groups += [(label, r, res.groups[(r, m, v)]) for r in robots if (r, m, v) in res.groups]
    notes = [
        f"`k / n`: of the n seeds stored, k train a final policy that succeeds from "
        f"≥ {SUCCESS_RATE:.0%} of the task's evaluation states (each task's own success: "
        "balanced to the limit, goal reached, landed in the circle, walked without falling). "
        "`(es k')`: k' seeds with the policy early-stopped on validation states (the "
        "experimenter's selection, suites with `early_stop`); the evaluation states never "
        "choose it.",
        "Beside a learner row, read its controls' rows on the same task: seeds that succeed "
        "under a constant or frozen reward, or with ρ = 0, succeed without the demonstrations.",
    ]
    table = SeedsTable(
        name="seeds",
        title="Seeds that succeed: final policy (early-stopped), per task",
        header=header,
        rows=rows,
        groups=groups,
        notes=notes,
    )
    table.early = res.early_stop
    return table
