"""Model-based demonstrators, found through the ``rpcl.demonstrators`` entry-point group."""

from __future__ import annotations

import warnings
from importlib.metadata import entry_points

from controllers.base import Demonstrator
from robots import RobotError, Task

ENTRY_POINT_GROUP = "rpcl.demonstrators"

__all__ = [
    "ENTRY_POINT_GROUP",
    "Demonstrator",
    "demonstrator_classes",
    "demonstrators_for",
    "load_demonstrator",
]


def _load(ep) -> type[Demonstrator]:
    try:
        cls = ep.load()
    except Exception as exc:
        raise RobotError(f"demonstrator {ep.name!r} ({ep.value}) cannot be loaded: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, Demonstrator)):
        raise RobotError(f"entry point {ep.name!r} = {ep.value!r} is not a Demonstrator")
    return cls


def demonstrator_classes() -> dict[str, type[Demonstrator]]:
    """Every registered demonstrator that loads: name -> class (broken ones warn)."""
    found = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            found[ep.name] = _load(ep)
        except RobotError as exc:
            warnings.warn(str(exc), stacklevel=2)
    return dict(sorted(found.items()))


def demonstrators_for(robot: str, variant: str | None = None) -> list[str]:
    """Names of the demonstrators that drive robot ``robot`` (and its action ``variant``)."""
    return [name for name, cls in demonstrator_classes().items() if cls.drives(robot, variant)]


def load_demonstrator(name: str, task: Task, **params) -> Demonstrator:
    """Build demonstrator ``name`` for ``task``; unknown or unsuitable names raise."""
    eps = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    if name not in eps:
        raise RobotError(
            f"unknown demonstrator {name!r} for {task.name!r}; "
            f"available: {', '.join(demonstrators_for(task.name)) or 'none'}"
        )
    return _load(eps[name]).for_task(task)(task, **params)
