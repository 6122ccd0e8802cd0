"""The demonstrator interface: model-based controllers that produce demonstrations.

A demonstrator is built from a task (and through it the robot's Pinocchio model); it is
then a batched policy: ``reset`` at the start of a batch of episodes, ``act`` once per
control period on the whole batch. It may read the full simulator state (model-based
controllers do); learned policies see only the observation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from robots import RobotError, Task


class Demonstrator(ABC):
    """A batched model-based policy.

    Class attributes
    ----------------
    name : str
        The name users type (``rpcl eval cartpole --policy lqr``).
    robots : tuple of str
        Robot names (``Task.name``) the demonstrator can drive.
    variants : tuple of str or None
        The action variants it drives (``None``: every variant of those robots).
    """

    name: ClassVar[str]
    robots: ClassVar[tuple[str, ...]]
    variants: ClassVar[tuple[str, ...] | None] = None
    description: ClassVar[str] = ""

    def __init__(self, task: Task) -> None:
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
    def drives(cls, robot: str, variant: str | None = None) -> bool:
        """Whether this demonstrator drives ``robot`` (in action ``variant``, if given)."""
        if robot not in cls.robots:
            return False
        return variant is None or cls.variants is None or variant in cls.variants

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:  # noqa: B027
        """Start a batch of episodes (stateful controllers clear integrators, warm starts)."""

    @abstractmethod
    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Actions for a batch: ``(B,)`` integers (discrete) or ``(B, dim)`` (continuous)."""

    def params(self) -> dict[str, Any]:
        """The parameters that define this demonstrator (recorded with demonstrations)."""
        return {}
