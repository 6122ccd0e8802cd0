"""The text of table cells (scores, rates, counts, failures), the notes the tables share, and
which rows a method gives."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from benchmarks.results import GroupResult, Results
from benchmarks.store import CellRecord
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX

METHOD_LABELS = {
    "rpcl": "RPCL",
    "ac-env": "AC with env reward",
    "rpcl-rho0": "RPCL, ρ = 0 (no demonstrations)",
    "constant-reward": "AC, constant reward +1",
    "frozen-reward": "AC, frozen random reward net",
    "bc": "Behaviour cloning",
    "gail": "GAIL",
    "max-margin": "Maximum margin",
    "maxent": "MaxEnt IRL",
}


# -- formatting -----------------------------------------------------------------------------
def _digits(x: float) -> int:
    """Decimals for a score of this size: 822, 66.1, 3.08, 0.084, 0.0030."""
    a = abs(x)
    if a >= 100:
        return 0
    if a >= 10:
        return 1
    if a >= 0.1 or a == 0:
        return 2
    return min(6, 1 - math.floor(math.log10(a)))


def num_text(x: float | None, digits: int | None = None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if digits is None:
        digits = _digits(x)
    return f"{x:.{digits}f}"


def pct_text(x: float | None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{100 * x:.1f} %"


def mean_std(g: GroupResult | None) -> str:
    """The paper's ``mean ± std``."""
    if g is None:
        return "–"
    s = g.stats
    digits = _digits(s["mean"])
    text = f"{num_text(s['mean'], digits)} ± {num_text(s['std'], digits)}"
    return text + (" †" if g.stale else "")


def iqm_ci(g: GroupResult) -> str:
    s = g.stats
    return f"{num_text(s['iqm'])} [{num_text(s['iqm_low'])}, {num_text(s['iqm_high'])}]"


def win_text(g: GroupResult) -> str:
    s = g.stats
    if "win" not in s:
        return "–"
    return f"{pct_text(s['win'])} / {pct_text(s['tie'])} / {pct_text(s['loss'])}"


# -- notes and rows the tables share ---------------------------------------------------------
def demonstrator_notes(res: Results, robots: list[str]) -> list[str]:
    """Which demonstrator each task is measured against, and its share of capped states."""
    notes = []
    for robot in robots:
        info = res.tasks.get(robot)
        if info is None:
            continue
        direction = "higher" if info.higher_is_better else "lower"
        ref = res.group(robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        if ref is None:
            notes.append(
                f"**{robot}** ({info.score_name}, {direction} is better): reference "
                f"demonstrator {info.demonstrator!r} has no results; no win rates."
            )
            continue
        share = ref.stats["cap_share"]
        if info.score_cap is None:
            cap = "the task has no score cap, so every state leaves room to win"
        else:
            cap = (
                f"it already reaches the cap {info.score_cap:g} on {pct_text(share)} of the "
                f"{ref.stats['n_states']} initial states, so the highest possible win rate "
                f"is {pct_text(1 - share)}"
            )
        notes.append(
            f"**{robot}** ({info.score_name}, {direction} is better): measured against "
            f"`{info.demonstrator}`; {cap}."
        )
    return notes


def common_notes(res: Results, robots: list[str]) -> list[str]:
    notes = demonstrator_notes(res, robots)
    notes.append(
        "Cells: mean ± std over all seeds × initial states (population std), as the paper "
        "prints them. Win / tie / loss: share of (seed, initial state) pairs where the method "
        "is strictly better than / equal to / worse than the demonstrator on the same state."
    )
    return notes


def gamma_groups(res: Results) -> dict[tuple[float, ...], dict[str, GroupResult]]:
    """RPCL groups whose variant changes only Γ (or nothing), keyed by the resolved Γ."""
    suite = res.suite
    out: dict[tuple[float, ...], dict[str, GroupResult]] = {}
    for g in res.groups.values():
        if g.method != "rpcl":
            continue
        names = (g.variant, *g.aliases)
        only_gamma = False
        for name in names:
            if name == DEFAULT_VARIANT:
                only_gamma = True
            elif suite is not None and name in suite.variants:
                only_gamma |= set(suite.variants[name]) <= {"gammas"}
        if not only_gamma:
            continue
        gammas = tuple(float(x) for x in g.config.get("gammas", ()))
        out.setdefault(gammas, {})[g.robot] = g
    return dict(sorted(out.items(), key=lambda kv: (len(kv[0]), kv[0])))


def method_rows(res: Results, methods: list[str]) -> list[tuple[str, str, str]]:
    """(label, method, variant) rows: default variants, then other variants of each method."""
    rows = []
    for m in methods:
        variants = sorted(
            {g.variant for g in res.groups.values() if g.method == m},
            key=lambda v: (v != DEFAULT_VARIANT, v),
        )
        for v in variants:
            label = METHOD_LABELS.get(m, m) + ("" if v == DEFAULT_VARIANT else f" [{v}]")
            rows.append((label, m, v))
    return rows


def training_counts(g: GroupResult) -> dict[str, Any]:
    """Mean over seeds of what training used: demonstrations (episodes, transitions where
    the method records them), environment steps and episodes (``summary.json``)."""

    def mean_of(key: str) -> float | None:
        values = [
            float(r.train[key])
            for r in g.records
            if r.train and isinstance(r.train.get(key), (int, float))
        ]
        return float(np.mean(values)) if values else None

    return {
        "demonstrations": mean_of("demonstrations"),
        "demo_transitions": mean_of("demo_transitions"),
        "env_steps": mean_of("env_steps"),
        "train_episodes": mean_of("episodes"),
    }


def _count(x: float | None) -> str:
    """A count in few characters: 20, 8.2k, 1.6M."""
    if x is None or x != x:
        return "–"
    x = float(x)
    if abs(x) >= 1e6:
        return f"{x / 1e6:.1f}M"
    if abs(x) >= 1e4:
        return f"{x / 1e3:.0f}k"
    if abs(x) >= 1e3:
        return f"{x / 1e3:.1f}k"
    return f"{x:.0f}" if x == int(x) else f"{x:.1f}"


def counts_text(g: GroupResult) -> str:
    """``20 demos / 8.2k transitions, 1.6M env steps`` of a training group."""
    c = training_counts(g)
    demos = f"{_count(c['demonstrations'])} demos"
    if c["demo_transitions"] is not None:
        demos += f" ({_count(c['demo_transitions'])} transitions)"
    return f"{demos}, {_count(c['env_steps'])} env steps"


def failure_text(records: list[CellRecord], total: int | None = None) -> str:
    """``diverged (at episode 12: ...)`` or ``failed (...)`` for failed seeds."""
    if not records:
        return ""
    reasons = []
    for r in records:
        why = r.divergence
        if why:
            reasons.append(f"seed {r.seed} diverged {why}")
        else:
            last = (r.error or "").strip().splitlines()[-1:] or ["?"]
            reasons.append(f"seed {r.seed} failed: {last[0][:120]}")
    n = len(records)
    every_diverged = all(r.divergence for r in records)
    head = "diverged" if every_diverged else "failed"
    if total and total > n:
        head = f"{n} of {total} seeds {head}"
    return f"{head} ({'; '.join(reasons)})"


def learning_rows(res: Results, methods: list[str]) -> list[tuple[str, str, str]]:
    """(label, method, variant) rows of these methods: done groups and failed-only ones."""
    rows = method_rows(res, methods)
    have = {(m, v) for _, m, v in rows}
    for r in res.failed:
        if r.method in methods and (r.method, r.variant) not in have:
            v = r.variant
            label = METHOD_LABELS.get(r.method, r.method) + (
                "" if v == DEFAULT_VARIANT else f" [{v}]"
            )
            rows.append((label, r.method, v))
            have.add((r.method, v))
    order = {m: i for i, m in enumerate(methods)}
    return sorted(rows, key=lambda t: (order.get(t[1], 99), t[2] != DEFAULT_VARIANT, t[2]))


def failed_csv_row(
    table: str, row: str, robot: str, method: str, variant: str, fails: list[CellRecord]
) -> dict[str, Any]:
    return {
        "table": table,
        "row": row,
        "column": robot,
        "robot": robot,
        "method": method,
        "variant": variant,
        "seeds": ";".join(str(r.seed) for r in fails),
        "status": failure_text(fails),
    }
