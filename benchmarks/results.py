"""The results model: a suite's result store read into groups with their statistics, and
the stability analysis of training (final policy vs best snapshot, late collapses).

:func:`collect` reads the newest stored record of every (robot, method, variant, seed) into
:class:`GroupResult` s (all seeds of one robot, method and variant, with their statistics
against the reference demonstrator) inside one :class:`Results`; the tables, the figures,
the verdict, ``rpcl bench check`` and ``benchmarks.reference`` all read a :class:`Results`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.stats import DEFAULT_REPS, summarize
from benchmarks.store import EARLY_STOP, CellRecord, ResultStore
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX, Suite, expand, parse_suite

IRL_BASELINES = ("bc", "gail", "max-margin", "maxent")
CONTROLS = ("rpcl-rho0", "constant-reward", "frozen-reward", "ac-env")
# A seed's policy succeeds when it succeeds from this share of the states (the selection
# rule's validation states, the seeds table's evaluation states).
SUCCESS_RATE = 0.9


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
    # The early-stopped policies (evaluation ``early-stop``) of the cells that have one,
    # keyed like ``groups``: chosen on validation states by the experimenter, reported
    # beside the final policies; every other table and the verdict read ``groups``.
    early_stop: dict[tuple[str, str, str], GroupResult] = field(default_factory=dict)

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


ANY_HASH = "*"  # an expected cell of collect(cells=...): any stored record of it counts


def suite_cells(suite: Suite) -> list[tuple[str, str, str, int]]:
    """The ``(robot, method, variant, seed)`` of every cell of ``suite``, for :func:`collect`."""
    return [(c.robot, c.method, c.variant, c.seed) for c in expand(suite).cells]


def collect(
    out: str | Path,
    suite: Suite | None = None,
    reps: int = DEFAULT_REPS,
    which: str = "final",
    cells: list[tuple[str, str, str, int]] | None = None,
) -> Results:
    """Read a result store into per-(robot, method, variant) groups with their statistics.

    The newest stored record of every (robot, method, variant, seed) is used; when the
    store knows the keys of the last suite run, only those cells count, and a record whose
    hash differs from the expected one (older code or configuration) is marked stale.

    ``cells`` — ``(robot, method, variant, seed)`` keys, e.g. a whole suite's
    (:func:`suite_cells`) — replaces the last run's keys: a store filled in phases, each run
    from its own commit with a part of one suite, is reported as that suite. Each cell's
    newest record counts whatever code it ran from (nothing is marked stale); a cell
    without one is missing.
    """
    out = Path(out)
    store = ResultStore(out, readonly=True)  # reading a store never changes it
    try:
        if suite is None:
            meta = store.get_meta("suite")
            if meta and meta.get("text"):
                suite = parse_suite(meta["text"], source=meta.get("source", "<store>"))
        if cells is None:
            expected = [tuple(k) for k in store.get_meta("expected_keys", []) or []]
        else:
            expected = [(*k, ANY_HASH) for k in cells]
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
        and expected_hash.get(k, rec.hash) in (rec.hash, ANY_HASH)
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

    groups = _groups(by_group, which, expected_hash, notes)
    # The early-stopped policies of the cells that have one (suite option ``early_stop``),
    # beside the final ones: the experimenter's selection on validation states.
    early = _groups(by_group, EARLY_STOP, expected_hash, []) if which == "final" else {}
    for gs in (groups, early):
        for g in gs.values():
            info = tasks[g.robot]
            ref = groups.get((g.robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""), "default"))
            demo = None
            if ref is not None and ref is not g and ref.initial_states == g.initial_states:
                demo = ref.scores
            elif ref is not None and ref is not g and gs is groups:
                notes.append(
                    f"{g.robot} {g.method} [{g.variant}]: evaluated on other initial states "
                    f"than the demonstrator; no paired win rate"
                )
            g.stats = _statistics(g, info, demo, reps)
    return Results(out, suite, tasks, groups, failed, missing, notes, sessions, reps, early)


def _groups(
    by_group: dict[tuple[str, str, str], list[CellRecord]],
    which: str,
    expected_hash: dict[tuple, str],
    notes: list[str],
) -> dict[tuple[str, str, str], GroupResult]:
    """The groups of the records that have the evaluation ``which`` (statistics later)."""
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
            expected_hash.get((r.robot, r.method, r.variant, r.seed), r.hash)
            not in (r.hash, ANY_HASH)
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
    return groups


def subset(g: GroupResult, seeds: list[int], res: Results) -> GroupResult:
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
    sub.stats = _statistics(sub, info, demo, int(res.reps))
    return sub


def _statistics(
    g: GroupResult, info: TaskInfo, demonstrator: np.ndarray | None, reps: int
) -> dict[str, Any]:
    """:func:`benchmarks.stats.summarize` of a group on its task (direction, score cap),
    paired with the demonstrator's scores on the same states when given."""
    return summarize(
        g.scores,
        demonstrator=demonstrator,
        higher_is_better=info.higher_is_better,
        cap=info.score_cap,
        success=g.success,
        reps=reps,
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
    # The early-stopped choice on validation states (suite option ``early_stop``): True when
    # the cell has one; its snapshot episode, None for the final checkpoint.
    early_stopped: bool = False
    early_stop_episode: int | None = None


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
    early = rec.evaluations.get(EARLY_STOP)
    choice = ((early.summary or {}).get("early_stop") or {}) if early is not None else {}
    return SeedStability(
        rec.seed,
        final,
        snaps,
        best,
        best_ep,
        late_collapse(final, best, info.worst, info.higher_is_better, scale),
        early_stopped=early is not None,
        early_stop_episode=choice.get("chosen_episode"),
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
