"""Energy pumping for MountainCar: push in the direction of motion.

Pushing along the velocity makes the force do positive work every step, so the car's
mechanical energy grows until it clears the right hill. At rest it pushes right.
"""

from __future__ import annotations

import numpy as np

from controllers.base import Demonstrator


class EnergyPumping(Demonstrator):
    """``a = push right`` if ``v >= 0`` else ``push left``; full force in the continuous variant."""

    name = "energy"
    robots = ("mountaincar",)
    description = "energy pumping: push along the velocity"

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        direction = np.where(observation[:, 1] >= 0, 1.0, -1.0)
        if self.task.action_spec.discrete:
            return np.where(direction > 0, 2, 0).astype(np.int64)  # 0 left, 1 none, 2 right
        return direction[:, None] * self.task.action_spec.high[0]
