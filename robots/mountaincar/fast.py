"""The discrete MountainCar's one-copy step, compiled (for training throughput).

:meth:`robots.mountaincar.task.MountainCar.step_one` (gymnasium's scalar ``step`` of
``MountainCar-v0``) and the observation as one numba function, so that :mod:`rpcl.fast` runs
a whole training episode without returning to Python per step. The same float64
operations in the same order, and ``math.cos`` is libm's ``cos`` in both, so the same
numbers bit for bit (``tests/robots/test_one_copy.py``, ``tests/test_fingerprint.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numba
import numpy as np


@cache
def step_kernel(
    force: float,
    gravity: float,
    max_speed: float,
    min_position: float,
    max_position: float,
    goal_position: float,
    goal_velocity: float,
) -> Callable:
    """The compiled step for one set of gymnasium's constants (compiled on first call).

    Returns
    -------
    callable
        ``step((state,), action, obs) -> (reward, score, failed, reached)`` as
        :meth:`robots.base.Task.one_copy_kernel` describes it; ``state`` is the one copy's
        ``(position, velocity)`` (float64), read and written in place.
    """

    @numba.njit(cache=False)
    def step(args: tuple[np.ndarray], action: float, obs: np.ndarray) -> tuple:
        (state,) = args
        position, velocity = state[0], state[1]
        velocity += (int(action) - 1) * force + math.cos(3 * position) * (-gravity)
        velocity = min(max(velocity, -max_speed), max_speed)
        position += velocity
        position = min(max(position, min_position), max_position)
        if position == min_position and velocity < 0:
            velocity = 0.0
        terminated = position >= goal_position and velocity >= goal_velocity
        state[0], state[1] = position, velocity
        obs[0], obs[1] = position, velocity
        return -1.0, 1.0, False, terminated

    return step
