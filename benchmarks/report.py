"""Tables (Markdown, CSV, LaTeX), figures and ``report.md`` from a suite's result store.

Tables
------
``table1``
    Per robot: RPCL vs the demonstrator it learns from vs AC with the environment reward
    (the paper's Table 1).
``table2``
    Effect of the discount set Γ of the stereo utility (the paper's Table 2): RPCL cells
    whose variant changes only ``gammas``, one row per Γ.
``table3``
    Methods as rows, robots as columns, the demonstrator last (the paper's Table 3 layout;
    the IRL baselines appear as soon as a suite runs them).
``ablation``
    RPCL against its controls (``rpcl-rho0``, ``constant-reward``, ``frozen-reward``,
    ``ac-env``) and its other variants (``paper-literal``).
``demonstrators``
    Every demonstrator evaluated (e.g. ``lqr`` and the paper's ``lqr-paper``).

Each table comes twice: the paper's layout with mean ± std (over all seeds x initial
states), and a long form with median, IQM [95 % stratified-bootstrap CI], the per-seed
means and the paired win / tie / loss rates against the demonstrator on the same initial
states, with the share of states where that demonstrator already reaches the score cap.

Regenerate from the stored results alone with ``python -m benchmarks.report DIR``.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.stats import DEFAULT_REPS, summarize
from benchmarks.store import CellRecord, ResultStore, divergence
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX, Suite, parse_suite
from benchmarks.verdict import reward_text, verdict_markdown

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
IRL_BASELINES = ("bc", "gail", "max-margin", "maxent")
CONTROLS = ("rpcl-rho0", "constant-reward", "frozen-reward", "ac-env")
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


# -- collecting results ---------------------------------------------------------------------
@dataclass
class TaskInfo:
    """What the tables need to know about a task."""

    task_id: str
    higher_is_better: bool
    score_cap: float | None
    score_name: str
    demonstrator: str | None  # the reference demonstrator of the tables
    worst: float | None = None  # the late-collapse rule's reference "worst" score
    worst_text: str = ""  # what that reference is


@dataclass
class GroupResult:
    """All seeds of one (robot, method, variant)."""

    robot: str
    method: str
    variant: str
    records: list[CellRecord]
    scores: np.ndarray  # (seeds, states)
    success: np.ndarray
    initial_states: str
    stale: bool = False
    aliases: tuple[str, ...] = ()
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def config(self) -> dict[str, Any]:
        return self.records[0].cell.get("config") or {}

    @property
    def seeds(self) -> list[int]:
        return [r.seed for r in self.records]

    def kind_is_train(self) -> bool:
        """A learning method (not a demonstrator)."""
        return not self.method.startswith(DEMONSTRATOR_PREFIX)


@dataclass
class Results:
    """Everything the report and ``bench check`` read from a store."""

    out: Path
    suite: Suite | None
    tasks: dict[str, TaskInfo]
    groups: dict[tuple[str, str, str], GroupResult]
    failed: list[CellRecord]
    missing: list[tuple]
    notes: list[str]
    sessions: list[dict[str, Any]]
    reps: int = DEFAULT_REPS  # bootstrap replicates of the statistics

    def group(self, robot: str, method: str, variant: str = DEFAULT_VARIANT) -> GroupResult | None:
        g = self.groups.get((robot, method, variant))
        if g is not None:
            return g
        for cand in self.groups.values():  # a variant stored under another name (alias)
            if cand.robot == robot and cand.method == method and variant in cand.aliases:
                return cand
        return None

    def failures(self, robot: str, method: str, variant: str = DEFAULT_VARIANT) -> list:
        """The failed (not since done) seeds of one (robot, method, variant)."""
        return [
            r
            for r in self.failed
            if r.robot == robot
            and r.method == method
            and (r.variant == variant or variant in (r.cell.get("aliases") or ()))
        ]

    def failures_of_robot(self, robot: str) -> list:
        return [r for r in self.failed if r.robot == robot]

    @property
    def robots(self) -> list[str]:
        order = [e.task for e in self.suite.robots] if self.suite else []
        present = {g.robot for g in self.groups.values()} | {r.robot for r in self.failed}
        return [r for r in order if r in present] + sorted(present - set(order))


def _task_info(robot: str, suite: Suite | None, records: list[CellRecord]) -> TaskInfo:
    demo = None
    if suite is not None:
        for e in suite.robots:
            if e.task == robot:
                demo = e.demonstrator
    if demo is None:  # no suite: the demonstrator the RPCL cells learned from
        for r in records:
            if r.kind == "train" and r.cell.get("demonstrator"):
                demo = r.cell["demonstrator"]
                break
    try:
        from robots import load_task

        task = load_task(robot)
        worst, text = worst_reference(task)
        return TaskInfo(
            robot, task.higher_is_better, task.score_cap, task.score_name, demo, worst, text
        )
    except Exception:
        hib = True
        for r in records:
            if r.final is not None:
                hib = bool(r.final.summary.get("higher_is_better", True))
                break
        return TaskInfo(robot, hib, None, "score", demo)


def worst_reference(task: Any) -> tuple[float | None, str]:
    """The score the late-collapse rule measures distances from (see :func:`stability`).

    Higher is better: zero (no step balanced, no forward progress). Lower is better: the
    score of doing nothing useful — the time limit for steps-to-goal tasks (the goal never
    reached), the start's distance from the goal for the drone (never leaving the start
    square). None when the task gives no such reference.
    """
    if task.higher_is_better:
        return 0.0, "zero"
    if "steps" in task.score_name:
        return float(task.time_limit), f"the time limit {task.time_limit} (goal never reached)"
    start, goal = getattr(task, "start_center", None), getattr(task, "goal", None)
    if start is not None and goal is not None:
        d = float(np.hypot(start[0] - goal[0], start[1] - goal[1]))
        return d, f"{d:.3g}, the start square's distance from the goal (never leaving it)"
    return None, ""


def collect(
    out: str | Path, suite: Suite | None = None, reps: int = DEFAULT_REPS, which: str = "final"
) -> Results:
    """Read a result store into per-(robot, method, variant) groups with their statistics.

    The newest stored record of every (robot, method, variant, seed) is used; when the
    store knows the keys of the last suite run, only those cells count, and a record whose
    hash differs from the expected one (older code or configuration) is marked stale.
    """
    out = Path(out)
    store = ResultStore(out, readonly=True)  # reading a store never changes it
    try:
        if suite is None:
            meta = store.get_meta("suite")
            if meta and meta.get("text"):
                suite = parse_suite(meta["text"], source=meta.get("source", "<store>"))
        expected = [tuple(k) for k in store.get_meta("expected_keys", []) or []]
        notes = list(store.get_meta("notes", []) or [])
        latest = store.latest(status="done")
        failed_latest = store.latest(status="failed")
        sessions = store.sessions()
    finally:
        store.close()
    expected_hash = {tuple(k[:4]): k[4] for k in expected}
    if expected:
        wanted = set(expected_hash)
        latest = {k: v for k, v in latest.items() if k in wanted}
    failed = [
        rec
        for k, rec in failed_latest.items()
        if (not expected or k in expected_hash)
        and (k not in latest or latest[k].finished_at < rec.finished_at)
        and rec.hash == expected_hash.get(k, rec.hash)
    ]
    missing = [k for k in expected_hash if k not in latest and k not in {f.key[:4] for f in failed}]

    by_group: dict[tuple[str, str, str], list[CellRecord]] = {}
    for (robot, method, variant, _seed), rec in sorted(latest.items(), key=lambda kv: kv[0]):
        by_group.setdefault((robot, method, variant), []).append(rec)
    tasks: dict[str, TaskInfo] = {}
    for robot in sorted({k[0] for k in by_group} | {f.robot for f in failed}):
        recs = [r for k, rs in by_group.items() if k[0] == robot for r in rs]
        recs += [f for f in failed if f.robot == robot]
        tasks[robot] = _task_info(robot, suite, recs)

    groups: dict[tuple[str, str, str], GroupResult] = {}
    for key, recs in by_group.items():
        recs = [r for r in recs if which in r.evaluations]
        if not recs:
            continue
        lengths = {len(r.evaluations[which].scores) for r in recs}
        hashes = {r.evaluations[which].initial_states for r in recs}
        if len(lengths) != 1 or len(hashes) != 1:
            notes.append(
                f"{key}: seeds were evaluated on different initial-state sets; kept the newest"
            )
            recs = [recs[-1]]
        stale = any(
            expected_hash.get((r.robot, r.method, r.variant, r.seed), r.hash) != r.hash
            for r in recs
        )
        groups[key] = GroupResult(
            robot=key[0],
            method=key[1],
            variant=key[2],
            records=recs,
            scores=np.stack([r.evaluations[which].scores for r in recs]),
            success=np.stack([r.evaluations[which].success for r in recs]),
            initial_states=recs[0].evaluations[which].initial_states,
            stale=stale,
            aliases=tuple(recs[0].cell.get("aliases") or ()),
        )
    for g in groups.values():
        info = tasks[g.robot]
        ref = groups.get((g.robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""), "default"))
        demo = None
        if ref is not None and ref is not g and ref.initial_states == g.initial_states:
            demo = ref.scores
        elif ref is not None and ref is not g:
            notes.append(
                f"{g.robot} {g.method} [{g.variant}]: evaluated on other initial states than "
                f"the demonstrator; no paired win rate"
            )
        g.stats = summarize(
            g.scores,
            demonstrator=demo,
            higher_is_better=info.higher_is_better,
            cap=info.score_cap,
            success=g.success,
            reps=reps,
        )
    return Results(out, suite, tasks, groups, failed, missing, notes, sessions, reps)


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


def _num(x: float | None, digits: int | None = None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if digits is None:
        digits = _digits(x)
    return f"{x:.{digits}f}"


def _pct(x: float | None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{100 * x:.1f} %"


def mean_std(g: GroupResult | None) -> str:
    """The paper's ``mean ± std``."""
    if g is None:
        return "–"
    s = g.stats
    digits = _digits(s["mean"])
    text = f"{_num(s['mean'], digits)} ± {_num(s['std'], digits)}"
    return text + (" †" if g.stale else "")


def iqm_ci(g: GroupResult) -> str:
    s = g.stats
    return f"{_num(s['iqm'])} [{_num(s['iqm_low'])}, {_num(s['iqm_high'])}]"


def win_text(g: GroupResult) -> str:
    s = g.stats
    if "win" not in s:
        return "–"
    return f"{_pct(s['win'])} / {_pct(s['tie'])} / {_pct(s['loss'])}"


@dataclass
class Table:
    """One table: the paper layout (``header``/``rows`` of strings) and its long form."""

    name: str
    title: str
    header: list[str]
    rows: list[list[str]]
    groups: list[tuple[str, str, GroupResult]]  # (row label, column label, group)
    notes: list[str]
    extra_csv: list[dict[str, Any]] = field(default_factory=list)  # rows without a group
    details_title: str = "Details: median, IQM, win rate"

    def markdown(self) -> str:
        lines = [f"### {self.title}", ""]
        if not self.rows:
            lines.append("_No results for this table in this suite._")
            lines += ["", *[f"* {n}" for n in self.notes]]
            return "\n".join(lines) + "\n"
        lines += [_md_row(self.header), _md_row(["---"] * len(self.header))]
        lines += [_md_row(r) for r in self.rows]
        notes = list(self.notes)
        if any(g.stale for _, _, g in self.groups):
            notes.append(
                "† produced by other code than the last run started with (an older result, "
                "or the package changed while the suite ran; see the notes)"
            )
        lines += ["", *[f"* {n}" for n in notes], ""]
        lines += [f"<details><summary>{self.details_title}</summary>", ""]
        long_header, long_rows = self.long_form()
        lines += [_md_row(long_header), _md_row(["---"] * len(long_header))]
        lines += [_md_row(r) for r in long_rows]
        lines += ["", "</details>", ""]
        return "\n".join(lines)

    def long_form(self) -> tuple[list[str], list[list[str]]]:
        header = [
            "row",
            "task",
            "method [variant]",
            "seeds",
            "states",
            "mean ± std",
            "median",
            "IQM [95% CI]",
            "CI, seeds resampled too",
            "per-seed means",
            "win / tie / loss vs demo",
            "demo at cap",
            "max win",
        ]
        rows = []
        for row, _col, g in self.groups:
            s = g.stats
            rows.append(
                [
                    row,
                    g.robot,
                    f"{g.method} [{g.variant}]",
                    str(s["n_seeds"]),
                    str(s["n_states"]),
                    mean_std(g),
                    _num(s["median"]),
                    iqm_ci(g),
                    f"[{_num(s['iqm_seeds_low'])}, {_num(s['iqm_seeds_high'])}]",
                    ", ".join(_num(m) for m in s["seed_means"]),
                    win_text(g),
                    _pct(s.get("demo_cap_share")),
                    _pct(s.get("max_win")) if "max_win" in s else "–",
                ]
            )
        return header, rows

    def csv_rows(self) -> list[dict[str, Any]]:
        out = []
        for row, col, g in self.groups:
            s = g.stats
            out.append(
                {
                    "table": self.name,
                    "row": row,
                    "column": col,
                    "robot": g.robot,
                    "method": g.method,
                    "variant": g.variant,
                    "aliases": ";".join(g.aliases),
                    "seeds": ";".join(str(x) for x in g.seeds),
                    "n_seeds": s["n_seeds"],
                    "n_states": s["n_states"],
                    "mean": s["mean"],
                    "std": s["std"],
                    "median": s["median"],
                    "iqm": s["iqm"],
                    "iqm_ci_low": s["iqm_low"],
                    "iqm_ci_high": s["iqm_high"],
                    "iqm_ci_seeds_low": s["iqm_seeds_low"],
                    "iqm_ci_seeds_high": s["iqm_seeds_high"],
                    "seed_means": ";".join(f"{m:.6g}" for m in s["seed_means"]),
                    "seed_std": s["seed_std"],
                    "success_rate": s.get("success_rate"),
                    "win": s.get("win"),
                    "tie": s.get("tie"),
                    "loss": s.get("loss"),
                    "demo_cap_share": s.get("demo_cap_share"),
                    "max_win": s.get("max_win"),
                    "stale": g.stale,
                    **self._csv_extra(row, col, g),
                }
            )
        return out + list(self.extra_csv)

    def _csv_extra(self, row: str, col: str, g: GroupResult) -> dict[str, Any]:
        """Columns a table adds to its CSV rows (Table 3: demonstrations, env steps)."""
        if self.name != "table3" or not g.kind_is_train():
            return {}
        return training_counts(g)

    def latex(self) -> str:
        cols = "l" + "c" * (len(self.header) - 1)
        lines = [
            "% generated by benchmarks/report.py",
            "\\begin{table}[t]",
            "\\centering",
            f"\\caption{{{_tex(self.title)}}}",
            f"\\begin{{tabular}}{{{cols}}}",
            "\\toprule",
            " & ".join(_tex(h) for h in self.header) + " \\\\",
            "\\midrule",
        ]
        lines += [" & ".join(_tex(c) for c in r) + " \\\\" for r in self.rows]
        lines += ["\\bottomrule", "\\end{tabular}", "\\end{table}", ""]
        long_header, long_rows = self.long_form()
        lines += [
            "\\begin{table}[t]",
            "\\centering\\scriptsize",
            f"\\caption{{{_tex(self.title)}: details}}",
            f"\\begin{{tabular}}{{{'l' * len(long_header)}}}",
            "\\toprule",
            " & ".join(_tex(h) for h in long_header) + " \\\\",
            "\\midrule",
        ]
        lines += [" & ".join(_tex(c) for c in r) + " \\\\" for r in long_rows]
        lines += ["\\bottomrule", "\\end{tabular}", "\\end{table}", ""]
        return "\n".join(lines)


def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _tex(text: str) -> str:
    repl = {
        "\\": "\\textbackslash{}",
        "&": "\\&",
        "%": "\\%",
        "_": "\\_",
        "#": "\\#",
        "$": "\\$",
        "{": "\\{",
        "}": "\\}",
    }
    out = "".join(repl.get(ch, ch) for ch in text)
    return (
        out.replace("±", "$\\pm$")
        .replace("Γ", "$\\Gamma$")
        .replace("ρ", "$\\rho$")
        .replace("–", "--")
        .replace("†", "$^\\dagger$")
    )


# -- the tables -----------------------------------------------------------------------------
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
                f"it already reaches the cap {info.score_cap:g} on {_pct(share)} of the "
                f"{ref.stats['n_states']} initial states, so the highest possible win rate "
                f"is {_pct(1 - share)}"
            )
        notes.append(
            f"**{robot}** ({info.score_name}, {direction} is better): measured against "
            f"`{info.demonstrator}`; {cap}."
        )
    return notes


def _common_notes(res: Results, robots: list[str]) -> list[str]:
    notes = demonstrator_notes(res, robots)
    notes.append(
        "Cells: mean ± std over all seeds × initial states (population std), as the paper "
        "prints them. Win / tie / loss: share of (seed, initial state) pairs where the method "
        "is strictly better than / equal to / worse than the demonstrator on the same state."
    )
    return notes


def table1(res: Results) -> Table:
    robots = res.robots
    header = ["Task", "RPCL", "Demonstrator", "AC with env reward", "paper (RPCL / Demo / AC)"]
    rows, groups = [], []
    for robot in robots:
        info = res.tasks[robot]
        demo_method = DEMONSTRATOR_PREFIX + (info.demonstrator or "")
        cells = [
            res.group(robot, "rpcl"),
            res.group(robot, demo_method),
            res.group(robot, "ac-env"),
        ]
        if not any(cells):
            continue
        paper = PAPER_TABLE1.get(robot)
        paper_text = (
            f"{paper['rpcl']} / {paper['demonstrator']} / {paper['ac-env']}" if paper else "–"
        )
        texts = [mean_std(c) for c in cells]
        if cells[0] is not None and reward_text(cells[0].records).startswith("degenerate"):
            texts[0] += " (g degenerate)"
        rows.append([robot, *texts, paper_text])
        labels = ("RPCL", f"Demonstrator ({info.demonstrator})", "AC env")
        for label, c in zip(labels, cells, strict=True):
            if c is not None:
                groups.append((robot, label, c))
    notes = _common_notes(res, robots)
    notes.append(
        "Paper column: the paper's Table 1 (gym CartPole-v0 with a 1000-step limit, "
        "MountainCar-v0, MountainCarContinuous-v0; its own demonstrators, 1000 initial states)."
    )
    notes.append(
        "`(g degenerate)`: RPCL's learned reward is saturated or near-constant on the probe "
        "set (rpcl.diagnostics) on at least one seed; see the verdict and the ablation."
    )
    return Table(
        "table1", "Table 1: RPCL vs demonstrator vs AC with env reward", header, rows, groups, notes
    )


def _gamma_groups(res: Results) -> dict[tuple[float, ...], dict[str, GroupResult]]:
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


def table2(res: Results) -> Table:
    by_gamma = _gamma_groups(res)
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
    notes = _common_notes(res, robots)
    if len(by_gamma) < 2:
        notes.append(
            "Only one Γ set in this suite: the `paper` preset runs the paper's four "
            "([0.9], [0.995], [0.9, 0.995], [0.9, 0.99, 0.995])."
        )
    return Table(
        "table2", "Table 2: effect of the discount set Γ (RPCL)", header, rows, groups, notes
    )


def _method_rows(res: Results, methods: list[str]) -> list[tuple[str, str, str]]:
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


def _methods_table(
    res: Results,
    name: str,
    title: str,
    methods: list[str],
    gamma_only_ok: bool = True,
    default_only: bool = False,
) -> Table:
    robots = res.robots
    gamma_keys = {
        (g.robot, g.method, g.variant)
        for d in _gamma_groups(res).values()
        for g in d.values()
        if g.variant != DEFAULT_VARIANT
    }
    header = ["Method", *robots]
    rows, groups = [], []
    for label, m, v in _method_rows(res, methods):
        if default_only and v != DEFAULT_VARIANT:
            continue
        cells = {r: res.groups.get((r, m, v)) for r in robots}
        cells = {r: c for r, c in cells.items() if c is not None}
        if not gamma_only_ok:
            cells = {r: c for r, c in cells.items() if (r, m, v) not in gamma_keys}
        if not cells:
            continue
        rows.append([label, *[mean_std(cells.get(r)) for r in robots]])
        groups += [(label, r, c) for r, c in cells.items()]
    # The demonstrator row, last.
    demo_cells = {}
    for r in robots:
        info = res.tasks[r]
        g = res.group(r, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        if g is not None:
            demo_cells[r] = g
    if demo_cells:
        names = sorted({res.tasks[r].demonstrator for r in demo_cells})
        label = "Demonstrator (" + ", ".join(str(n) for n in names) + ")"
        rows.append([label, *[mean_std(demo_cells.get(r)) for r in robots]])
        groups += [(label, r, c) for r, c in demo_cells.items()]
    return Table(name, title, header, rows, groups, _common_notes(res, robots))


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
        why = divergence(r.error)
        if why:
            reasons.append(f"seed {r.seed} diverged {why}")
        else:
            last = (r.error or "").strip().splitlines()[-1:] or ["?"]
            reasons.append(f"seed {r.seed} failed: {last[0][:120]}")
    n = len(records)
    every_diverged = all(divergence(r.error) for r in records)
    head = "diverged" if every_diverged else "failed"
    if total and total > n:
        head = f"{n} of {total} seeds {head}"
    return f"{head} ({'; '.join(reasons)})"


def _learning_rows(res: Results, methods: list[str]) -> list[tuple[str, str, str]]:
    """(label, method, variant) rows of these methods: done groups and failed-only ones."""
    rows = _method_rows(res, methods)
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
    for label, m, v in _learning_rows(res, methods):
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
                extra.append(_failed_csv("table3", label, r, m, v, fails))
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
    notes = _common_notes(res, robots)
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


def _failed_csv(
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


def _subset(g: GroupResult, seeds: list[int], res: Results) -> GroupResult:
    """``g`` restricted to ``seeds`` (statistics recomputed; paired with the demonstrator)."""
    keep = [i for i, r in enumerate(g.records) if r.seed in seeds]
    if len(keep) == len(g.records):
        return g
    sub = GroupResult(
        robot=g.robot,
        method=g.method,
        variant=g.variant,
        records=[g.records[i] for i in keep],
        scores=g.scores[keep],
        success=g.success[keep],
        initial_states=g.initial_states,
        stale=g.stale,
        aliases=g.aliases,
    )
    info = res.tasks[g.robot]
    ref = res.group(g.robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
    demo = ref.scores if ref is not None and ref.initial_states == g.initial_states else None
    sub.stats = summarize(
        sub.scores,
        demonstrator=demo,
        higher_is_better=info.higher_is_better,
        cap=info.score_cap,
        success=sub.success,
        reps=int(res.reps),
    )
    return sub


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
        for d in _gamma_groups(res).values()
        for g in d.values()
        if g.variant != DEFAULT_VARIANT
    }
    for robot in res.robots:
        entries = []
        for label, m, v in _learning_rows(res, list(ABLATION_METHODS)):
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
                extra.append(_failed_csv("ablation", label, robot, m, v, fails))
                continue
            sub = _subset(g, common, res) if common else g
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
    notes = _common_notes(res, res.robots) + notes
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
                    _num(g.stats["median"]),
                    _pct(g.stats.get("success_rate")),
                    _pct(g.stats["cap_share"]),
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


# -- stability across training: final vs best snapshot -------------------------------------
COLLAPSE_FRACTION = 0.5
MIN_LEARNED_FRACTION = 0.1


def late_collapse(
    final: float,
    best: float | None,
    worst: float | None,
    higher_is_better: bool,
    scale: float | None = None,
) -> bool | None:
    """The late-collapse rule: is the final policy much worse than the run's best snapshot?

    A seed collapsed late when its final score is worse than its best snapshot's by more
    than ``COLLAPSE_FRACTION`` (50 %) of the distance of that best score from the task's
    reference worst score (:func:`worst_reference`: zero where higher is better, the time
    limit for steps-to-goal). For the cart-pole: best 1000 steps, collapse when the final
    policy balances fewer than 500. A best that never got away from the worst has nothing
    to lose (False): with ``scale`` (the reference demonstrator's distance from the worst)
    the best must be at least ``MIN_LEARNED_FRACTION`` (10 %) of it away from the worst —
    a cart-pole seed whose best snapshot balanced 18 steps did not collapse when it ends at
    9. None when undefined (no snapshots, or no reference worst score).
    """
    if best is None or worst is None:
        return None
    room = (best - worst) if higher_is_better else (worst - best)
    if room <= 0 or (scale is not None and room < MIN_LEARNED_FRACTION * abs(scale)):
        return False
    drop = (best - final) if higher_is_better else (final - best)
    return bool(drop > COLLAPSE_FRACTION * room)


def demonstrator_scale(res: Results, robot: str) -> float | None:
    """The reference demonstrator's mean distance from the task's worst score."""
    info = res.tasks.get(robot)
    if info is None or info.worst is None:
        return None
    demo = res.group(robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
    return None if demo is None else abs(demo.stats["mean"] - info.worst)


@dataclass
class SeedStability:
    """One training seed: final score, the snapshots' mean scores and the collapse test."""

    seed: int
    final: float
    snapshots: list[tuple[int, float]]  # (episode, mean score on the evaluation states)
    best: float | None
    best_episode: int | None
    collapse: bool | None


def seed_stability(
    rec: CellRecord, info: TaskInfo, scale: float | None = None
) -> SeedStability | None:
    """Final and best-snapshot mean scores of one stored training cell."""
    if rec.final is None:
        return None
    final = float(np.mean(rec.final.scores))
    snaps = [(s.episode, float(np.mean(s.scores))) for s in rec.snapshots]
    best = best_ep = None
    if snaps:
        pick = max if info.higher_is_better else min
        best_ep, best = pick(snaps, key=lambda t: t[1])
    return SeedStability(
        rec.seed,
        final,
        snaps,
        best,
        best_ep,
        late_collapse(final, best, info.worst, info.higher_is_better, scale),
    )


def stability(res: Results) -> list[tuple[GroupResult, list[SeedStability]]]:
    """Every learning group with its seeds' stability (in table order)."""
    out = []
    for robot in res.robots:
        for g in res.groups.values():
            if g.robot != robot or not g.kind_is_train():
                continue
            scale = demonstrator_scale(res, robot)
            seeds = [x for r in g.records if (x := seed_stability(r, res.tasks[robot], scale))]
            out.append((g, seeds))
    order = {m: i for i, m in enumerate(["rpcl", *CONTROLS, *IRL_BASELINES])}
    robots = {r: i for i, r in enumerate(res.robots)}
    out.sort(
        key=lambda t: (
            robots.get(t[0].robot, 99),
            order.get(t[0].method, 99),
            t[0].variant != DEFAULT_VARIANT,
            t[0].variant,
        )
    )
    return out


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
                    _num(st.final),
                    _num(st.best),
                    str(st.best_episode) if st.best_episode is not None else "–",
                    str(len(st.snapshots)),
                    _yes_no(st.collapse),
                    ", ".join(f"{e}: {_num(v)}" for e, v in st.snapshots) or "–",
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
                    ", ".join(_num(st.final) for st in seeds),
                    ", ".join(
                        f"{_num(st.best)} @ {st.best_episode}" if st.best is not None else "–"
                        for st in seeds
                    ),
                    _num(float(np.mean([st.final for st in seeds]))) if seeds else "–",
                    _num(float(np.mean([st.best for st in have]))) if have else "–",
                    count,
                ],
            )
        )
        per_seed += [(label, g, st) for st in seeds]
    for r in res.robots:  # groups that only failed
        for label, m, v in _learning_rows(res, sorted({f.method for f in res.failed})):
            fails = res.failures(r, m, v)
            if not fails or (r, m, v) in listed:
                continue
            listed.add((r, m, v))
            seeds_text = ", ".join(str(f.seed) for f in fails)
            row = [r, label, seeds_text, "–", "–", "–", "–", failure_text(fails)]
            keyed.append((order(r, m, v), row))
            extra.append(_failed_csv("stability", label, r, m, v, fails))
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


def build_tables(res: Results) -> list[Table]:
    """All tables of the report."""
    return [
        table1(res),
        table2(res),
        table3(res),
        table_ablation(res),
        table_stability(res),
        table_demonstrators(res),
    ]


# -- writing --------------------------------------------------------------------------------
def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def write_tables(res: Results, tables: list[Table], folder: Path) -> dict[str, dict[str, Path]]:
    """Write each table as ``.md``, ``.csv`` and ``.tex`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths: dict[str, dict[str, Path]] = {}
    for t in tables:
        p = {ext: folder / f"{t.name}.{ext}" for ext in ("md", "csv", "tex")}
        _write(p["md"], t.markdown())
        _write(p["tex"], t.latex())
        rows = t.csv_rows()
        tmp = p["csv"].with_name(p["csv"].name + ".tmp")
        with tmp.open("w", newline="") as fh:
            fields = list(dict.fromkeys(k for r in rows for k in r)) or ["table", "row", "column"]
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)
        tmp.replace(p["csv"])
        paths[t.name] = p
    return paths


def write_report(
    out: str | Path, suite: Suite | None = None, figures: bool = True, reps: int = DEFAULT_REPS
) -> Path:
    """Write ``report.md``, ``tables/`` and ``figures/`` into the output folder ``out``."""
    out = Path(out)
    res = collect(out, suite=suite, reps=reps)
    tables = build_tables(res)
    table_paths = write_tables(res, tables, out / "tables")
    figure_paths: dict[str, list[Path]] = {}
    figure_errors: list[str] = []
    if figures:
        from benchmarks.figures import make_figures

        figure_paths, figure_errors = make_figures(res, out / "figures")
    summary = {
        "groups": {
            f"{g.robot}|{g.method}|{g.variant}": {k: v for k, v in g.stats.items()}
            for g in res.groups.values()
        },
        "failed": [r.cell_id for r in res.failed],
        "missing": [list(k) for k in res.missing],
    }
    _write(out / "summary.json", json.dumps(summary, indent=1))
    text = render_report(res, tables, table_paths, figure_paths, figure_errors)
    _write(out / "report.md", text)
    return out / "report.md"


def _rel(path: Path, base: Path) -> str:
    try:
        return str(path.relative_to(base))
    except ValueError:
        return str(path)


def render_report(
    res: Results,
    tables: list[Table],
    table_paths: dict[str, dict[str, Path]],
    figure_paths: dict[str, list[Path]],
    figure_errors: list[str],
) -> str:
    out = res.out
    suite = res.suite
    sessions = res.sessions
    last = sessions[-1] if sessions else {}
    machine = last.get("machine", {})
    wall = sum(
        (s["finished_at"] or s["started_at"]) - s["started_at"]
        for s in sessions
        if s.get("finished_at")
    )
    cell_time = sum(r.wall_time_s or 0 for g in res.groups.values() for r in g.records)
    seeds = sorted({s for g in res.groups.values() for s in g.seeds if g.kind_is_train()})
    name = suite.name if suite else "?"
    preset_arg = (
        name
        if suite and suite.source.endswith(f"presets/{name}.toml")
        else (suite.source if suite else "?")
    )
    lines = [
        f"# RPCL Bench report: suite `{name}`",
        "",
        f"{suite.description.strip()}" if suite and suite.description else "",
        "",
        "## Run",
        "",
        f"* Generated {time.strftime('%Y-%m-%d %H:%M:%S')}; results store "
        f"`{_rel(out / 'results.sqlite', out)}`.",
        f"* Regenerate: `rpcl bench --preset {preset_arg} --out {out}` (finished cells are "
        f"read from the store, not re-run), or the report alone: "
        f"`python -m benchmarks.report {out}`.",
        f"* Machine: {machine.get('cpu_count', '?')} CPUs, {machine.get('platform', '?')}, "
        f"Python {machine.get('python', '?')}, host `{machine.get('host', '?')}`.",
        "* Packages: "
        + ", ".join(f"{k} {v}" for k, v in (machine.get("versions") or {}).items() if v),
        f"* Seeds: {', '.join(map(str, seeds)) or '–'}; evaluation states per task: "
        + ", ".join(f"{g.robot} {g.stats['n_states']}" for g in _one_per_robot(res)),
        f"* Wall time: {wall / 60:.1f} min over {len(sessions)} session(s) "
        f"({', '.join(str(s['backend']) + '×' + str(s['workers']) for s in sessions)}); "
        f"cell time (sum over cells) {cell_time / 60:.1f} min.",
        f"* Source hash of the last session: `{last.get('source_hash', '?')}`; "
        f"command: `{last.get('command', '?')}`.",
        f"* Cells: {sum(len(g.records) for g in res.groups.values())} done, "
        f"{len(res.failed)} failed ({sum(1 for r in res.failed if divergence(r.error))} "
        f"of them diverged in training), {len(res.missing)} missing.",
        *budget_lines(res),
        "",
    ]
    lines = lines[:2] + verdict_markdown(res) + lines[2:]  # the verdict first
    if res.notes:
        lines += ["## Notes", "", *[f"* {n}" for n in res.notes], ""]
    lines += [
        "## Tables",
        "",
        "Files: "
        + "; ".join(
            f"{t.name} ("
            + ", ".join(
                f"[{ext}]({_rel(p, out)})" for ext, p in table_paths.get(t.name, {}).items()
            )
            + ")"
            for t in tables
        ),
        "",
        "Statistics: IQM = interquartile mean; its 95 % interval is a stratified bootstrap "
        "(Agarwal et al., NeurIPS 2021) with the seeds as strata, resampling each seed's "
        "initial states (2000 replicates, percentile interval): the uncertainty from the "
        "evaluation sample, given the trained runs. The next column resamples the seeds "
        "too (two-stage bootstrap), so it carries the seed-to-seed spread, as do the "
        "per-seed means; with 2 seeds read it as indicative. † marks results from another "
        "code/config hash than the last run's.",
        "",
    ]
    for t in tables:
        lines.append(t.markdown())
    lines += ["## Figures", ""]
    if not figure_paths:
        lines.append("_No figures._")
    for title, paths in figure_paths.items():
        pngs = [p for p in paths if p.suffix == ".png"]
        for p in pngs:
            pdf = p.with_suffix(".pdf")
            lines += [
                f"**{title}** ({_rel(p, out)}, [pdf]({_rel(pdf, out)}))",
                "",
                f"![{title}]({_rel(p, out)})",
                "",
            ]
    for err in figure_errors:
        lines.append(f"* figure skipped: {err}")
    lines.append("")
    if res.failed:
        lines += ["## Failed cells", ""]
        for r in res.failed:
            last_line = (r.error or "").strip().splitlines()[-1:] or ["?"]
            lines += [
                f"<details><summary>{r.robot} {r.method} [{r.variant}] seed {r.seed}: "
                f"{last_line[0]}</summary>",
                "",
                "```",
                (r.error or "").strip(),
                "```",
                "",
                "</details>",
                "",
            ]
    if res.missing:
        lines += ["## Missing cells (not run yet, or interrupted)", ""]
        lines += [f"* {k[0]} {k[1]} [{k[2]}] seed {k[3]}" for k in res.missing]
        lines.append("")
    if suite is not None:
        lines += ["## Suite definition", "", f"From `{suite.source}`:", "", "```toml"]
        lines += [suite.text.strip(), "```", ""]
    return "\n".join(lines)


def budget_lines(res: Results) -> list[str]:
    """Per task: each learning method's seeds and budget E, as run (from the store)."""
    lines = []
    for robot in res.robots:
        parts = []
        keys = {(g.method, g.variant) for g in res.groups.values() if g.robot == robot}
        keys |= {(r.method, r.variant) for r in res.failed if r.robot == robot}
        for method, variant in sorted(keys):
            if method.startswith(DEMONSTRATOR_PREFIX):
                continue
            g = res.groups.get((robot, method, variant))
            recs = list(g.records if g else []) + res.failures(robot, method, variant)
            seeds = sorted({r.seed for r in recs})
            eps = sorted({r.cell.get("episodes") for r in recs if r.cell.get("episodes")})
            name = method + ("" if variant == DEFAULT_VARIANT else f" [{variant}]")
            e = "/".join(str(x) for x in eps) or "?"
            parts.append(f"{name} E={e} × {len(seeds)} seed{'s' if len(seeds) != 1 else ''}")
        if parts:
            n = next((g.stats["n_states"] for g in res.groups.values() if g.robot == robot), "?")
            lines.append(f"  * {robot} ({n} evaluation states): " + "; ".join(parts) + ".")
    if lines:
        lines.insert(0, "* Budgets as run (E: episodes, or BC epochs / MaxEnt iterations):")
    return lines


def _one_per_robot(res: Results) -> list[GroupResult]:
    seen: dict[str, GroupResult] = {}
    for g in res.groups.values():
        seen.setdefault(g.robot, g)
    return [seen[r] for r in res.robots if r in seen]


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.report DIR [--no-figures]``: rewrite the report of DIR."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m benchmarks.report", description=main.__doc__)
    p.add_argument("out", metavar="DIR", help="a suite's output folder (holds results.sqlite)")
    p.add_argument("--no-figures", action="store_true")
    args = p.parse_args(argv)
    if not (Path(args.out) / "results.sqlite").exists():
        print(f"no results store in {args.out}", file=sys.stderr)
        return 2
    from robots import RobotError

    try:
        print(write_report(args.out, figures=not args.no_figures))
    except RobotError as exc:  # a damaged or foreign store: one line, exit 2
        print(f"python -m benchmarks.report: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
