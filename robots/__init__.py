"""Robot models and their tasks, found through the ``rpcl.robots`` entry-point group.

>>> from robots import load_task
>>> task = load_task("cartpole")            # default (discrete) variant
>>> task = load_task("cartpole-continuous")  # robot name and variant
"""

from __future__ import annotations

import warnings
from importlib.metadata import entry_points

from robots.base import (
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
    "ENTRY_POINT_GROUP",
    "EVALUATION_SIZE",
    "ActionSpec",
    "RobotError",
    "Simulator",
    "StepResult",
    "Task",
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
    """``"cartpole-continuous"`` -> ``("cartpole", "continuous")``; unknown names raise."""
    classes = robot_classes()
    if task_id in classes:
        return task_id, None
    name, _, variant = task_id.rpartition("-")
    if name in classes and variant in classes[name].actions:
        return name, variant
    raise RobotError(f"unknown robot {task_id!r}; registered tasks: {', '.join(task_ids())}")


def task_ids() -> list[str]:
    """All ``robot`` and ``robot-variant`` names users can type."""
    ids = []
    for name, cls in robot_classes().items():
        variants = list(cls.actions)
        ids.append(name)
        ids.extend(f"{name}-{v}" for v in variants[1:])
    return ids


def load_task(task_id: str, **kwargs) -> Task:
    """Build the task named ``robot`` or ``robot-variant``."""
    name, variant = split_task_id(task_id)
    return robot_classes()[name](variant, **kwargs)
