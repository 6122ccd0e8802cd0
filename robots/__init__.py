"""Robot models and their tasks, found through the ``rpcl.robots`` entry-point group.

>>> from robots import load_task
>>> task = load_task("cartpole")            # default (discrete) variant
>>> task = load_task("cartpole-continuous")  # robot name and variant
"""

from __future__ import annotations

import warnings
from importlib.metadata import entry_points

from robots.base import (
    ABSORBING_SUFFIX,
    EVALUATION_SIZE,
    ActionSpec,
    RobotError,
    Simulator,
    StepResult,
    Task,
    states_hash,
)

ENTRY_POINT_GROUP = "rpcl.robots"

__all__ = [
    "ABSORBING_SUFFIX",
    "ENTRY_POINT_GROUP",
    "EVALUATION_SIZE",
    "ActionSpec",
    "RobotError",
    "Simulator",
    "StepResult",
    "Task",
    "is_absorbing",
    "load_task",
    "robot_classes",
    "split_task_id",
    "states_hash",
    "task_ids",
]


def robot_classes() -> dict[str, type[Task]]:
    """Every registered robot that loads: name -> Task subclass, from all installed
    distributions. A broken entry point warns and is left out, so that one bad plug-in
    does not hide the others."""
    found: dict[str, type[Task]] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
        except Exception as exc:
            warnings.warn(f"robot {ep.name!r} ({ep.value}) cannot be loaded: {exc}", stacklevel=2)
            continue
        if not (isinstance(cls, type) and issubclass(cls, Task)):
            warnings.warn(
                f"entry point {ep.name!r} = {ep.value!r} is not a robots.Task", stacklevel=2
            )
            continue
        found[ep.name] = cls
    return dict(sorted(found.items()))


def split_task_id(task_id: str) -> tuple[str, str | None]:
    """``"cartpole-continuous"`` -> ``("cartpole", "continuous")``; unknown names raise.

    The termination-free suffix (``-absorbing``) is not part of the answer: see
    :func:`is_absorbing`.
    """
    classes = robot_classes()
    task_id = task_id.removesuffix(ABSORBING_SUFFIX)
    if task_id in classes:
        return task_id, None
    name, _, variant = task_id.rpartition("-")
    if name in classes and variant in classes[name].actions:
        return name, variant
    raise RobotError(f"unknown robot {task_id!r}; registered tasks: {', '.join(task_ids())}")


def is_absorbing(task_id: str) -> bool:
    """Whether ``task_id`` names a termination-free version (``robot[-variant]-absorbing``)."""
    return task_id.endswith(ABSORBING_SUFFIX)


def task_ids() -> list[str]:
    """All ``robot``, ``robot-variant`` (and ``...-absorbing``) names users can type."""
    ids = []
    for name, cls in robot_classes().items():
        variants = list(cls.actions)
        base = [name, *(f"{name}-{v}" for v in variants[1:])]
        ids.extend(base)
        if cls.supports_absorbing:
            ids.extend(b + ABSORBING_SUFFIX for b in base)
    return ids


def load_task(task_id: str, **kwargs) -> Task:
    """Build the task named ``robot``, ``robot-variant`` or ``robot[-variant]-absorbing``."""
    name, variant = split_task_id(task_id)
    task = robot_classes()[name](variant, **kwargs)
    if is_absorbing(task_id):
        try:
            task.make_absorbing()
        except RobotError as exc:
            raise RobotError(f"{task_id!r}: {exc}") from exc
    return task
