"""A suite expanded into cells: every name resolved, methods that do not apply skipped with
a note, duplicate configurations run once (:func:`expand`)."""

from __future__ import annotations

import json
from functools import cache
from typing import Any

from benchmarks.suite.model import (
    DEFAULT_VARIANT,
    DEMONSTRATOR_PREFIX,
    Cell,
    Expansion,
    Suite,
    SuiteError,
)
from robots import RobotError

MAX_CELLS = 20_000  # training cells one suite asks for (benchmarks/README.md); paper: 720


@cache
def _registered_tasks() -> tuple[str, ...]:
    from robots import task_ids

    return tuple(task_ids())


def available_methods() -> list[str]:
    """Training methods ``rpcl.train.train_run`` knows (its ``METHODS`` registry)."""
    import rpcl.train as train

    names = list(getattr(train, "METHODS", {}))
    extra = getattr(train, "available_methods", None)
    if callable(extra):
        names += [m for m in extra() if m not in names]
    return names


def method_supports(method: str, task: Any) -> str | None:
    """Why ``method`` cannot run on ``task`` (None when it can).

    A trainer class may say so itself with a ``supports(task) -> bool`` classmethod; MaxEnt
    IRL (``rpcl.baselines.maxent``) builds a tabular model of the discrete MountainCar and
    refuses any other task when it is constructed, so it is checked here by name.
    """
    from rpcl import baselines

    if method not in baselines.BASELINES:
        return None
    cls = baselines.baseline_class(method)
    supports = getattr(cls, "supports", None)
    if callable(supports):
        return None if supports(task) else f"{method} does not support {task.task_id}"
    if method == "maxent" and not (task.name == "mountaincar" and task.action_spec.discrete):
        return "maxent needs a tabular model: it runs on the discrete mountaincar only"
    return None


def variant_overrides(overrides: dict[str, Any]) -> dict[str, Any]:
    """A variant's (or robot's) override table as ``train_run`` overrides: ``paper_literal``
    expanded (:func:`rpcl.config.expand_switches`), lists as tuples."""
    from rpcl.config import expand_switches

    out = expand_switches(overrides)
    return {k: tuple(v) if isinstance(v, list) else v for k, v in out.items()}


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(d, sort_keys=True))


def expand(suite: Suite) -> Expansion:
    """The suite's cells on this installation; methods that do not apply are noted.

    Configurations are resolved (and validated) here, before any work starts, so that a
    misspelt hyper-parameter fails the suite at once rather than one cell at a time.
    """
    from rpcl.train import build_config

    # The cells the groups ask for before any is skipped: a bound checked before the
    # (costly) resolution of each configuration, so a huge suite is refused at once.
    asked = len(suite.robots) * sum(
        len(g.methods) * len(g.variants) * len(g.seeds or suite.seeds) for g in suite.groups
    )
    if asked > MAX_CELLS:
        raise SuiteError(
            f"{suite.source}: the groups ask for {asked} training cells (robots x methods x "
            f"variants x seeds); a suite runs at most {MAX_CELLS}"
        )
    notes: list[str] = []
    cells: list[Cell] = []
    tasks = resolve_names(suite)
    methods_known = available_methods()
    for entry in suite.robots:
        task = tasks[entry.task]
        n_eval = int(entry.eval_states or suite.eval_states)
        drivable = _drivable_demonstrators(task)
        for demo in entry.demonstrators:
            cells.append(
                Cell(
                    robot=task.task_id,
                    method=DEMONSTRATOR_PREFIX + demo,
                    variant=DEFAULT_VARIANT,
                    seed=0,
                    kind="demonstrator",
                    demonstrator=demo,
                    episodes=None,
                    overrides={},
                    config={},
                    eval_states=n_eval,
                    checkpoint_every_s=suite.checkpoint_every_s,
                )
            )
        learn_from = entry.demonstrator if entry.demonstrator in drivable else None
        seen: dict[tuple, list[int]] = {}  # (method, config json) -> indices into cells
        for group in suite.groups:
            for method in group.methods:
                if method not in methods_known:
                    continue
                if entry.methods is not None and method not in entry.methods:
                    continue
                if group.robots is not None and entry.task not in group.robots:
                    continue
                why = method_supports(method, task)
                if why:
                    note = f"{entry.task}: {method} skipped ({why})"
                    if note not in notes:
                        notes.append(note)
                    continue
                seeds = group.seeds or suite.seeds
                budget = group.budget(task.task_id, entry.episodes)
                early_stop = suite.early_stop if group.early_stop is None else group.early_stop
                for variant in group.variants:
                    overrides = {
                        **variant_overrides(entry.overrides),
                        **variant_overrides(suite.variants[variant]),
                    }
                    if isinstance(budget, int):
                        overrides["episodes"] = budget
                    try:
                        config = build_config(task, method, overrides)
                    except RobotError as exc:
                        raise SuiteError(
                            f"{suite.source}: [[robot]] {entry.task}, method {method}, variant "
                            f"{variant}: bad configuration: {exc}"
                        ) from None
                    needs_demo = config.reward_source == "learned" and config.rho > 0
                    if needs_demo and learn_from is None:
                        raise SuiteError(
                            f"{suite.source}: [[robot]] {entry.task}: demonstrator = "
                            f"(missing): {method} [{variant}] learns from demonstrations; name "
                            f"one of {', '.join(drivable) or 'none'}"
                        )
                    cfg = _jsonable(config.as_dict())
                    ident = (method, json.dumps(cfg, sort_keys=True))
                    if ident in seen:
                        # One cell; asked for by a group with early stopping, it has it
                        # (it computes the final policy's result all the same).
                        for i in seen[ident]:
                            old = cells[i]
                            aliases = list(old.aliases)
                            if variant not in aliases and variant != old.variant:
                                aliases.append(variant)
                            early = old.early_stop or early_stop
                            cells[i] = Cell.from_dict(
                                {**old.to_dict(), "aliases": aliases, "early_stop": early}
                            )
                        continue
                    seen[ident] = list(range(len(cells), len(cells) + len(seeds)))
                    for seed in seeds:
                        cells.append(
                            Cell(
                                robot=task.task_id,
                                method=method,
                                variant=variant,
                                seed=seed,
                                kind="train",
                                demonstrator=learn_from if needs_demo else None,
                                episodes=config.episodes,
                                overrides=_jsonable(overrides),
                                config=cfg,
                                eval_states=n_eval,
                                checkpoint_every_s=suite.checkpoint_every_s,
                                early_stop=early_stop,
                            )
                        )
    if not cells:
        raise SuiteError(
            f"{suite.source}: the suite has no cell to run"
            + (f" ({'; '.join(notes)})" if notes else "")
        )
    return Expansion(cells=cells, notes=notes)


def resolve_names(suite: Suite) -> dict[str, Any]:
    """Check that every robot, method, demonstrator and group robot the suite names exists
    on this installation; return the built tasks by id.

    Raises
    ------
    SuiteError
        The first unknown name, with the known ones.
    """
    from controllers import demonstrator_classes
    from robots import load_task

    src = suite.source
    registered = _registered_tasks()
    known_methods = available_methods()
    known_demos = sorted(demonstrator_classes())
    tasks: dict[str, Any] = {}
    for i, entry in enumerate(suite.robots):
        where = f"[[robot]] #{i + 1}"
        if entry.task not in registered:
            raise SuiteError(
                f"{src}: {where}: task = {json.dumps(entry.task)}: unknown robot; registered: "
                f"{', '.join(registered)}"
            )
        try:
            tasks[entry.task] = task = load_task(entry.task)
        except RobotError as exc:
            raise SuiteError(f"{src}: {where}: task = {json.dumps(entry.task)}: {exc}") from None
        drivable = _drivable_demonstrators(task)
        for demo in entry.demonstrators:
            if demo not in known_demos:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): demonstrator {json.dumps(demo)}: unknown "
                    f"demonstrator; registered: {', '.join(known_demos)}"
                )
            if demo not in drivable:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): demonstrator {json.dumps(demo)} does not "
                    f"drive this task; it is driven by: {', '.join(drivable) or 'none'}"
                )
        names = task.observation_names
        for key in ("x", "y", *(entry.surface.get("fixed") or {})):
            name = entry.surface.get(key, key)  # x / y name a feature; fixed's keys are one
            if entry.surface and name not in names:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): surface: {json.dumps(name)} is not an "
                    f"observation of {entry.task}; its observations: {', '.join(names)}"
                )
        for m in entry.methods or ():
            if m not in known_methods:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): methods: {json.dumps(m)}: unknown method; "
                    f"known: {', '.join(known_methods)}"
                )
    for i, group in enumerate(suite.groups):
        where = f"[[group]] #{i + 1}"
        for m in group.methods:
            if m not in known_methods:
                raise SuiteError(
                    f"{src}: {where}: methods: {json.dumps(m)}: unknown method; known: "
                    f"{', '.join(known_methods)}"
                )
        robots = [*(group.robots or ()), *(group.episodes if isinstance(group.episodes, dict)
                                            else ())]  # fmt: skip
        for r in robots:
            if r not in tasks:
                raise SuiteError(
                    f"{src}: {where}: robot {json.dumps(r)} has no [[robot]] block; the suite's "
                    f"robots: {', '.join(tasks)}"
                )
    return tasks


def _drivable_demonstrators(task: Any) -> list[str]:
    from controllers import demonstrators_for

    return demonstrators_for(task.name, task.variant)
