"""The paper's tables: Table 1 (RPCL vs demonstrator vs AC with env reward), Table 2 (the
discount set Γ) and Table 3 (methods × robots, with what training used)."""

from __future__ import annotations

from benchmarks.results import CONTROLS, IRL_BASELINES, GroupResult, Results
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX
from benchmarks.tables.format import (
    common_notes,
    counts_text,
    failed_csv_row,
    failure_text,
    gamma_groups,
    learning_rows,
    mean_std,
)
from benchmarks.tables.table import Table
from benchmarks.verdict import reward_text, rpcl_groups

# docs/protocol.md, "The paper's results" (environment score, mean ± std).
PAPER_TABLE1: dict[str, dict[str, str]] = {
    "cartpole": {"rpcl": "1000 ± 0", "demonstrator": "716 ± 310", "ac-env": "972 ± 148"},
    "mountaincar": {"rpcl": "135 ± 22", "demonstrator": "253 ± 143", "ac-env": "135 ± 32"},
    "mountaincar-continuous": {
        "rpcl": "273 ± 61",
        "demonstrator": "417 ± 127",
        "ac-env": "393 ± 120",
    },
}
# The paper's Table 2 (steps; "Fail" where RPCL did not learn).
PAPER_TABLE2: dict[tuple[float, ...], dict[str, str]] = {
    (0.9,): {"cartpole": "1000 ± 0", "mountaincar": "Fail", "mountaincar-continuous": "384 ± 103"},
    (0.995,): {
        "cartpole": "998 ± 38",
        "mountaincar": "146 ± 44",
        "mountaincar-continuous": "278 ± 71",
    },
    (0.9, 0.995): {
        "cartpole": "1000 ± 0",
        "mountaincar": "135 ± 22",
        "mountaincar-continuous": "273 ± 61",
    },
    (0.9, 0.99, 0.995): {
        "cartpole": "1000 ± 0",
        "mountaincar": "135 ± 32",
        "mountaincar-continuous": "261 ± 70",
    },
}


def learned_group(res: Results, robot: str, method: str) -> GroupResult | None:
    """Table 1's group of a learned method: its default configuration; where the task ran
    none, RPCL's verdict group (:func:`benchmarks.verdict.rpcl_groups`) or the method's one
    other variant (the first by name if several)."""
    g = res.group(robot, method)
    if g is not None:
        return g
    if method == "rpcl":
        return next(iter(rpcl_groups(res, robot)), None)
    others = sorted(
        (g for g in res.groups.values() if g.robot == robot and g.method == method),
        key=lambda g: g.variant,
    )
    return others[0] if others else None


def table1(res: Results) -> Table:
    robots = res.robots
    header = ["Task", "RPCL", "Demonstrator", "AC with env reward", "paper (RPCL / Demo / AC)"]
    rows, groups = [], []
    for robot in robots:
        info = res.tasks[robot]
        demo_method = DEMONSTRATOR_PREFIX + (info.demonstrator or "")
        cells = [
            learned_group(res, robot, "rpcl"),
            res.group(robot, demo_method),
            learned_group(res, robot, "ac-env"),
        ]
        if not any(cells):
            continue
        paper = PAPER_TABLE1.get(robot)
        paper_text = (
            f"{paper['rpcl']} / {paper['demonstrator']} / {paper['ac-env']}" if paper else "–"
        )
        texts = [mean_std(c) for c in cells]
        for i in (0, 2):
            if cells[i] is not None and cells[i].variant != DEFAULT_VARIANT:
                texts[i] += f" [{cells[i].variant}]"
        if cells[0] is not None and reward_text(cells[0].records).startswith("degenerate"):
            texts[0] += " (g degenerate)"
        rows.append([robot, *texts, paper_text])
        labels = ("RPCL", f"Demonstrator ({info.demonstrator})", "AC env")
        for label, c in zip(labels, cells, strict=True):
            if c is not None:
                groups.append((robot, label, c))
    notes = common_notes(res, robots)
    notes.append(
        "Paper column: the paper's Table 1 (gym CartPole-v0 with a 1000-step limit, "
        "MountainCar-v0, MountainCarContinuous-v0; its own demonstrators, 1000 initial states)."
    )
    notes.append(
        "`[variant]`: the task ran no default configuration of that method, so the cell "
        "shows the verdict's RPCL variant, or AC with env reward under the variant it ran "
        "(e.g. `[ppo]`: SB3's PPO as the policy learner)."
    )
    notes.append(
        "`(g degenerate)`: RPCL's learned reward is saturated or near-constant on the probe "
        "set (rpcl.diagnostics) on at least one seed; see the verdict and the ablation."
    )
    return Table(
        "table1", "Table 1: RPCL vs demonstrator vs AC with env reward", header, rows, groups, notes
    )


def table2(res: Results) -> Table:
    by_gamma = gamma_groups(res)
    robots = [r for r in res.robots if any(r in d for d in by_gamma.values())]
    header = ["Γ", *robots]
    rows, groups = [], []
    show_paper = any(g in PAPER_TABLE2 for g in by_gamma)
    if show_paper:
        header.append("paper (" + " / ".join(r for r in robots if r in PAPER_TABLE1) + ")")
    for gammas, cells in by_gamma.items():
        label = "[" + ", ".join(f"{x:g}" for x in gammas) + "]"
        row = [label, *[mean_std(cells.get(r)) for r in robots]]
        if show_paper:
            paper = PAPER_TABLE2.get(gammas, {})
            row.append(" / ".join(paper.get(r, "–") for r in robots if r in PAPER_TABLE1))
        rows.append(row)
        for r in robots:
            if r in cells:
                groups.append((label, r, cells[r]))
    notes = common_notes(res, robots)
    if len(by_gamma) < 2:
        notes.append(
            "Only one Γ set in this suite: the `paper` preset runs the paper's four "
            "([0.9], [0.995], [0.9, 0.995], [0.9, 0.99, 0.995])."
        )
    return Table(
        "table2", "Table 2: effect of the discount set Γ (RPCL)", header, rows, groups, notes
    )


def table3(res: Results) -> Table:
    """Methods x robots; each cell the score and, beside it, what training used."""
    learned = sorted(
        {g.method for g in res.groups.values() if g.kind_is_train()}
        | {r.method for r in res.failed if r.kind == "train"}
    )
    order = [*IRL_BASELINES, "rpcl", "ac-env"]
    methods = [m for m in order if m in learned] + [
        m for m in learned if m not in order and m not in CONTROLS
    ]
    learners = {g.robot for g in res.groups.values() if g.kind_is_train()}
    robots = [r for r in res.robots if r in learners or res.failures_of_robot(r)]
    header = ["Method", *robots]
    rows, groups = [], []
    extra = []
    for label, m, v in learning_rows(res, methods):
        if v != DEFAULT_VARIANT:
            continue
        row = [label]
        any_cell = False
        for r in robots:
            g = res.groups.get((r, m, v))
            fails = res.failures(r, m, v)
            if g is None and not fails:
                row.append("–")
                continue
            any_cell = True
            if g is None:
                row.append(failure_text(fails))
                extra.append(failed_csv_row("table3", label, r, m, v, fails))
                continue
            text = f"{mean_std(g)} ({counts_text(g)})"
            if fails:
                text += "; " + failure_text(fails, len(fails) + len(g.records))
            row.append(text)
            groups.append((label, r, g))
        if any_cell:
            rows.append(row)
    demo_cells = {}
    for r in robots:
        g = res.group(r, DEMONSTRATOR_PREFIX + (res.tasks[r].demonstrator or ""))
        if g is not None:
            demo_cells[r] = g
    if demo_cells:
        names = sorted({str(res.tasks[r].demonstrator) for r in demo_cells})
        label = "Demonstrator (" + ", ".join(names) + ")"
        rows.append([label, *[mean_std(demo_cells.get(r)) for r in robots]])
        groups += [(label, r, c) for r, c in demo_cells.items()]
    notes = common_notes(res, robots)
    notes.append(
        "Beside each score, the mean over seeds of what training used (from each run's "
        "`summary.json`): demonstration episodes (and transitions, where the method records "
        "a demonstration set: BC, GAIL, max-margin, MaxEnt; RPCL asks its demonstrator for "
        "one episode per reward step, from the same state as its θ⁺ roll-out) and "
        "environment steps of training (BC: 0, it never acts; MaxEnt: the simulator steps "
        "that estimate its tabular model)."
    )
    missing = [m for m in IRL_BASELINES if m not in learned]
    if missing:
        notes.append(
            "IRL baselines without results in this store: "
            + ", ".join(f"`{m}`" for m in missing)
            + " (they appear here once a suite names them)."
        )
    skipped = [n for n in res.notes if " skipped (" in n]
    notes += [f"Not run: {n}" for n in skipped]
    return Table(
        "table3",
        "Table 3: methods × robots (environment score), demonstrator last",
        header,
        rows,
        groups,
        notes,
        extra,
    )
