"""The stability table: per seed, the final policy against the best snapshot."""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks.results import (
    COLLAPSE_FRACTION,
    CONTROLS,
    IRL_BASELINES,
    MIN_LEARNED_FRACTION,
    GroupResult,
    Results,
    SeedStability,
    stability,
)
from benchmarks.suite import DEFAULT_VARIANT
from benchmarks.tables.format import (
    METHOD_LABELS,
    failed_csv_row,
    failure_text,
    learning_rows,
    num_text,
)
from benchmarks.tables.table import Table


class StabilityTable(Table):
    """The stability table: its long form and CSV have one row per seed."""

    per_seed: list[tuple[str, GroupResult, SeedStability]]

    def long_form(self) -> tuple[list[str], list[list[str]]]:
        header = [
            "task",
            "method [variant]",
            "seed",
            "final",
            "best snapshot",
            "at episode",
            "snapshots",
            "late collapse",
            "snapshot means (episode: score)",
        ]
        rows = []
        for _label, g, st in self.per_seed:
            rows.append(
                [
                    g.robot,
                    f"{g.method} [{g.variant}]",
                    str(st.seed),
                    num_text(st.final),
                    num_text(st.best),
                    str(st.best_episode) if st.best_episode is not None else "–",
                    str(len(st.snapshots)),
                    _yes_no(st.collapse),
                    ", ".join(f"{e}: {num_text(v)}" for e, v in st.snapshots) or "–",
                ]
            )
        return header, rows

    def csv_rows(self) -> list[dict[str, Any]]:
        out = []
        for label, g, st in self.per_seed:
            out.append(
                {
                    "table": self.name,
                    "row": label,
                    "column": g.robot,
                    "robot": g.robot,
                    "method": g.method,
                    "variant": g.variant,
                    "seed": st.seed,
                    "final": st.final,
                    "best_snapshot": st.best,
                    "best_episode": st.best_episode,
                    "n_snapshots": len(st.snapshots),
                    "late_collapse": st.collapse,
                    "snapshot_episodes": ";".join(str(e) for e, _ in st.snapshots),
                    "snapshot_means": ";".join(f"{v:.6g}" for _, v in st.snapshots),
                    "stale": g.stale,
                }
            )
        return out + list(self.extra_csv)


def _yes_no(x: bool | None) -> str:
    return "–" if x is None else ("yes" if x else "no")


def table_stability(res: Results) -> StabilityTable:
    """Per robot and method: each seed's final score, its best snapshot, late collapses."""
    header = [
        "Task",
        "Method",
        "seeds",
        "final (per seed)",
        "best snapshot @ episode (per seed)",
        "mean final",
        "mean best",
        "late collapses",
    ]
    keyed: list[tuple[tuple, list[str]]] = []
    per_seed: list[tuple[str, GroupResult, SeedStability]] = []
    extra = []
    listed = set()
    robot_order = {r: i for i, r in enumerate(res.robots)}
    method_order = {m: i for i, m in enumerate(["rpcl", *CONTROLS, *IRL_BASELINES])}

    def order(robot: str, method: str, variant: str) -> tuple:
        return (
            robot_order.get(robot, 99),
            method_order.get(method, 99),
            variant != DEFAULT_VARIANT,
            variant,
        )

    for g, seeds in stability(res):
        label = METHOD_LABELS.get(g.method, g.method) + (
            "" if g.variant == DEFAULT_VARIANT else f" [{g.variant}]"
        )
        listed.add((g.robot, g.method, g.variant))
        fails = res.failures(g.robot, g.method, g.variant)
        have = [st for st in seeds if st.best is not None]
        collapses = [st for st in seeds if st.collapse]
        defined = [st for st in seeds if st.collapse is not None]
        count = f"{len(collapses)} of {len(defined)}" if defined else "–"
        if fails:
            count += f"; {failure_text(fails, len(fails) + len(seeds))}"
        keyed.append(
            (
                order(g.robot, g.method, g.variant),
                [
                    g.robot,
                    label,
                    ", ".join(str(st.seed) for st in seeds),
                    ", ".join(num_text(st.final) for st in seeds),
                    ", ".join(
                        f"{num_text(st.best)} @ {st.best_episode}" if st.best is not None else "–"
                        for st in seeds
                    ),
                    num_text(float(np.mean([st.final for st in seeds]))) if seeds else "–",
                    num_text(float(np.mean([st.best for st in have]))) if have else "–",
                    count,
                ],
            )
        )
        per_seed += [(label, g, st) for st in seeds]
    for r in res.robots:  # groups that only failed
        for label, m, v in learning_rows(res, sorted({f.method for f in res.failed})):
            fails = res.failures(r, m, v)
            if not fails or (r, m, v) in listed:
                continue
            listed.add((r, m, v))
            seeds_text = ", ".join(str(f.seed) for f in fails)
            row = [r, label, seeds_text, "–", "–", "–", "–", failure_text(fails)]
            keyed.append((order(r, m, v), row))
            extra.append(failed_csv_row("stability", label, r, m, v, fails))
    rows = [row for _, row in sorted(keyed, key=lambda t: t[0])]
    notes = []
    for robot in res.robots:
        info = res.tasks.get(robot)
        if info is None:
            continue
        direction = "higher" if info.higher_is_better else "lower"
        ref = info.worst_text or "none (the rule is undefined here)"
        notes.append(f"**{robot}** ({info.score_name}, {direction} is better): worst = {ref}.")
    notes += [
        "Snapshots: `rpcl.train.train_run` keeps the policy at 10 evenly spaced training "
        "episodes (`snapshots/episode-NNNNNN.pt`); each is evaluated greedily on the same "
        "fixed evaluation states as the final policy (a diagnostic only: nothing is chosen "
        "by it, and training never sees these scores). `final` is the final checkpoint's "
        "mean score, `best snapshot` the best snapshot's (direction-aware).",
        f"**Late collapse** (rule): a seed collapsed late when its final score is worse "
        f"than its best snapshot's by more than {COLLAPSE_FRACTION:.0%} of the distance "
        "between that best score and the task's worst reference score above — e.g. a "
        "cart-pole seed whose best snapshot balances 1000 steps and whose final policy "
        "balances fewer than 500. A best that never got away from the worst cannot "
        f"collapse: it must be at least {MIN_LEARNED_FRACTION:.0%} of the reference "
        "demonstrator's distance from the worst away from it (cart-pole with `lqr-paper` at "
        "822: a best of at least 82 steps).",
    ]
    t = StabilityTable(
        "stability",
        "Stability across training: final policy vs best snapshot, per seed",
        header,
        rows,
        [],
        notes,
        extra,
    )
    t.per_seed = per_seed
    t.details_title = "Details: every seed and its snapshot means"
    return t
