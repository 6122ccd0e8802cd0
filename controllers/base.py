"""The demonstrator interface: model-based controllers that produce demonstrations.

A demonstrator is built from a task (and through it the robot's Pinocchio model); it is
then a batched policy: ``reset`` at the start of a batch of episodes, ``act`` once per
control period on the whole batch. It may read the full simulator state (model-based
controllers do); learned policies see only the observation.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from robots import RobotError, Task

# Generic demonstrators' verdicts per (class, robot, variant): building a task to ask costs
# milliseconds to a second (the walker), and listings ask for every task.
_VERDICTS: dict[tuple[type, str, str], str | None] = {}


class Demonstrator(ABC):
    """A batched model-based policy.

    Class attributes
    ----------------
    name : str
        The name users type (``rpcl eval cartpole --policy lqr``).
    robots : tuple of str or None
        Robot names (``Task.name``) the demonstrator can drive; ``None`` for a *generic*
        demonstrator, derived from any task its :meth:`refusal` accepts (``lqr``, ``mpc``).
    variants : tuple of str or None
        The action variants it drives (``None``: every variant of those robots).
    specialisations : dict of str to str
        Robot name -> ``"module:Class"`` of a robot-specific subclass that takes over for
        that robot (the drone's MPC for ``mpc``); see :meth:`for_task`.
    """

    name: ClassVar[str]
    robots: ClassVar[tuple[str, ...] | None]
    variants: ClassVar[tuple[str, ...] | None] = None
    description: ClassVar[str] = ""
    specialisations: ClassVar[dict[str, str]] = {}

    def __init__(self, task: Task) -> None:
        if self.robots is None:  # generic: the subclass derives itself and refuses with reasons
            self.task = task
            return
        if task.name not in self.robots:
            raise RobotError(
                f"demonstrator {self.name!r} drives {list(self.robots)}, not {task.name!r}"
            )
        if not self.drives(task.name, task.variant):
            raise RobotError(
                f"demonstrator {self.name!r} drives the {'/'.join(self.variants or ())} "
                f"variant of {task.name!r}, not {task.variant!r}"
            )
        self.task = task

    @classmethod
    def for_task(cls, task: Task) -> type[Demonstrator]:
        """The class to build for ``task``: a specialisation registered for its robot, or
        this class."""
        return cls._specialised(task.name) if task.name in cls.specialisations else cls

    @classmethod
    def refusal(cls, task: Task) -> str | None:
        """Why this (generic) demonstrator cannot drive ``task``, or ``None`` if it can."""
        try:
            cls(task)
        except RobotError as exc:
            return str(exc)
        return None

    @classmethod
    def drives(cls, robot: str, variant: str | None = None) -> bool:
        """Whether this demonstrator drives ``robot`` (in action ``variant``, if given)."""
        if robot in cls.specialisations:
            return cls._specialised(robot).drives(robot, variant)
        if cls.robots is None:
            from robots import robot_classes

            task_cls = robot_classes().get(robot)
            if task_cls is None:
                return False
            variants = [variant] if variant is not None else list(task_cls.actions)
            return any(cls._verdict(task_cls, robot, v) is None for v in variants)
        if robot not in cls.robots:
            return False
        return variant is None or cls.variants is None or variant in cls.variants

    @classmethod
    def _specialised(cls, robot: str) -> type[Demonstrator]:
        module, _, attr = cls.specialisations[robot].partition(":")
        return getattr(importlib.import_module(module), attr)

    @classmethod
    def _verdict(cls, task_cls: type[Task], robot: str, variant: str) -> str | None:
        key = (cls, robot, variant)
        if key not in _VERDICTS:
            if cls.variants is not None and variant not in cls.variants:
                _VERDICTS[key] = f"{cls.name} drives the {'/'.join(cls.variants)} variants"
            else:
                try:
                    _VERDICTS[key] = cls.refusal(task_cls(variant))
                except Exception as exc:  # a robot that cannot be built is not driven
                    _VERDICTS[key] = str(exc)
        return _VERDICTS[key]

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:  # noqa: B027
        """Start a batch of episodes (stateful controllers clear integrators, warm starts)."""

    @abstractmethod
    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Actions for a batch: ``(B,)`` integers (discrete) or ``(B, dim)`` (continuous)."""

    def params(self) -> dict[str, Any]:
        """The parameters that define this demonstrator (recorded with demonstrations)."""
        return {}
