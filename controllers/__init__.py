"""Model-based demonstrators, found through the ``rpcl.demonstrators`` entry-point group."""

from __future__ import annotations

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


def demonstrator_classes() -> dict[str, type[Demonstrator]]:
    """Every registered demonstrator: name -> class."""
    found = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        cls = ep.load()
        if not (isinstance(cls, type) and issubclass(cls, Demonstrator)):
            raise RobotError(f"entry point {ep.name!r} = {ep.value!r} is not a Demonstrator")
        found[ep.name] = cls
    return dict(sorted(found.items()))


def demonstrators_for(robot: str, variant: str | None = None) -> list[str]:
    """Names of the demonstrators that drive robot ``robot`` (and its action ``variant``)."""
    return [name for name, cls in demonstrator_classes().items() if cls.drives(robot, variant)]


def load_demonstrator(name: str, task: Task, **params) -> Demonstrator:
    """Build demonstrator ``name`` for ``task``; unknown or unsuitable names raise."""
    classes = demonstrator_classes()
    if name not in classes:
        raise RobotError(
            f"unknown demonstrator {name!r} for {task.name!r}; "
            f"available: {', '.join(demonstrators_for(task.name)) or 'none'}"
        )
    return classes[name](task, **params)
