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
    """

    name: ClassVar[str]
    robots: ClassVar[tuple[str, ...]]
    description: ClassVar[str] = ""

    def __init__(self, task: Task) -> None:
        if task.name not in self.robots:
            raise RobotError(
                f"demonstrator {self.name!r} drives {list(self.robots)}, not {task.name!r}"
            )
        self.task = task

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:  # noqa: B027
        """Start a batch of episodes (stateful controllers clear integrators, warm starts)."""

    @abstractmethod
    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Actions for a batch: ``(B,)`` integers (discrete) or ``(B, dim)`` (continuous)."""

    def params(self) -> dict[str, Any]:
        """The parameters that define this demonstrator (recorded with demonstrations)."""
        return {}
