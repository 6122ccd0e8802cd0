"""The ablation (RPCL vs its controls and variants, on common seeds) and the demonstrators."""

from __future__ import annotations

from benchmarks.results import Results, subset
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX
from benchmarks.tables.format import (
    common_notes,
    demonstrator_notes,
    failed_csv_row,
    failure_text,
    gamma_groups,
    iqm_ci,
    learning_rows,
    mean_std,
    num_text,
    pct_text,
    win_text,
)
from benchmarks.tables.table import Table
from benchmarks.verdict import reward_text

ABLATION_METHODS = ("rpcl", "rpcl-rho0", "constant-reward", "frozen-reward", "ac-env")


def table_ablation(res: Results) -> Table:
    """Per robot: RPCL, its variants (``paper-literal``) and the controls on common seeds.

    Every row of a robot is computed on the seeds all its rows have (the same training
    seeds, hence the same training initial states, and the same fixed evaluation states), so
    the rows are paired; the last column gives the row over all its seeds where it has
    more. A variant or control whose training diverged shows as "diverged" with the reason.
    """
    header = [
        "Task",
        "Method",
        "seeds",
        "mean ± std",
        "IQM [95 % CI]",
        "win / tie / loss vs demo",
        "learned reward",
        "all seeds of the row",
    ]
    rows, groups, extra, notes = [], [], [], []
    gamma_keys = {
        (g.robot, g.method, g.variant)
        for d in gamma_groups(res).values()
        for g in d.values()
        if g.variant != DEFAULT_VARIANT
    }
    for robot in res.robots:
        entries = []
        for label, m, v in learning_rows(res, list(ABLATION_METHODS)):
            if (robot, m, v) in gamma_keys:
                continue
            g = res.groups.get((robot, m, v))
            fails = res.failures(robot, m, v)
            if g is None and not fails:
                continue
            entries.append((label, m, v, g, fails))
        if not any(m == "rpcl" for _, m, _, _, _ in entries) or len(entries) < 2:
            continue
        seed_sets = [set(g.seeds) for *_, g, _ in entries if g is not None]
        common = sorted(set.intersection(*seed_sets)) if seed_sets else []
        if not common:
            notes.append(f"**{robot}**: the rows share no seed; each row uses all its seeds.")
        for label, m, v, g, fails in entries:
            if g is None:
                text = failure_text(fails)
                seeds = ", ".join(str(r.seed) for r in fails)
                rows.append([robot, label, seeds, text, "", "", "", ""])
                extra.append(failed_csv_row("ablation", label, robot, m, v, fails))
                continue
            sub = subset(g, common, res) if common else g
            everything = ""
            if len(sub.records) < len(g.records):
                everything = f"{mean_std(g)} (seeds {', '.join(map(str, g.seeds))})"
            if fails:
                everything = (everything + "; " if everything else "") + failure_text(
                    fails, len(fails) + len(g.records)
                )
            rows.append(
                [
                    robot,
                    label,
                    ", ".join(map(str, sub.seeds)),
                    mean_std(sub),
                    iqm_ci(sub),
                    win_text(sub),
                    reward_text(sub.records),
                    everything,
                ]
            )
            groups.append((label, robot, sub))
        demo = res.group(robot, DEMONSTRATOR_PREFIX + (res.tasks[robot].demonstrator or ""))
        if demo is not None:
            label = f"Demonstrator ({res.tasks[robot].demonstrator})"
            rows.append([robot, label, "–", mean_std(demo), iqm_ci(demo), "–", "–", ""])
            groups.append((label, robot, demo))
    notes = common_notes(res, res.robots) + notes
    notes += [
        "Controls (the evaluation protocol): `rpcl-rho0` learns g without any "
        "demonstration (ρ = 0); `constant-reward` gives +1 per step, `frozen-reward` a "
        "random reward net never updated — on the standard tasks, with zero value after "
        "failure, a positive one is already a survival bonus; on the termination-free "
        "(`-absorbing`) versions a constant earns the same however the episode ends, while "
        "a random g can still favour a goal at an extreme of the state (MountainCar); "
        "`ac-env` is the actor-critic on the environment reward. "
        "`[paper-literal]` is RPCL with `rpcl.config.PAPER_LITERAL` (the text read "
        "literally: plain gradient steps, unbounded g, G values in the inventory, no "
        "advantage normalisation, no entropy bonus, no input scaling).",
        "Rows of a task are computed on the seeds they all have (column `seeds`), with the "
        "same fixed evaluation states, so they are paired; `all seeds of the row` gives the "
        "row over every seed it has when that is more. IQM interval: stratified bootstrap, "
        "seeds as strata. A row whose training diverged (a non-finite loss or parameter) "
        "shows `diverged` with the episode and the reason instead of a score.",
        "Learned reward (rpcl.diagnostics, the final g on a fixed probe set): `degenerate` "
        "(saturated at its bound on ≥ 90 % of the probe states, or spread std/mean|g| < "
        "0.05) marks a reward with (almost) no information about the state: its row's "
        "score is the episode ends' doing. The constant control is degenerate by design.",
    ]
    return Table(
        "ablation",
        "Ablation: RPCL vs its controls and variants (same seeds, same initial states)",
        header,
        rows,
        groups,
        notes,
        extra,
    )


def table_demonstrators(res: Results) -> Table:
    robots = res.robots
    header = ["Task", "Demonstrator", "mean ± std", "median", "success", "at cap"]
    rows, groups = [], []
    for r in robots:
        for g in sorted(res.groups.values(), key=lambda g: g.method):
            if g.robot != r or not g.method.startswith(DEMONSTRATOR_PREFIX):
                continue
            name = g.method[len(DEMONSTRATOR_PREFIX) :]
            ref = " (reference)" if name == res.tasks[r].demonstrator else ""
            rows.append(
                [
                    r,
                    name + ref,
                    mean_std(g),
                    num_text(g.stats["median"]),
                    pct_text(g.stats.get("success_rate")),
                    pct_text(g.stats["cap_share"]),
                ]
            )
            groups.append((r, name, g))
    return Table(
        "demonstrators",
        "Demonstrators on the fixed evaluation sets",
        header,
        rows,
        groups,
        demonstrator_notes(res, robots),
    )
