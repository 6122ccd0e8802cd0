"""MountainCar's goal test and environment rewards (gymnasium's), written once.

Plain arithmetic on scalars or arrays, so the same functions serve the batch step (arrays),
the one-copy step (floats) and, compiled by numba, the one-copy kernels
(:mod:`robots.mountaincar.fast`). The dynamics beside them are gymnasium's, operation for
operation, in each path's number type (float64, or float32 for the continuous car).
"""

from __future__ import annotations

import numpy as np


def reached(position, velocity, goal_position, goal_velocity):
    """Whether the car is at the goal: ``position >= goal`` moving at ``>= goal_velocity``
    (compared in the caller's number type: float32 for the continuous car)."""
    return np.logical_and(position >= goal_position, velocity >= goal_velocity)


def discrete_reward(at_goal):
    """``MountainCar-v0``: −1 per step, the goal step included (shaped as ``at_goal``)."""
    return -1.0 + 0.0 * at_goal


def continuous_reward(at_goal, force):
    """``MountainCarContinuous-v0``: +100 on reaching the goal, ``−0.1 a²`` per step
    (``force`` as float64; ``a * a`` is gymnasium's ``math.pow(a, 2)``, exactly)."""
    return 100.0 * at_goal - force * force * 0.1
