"""The report's opening verdict: per task, did RPCL beat its demonstrator and its controls,
and was its learned reward informative at all?

Read beside ``rpcl.diagnostics``: a run whose reward is *degenerate* (saturated at its
bound or near-constant on the probe set) succeeds, where it does, by the episode ends (a
survival bonus, a goal that ends the costs), not by a reward learned from demonstrations.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks.results import GroupResult, Results
from benchmarks.stats import hierarchical_bootstrap_ci
from benchmarks.store import CellRecord
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX
from benchmarks.tabular import markdown_table
from rpcl.policy_learner import POLICY_LEARNERS

CONTROLS = ("rpcl-rho0", "constant-reward", "frozen-reward")


def verdict_variant(res: Results) -> str:
    """The RPCL variant of the verdict: the configuration chosen on validation states
    (``recommended``, or the suite's ``verdict_variant``)."""
    return res.suite.verdict_variant if res.suite is not None else "recommended"


def rpcl_group(res: Results, robot: str) -> GroupResult | None:
    """The RPCL group a task's verdict and figures show: :func:`verdict_variant`'s, else the
    default."""
    for variant in (verdict_variant(res), DEFAULT_VARIANT):
        g = res.group(robot, "rpcl", variant)
        if g is not None:
            return g
    return None


def policy_learner(g: GroupResult) -> str:
    """The policy learner of a group's cells (``ac`` unless its config names another)."""
    return str(g.config.get("policy_learner", "ac"))


def rpcl_groups(res: Results, robot: str) -> list[GroupResult]:
    """The RPCL groups of a task's verdict: :func:`rpcl_group`'s (if any), then one per
    policy learner the suite ran the verdict variant with (variant
    ``<verdict variant>-<learner>``, e.g. ``recommended-ppo``)."""
    first = rpcl_group(res, robot)
    out = [] if first is None else [first]
    for learner in POLICY_LEARNERS:
        g = res.group(robot, "rpcl", f"{verdict_variant(res)}-{learner}")
        if g is not None and not g.stale:
            out.append(g)
    return out


def reward_diagnostics(records: list[CellRecord]) -> list[dict[str, Any]]:
    """The final reward diagnostics of each record that has them (``summary.json``)."""
    return [
        r.train["reward_diagnostics"]
        for r in records
        if r.train and isinstance(r.train.get("reward_diagnostics"), dict)
    ]


def reward_text(records: list[CellRecord]) -> str:
    """``"degenerate 2/2 (saturated 100 %, spread 0.00)"`` or ``"shaped 3/3 (spread 0.41,
    rank corr 0.20)"``: the learned reward of a group's seeds, or "–" without one."""
    diags = reward_diagnostics(records)
    if not diags:
        return "–"
    bad = sum(bool(d.get("reward_degenerate")) for d in diags)
    spread = np.mean([d.get("reward_spread") or 0.0 for d in diags])
    sat = [d["reward_saturated_frac"] for d in diags if d.get("reward_saturated_frac") is not None]
    corr = [d["reward_rank_corr"] for d in diags if d.get("reward_rank_corr") is not None]
    parts = [f"spread {spread:.2f}"]
    if sat:
        parts.insert(0, f"saturated {100 * np.mean(sat):.0f} %")
    if corr:
        parts.append(f"rank corr {np.mean(corr):.2f}")
    word = f"degenerate {bad}/{len(diags)}" if bad else f"shaped {len(diags)}/{len(diags)}"
    return f"{word} ({', '.join(parts)})"


def _common(a: GroupResult, b: GroupResult) -> tuple[np.ndarray, np.ndarray] | None:
    seeds = sorted(set(a.seeds) & set(b.seeds))
    if not seeds or a.initial_states != b.initial_states:
        return None
    pick = lambda g: g.scores[[g.seeds.index(s) for s in seeds]]  # noqa: E731
    return pick(a), pick(b)


def beats(
    a: GroupResult, b: GroupResult, higher_is_better: bool, reps: int
) -> tuple[str, float | None]:
    """Whether ``a`` beats ``b`` on their common seeds, paired per state: the two-stage
    bootstrap interval (seeds, then states) of the mean score difference lies above zero
    ("yes"), below it ("no"), or contains it ("tie"). Returns the word and the difference."""
    pair = _common(a, b)
    if pair is None:
        return "no common seeds", None
    diff = pair[0] - pair[1] if higher_is_better else pair[1] - pair[0]
    low, high = hierarchical_bootstrap_ci(diff, "mean", reps=reps)
    word = "yes" if low > 0 else "no" if high < 0 else "tie"
    return f"{word} [{low:+.3g}, {high:+.3g}]", float(diff.mean())


def verdict_rows(res: Results) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the verdict table (one row per task with an RPCL group)."""
    header = [
        "Task",
        "RPCL",
        "policy learner",
        "seeds",
        "win / tie / loss vs demo [95 % CI of win]",
        "best control (same seeds)",
        "RPCL beats it? [95 % CI of Δ]",
        "learned reward",
    ]
    rows = []
    for robot, g in ((r, g) for r in res.robots for g in rpcl_groups(res, r)):
        info = res.tasks[robot]
        demo = res.group(robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        win = "–"
        if demo is not None and demo.initial_states == g.initial_states and "win" in g.stats:
            d = demo.scores.mean(axis=0)
            wins = (g.scores > d) if info.higher_is_better else (g.scores < d)
            lo, hi = hierarchical_bootstrap_ci(wins.astype(float), "mean", reps=int(res.reps))
            s = g.stats
            win = (
                f"{100 * s['win']:.0f} / {100 * s['tie']:.0f} / {100 * s['loss']:.0f} % "
                f"[{100 * lo:.0f}, {100 * hi:.0f}] vs {info.demonstrator}"
            )
        best, best_mean = None, None
        for control in CONTROLS:  # run with RPCL's own φ design where the suite has it
            c = res.groups.get((robot, control, g.variant)) or res.groups.get(
                (robot, control, DEFAULT_VARIANT)
            )
            if c is not None and policy_learner(c) != policy_learner(g):
                c = None  # a control counts only with the same policy learner
            pair = _common(g, c) if c is not None else None
            if pair is None:
                continue
            m = float(pair[1].mean())
            if best is None or (m > best_mean if info.higher_is_better else m < best_mean):
                best, best_mean = c, m
        if best is None:
            control_text, beat = "– (no control run)", "–"
        else:
            control_text = f"{best.method} ({best_mean:.4g})"
            beat = beats(g, best, info.higher_is_better, int(res.reps))[0]
        rows.append(
            [
                robot,
                f"{g.variant} ({g.stats['mean']:.4g})",
                policy_learner(g),
                ", ".join(map(str, g.seeds)),
                win,
                control_text,
                beat,
                reward_text(g.records),
            ]
        )
    return header, rows


def verdict_markdown(res: Results) -> list[str]:
    """The verdict section of ``report.md`` (empty when no task has an RPCL group)."""
    header, rows = verdict_rows(res)
    if not rows:
        return []
    lines = [
        "## Verdict",
        "",
        markdown_table(header, rows),
        "",
        f"Per task: RPCL's row (the `{verdict_variant(res)}` variant, chosen on validation "
        "states, where the suite has it; else the default) with its mean score, and a row "
        f"for each other policy learner it ran with (variant `{verdict_variant(res)}-ppo` "
        "...). *Policy learner*: the optimiser of θ (`ac`: Algorithm 1's actor-critic; "
        "`ppo`, `sac`, `dqn`: stable-baselines3's, rpcl.sb3). "
        "*win / tie / loss*: paired per (seed, initial state) against the task's reference "
        "demonstrator; the win rate's interval resamples seeds, then states. "
        "*Best control*: the best of ρ = 0, constant reward and frozen reward on the seeds "
        "RPCL shares with it (its mean score); RPCL beats it when the two-stage bootstrap "
        "interval of the paired mean difference lies above zero (`tie`: the interval "
        "contains zero). *Learned reward*: `rpcl.diagnostics` on a fixed probe set — "
        "*degenerate* (saturated at its bound on ≥ 90 % of probe states, or spread "
        "std/mean|g| < 0.05) means the reward carries (almost) no information about the "
        "state, so any success is the episode ends' doing; *rank corr* is Spearman's ρ of g "
        "with the environment's reward-to-go on demonstrations from probe initial states "
        "(analysis only). Tasks named `…-absorbing` are the termination-free versions, where "
        "a constant reward carries no signal.",
        "",
    ]
    return lines
