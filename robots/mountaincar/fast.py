"""MountainCar's one-copy step, compiled (for training throughput).

:meth:`robots.mountaincar.task.MountainCar.step_one` (gymnasium's scalar ``step``) and the
observation as one numba function, so that :mod:`rpcl.fast` runs a whole training episode
without returning to Python per step. The same operations in the same order and
precision, and ``math.cos`` is libm's ``cos`` in both, so the same numbers bit for bit
(``tests/robots/test_one_copy.py``, ``tests/test_fingerprint.py``):

* ``MountainCar-v0`` (:func:`step_kernel`) computes in float64;
* ``MountainCarContinuous-v0`` (:func:`continuous_step_kernel`) keeps a float32 state, and
  NumPy's promotion rules make gymnasium's scalar code compute in float32 wherever a float32
  meets a Python float (products, sums, comparisons: the Python float is rounded to float32
  first), in float64 where only Python floats meet (``math.cos``, the clipped force), as
  :class:`robots.mountaincar.task.MountainCarBatch` spells out; each cast is written here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numba
import numpy as np

from robots.mountaincar import reward as rules

reached = numba.njit(rules.reached)
discrete_reward = numba.njit(rules.discrete_reward)
continuous_reward = numba.njit(rules.continuous_reward)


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
        terminated = reached(position, velocity, goal_position, goal_velocity)
        state[0], state[1] = position, velocity
        obs[0], obs[1] = position, velocity
        return discrete_reward(terminated), 1.0, False, terminated

    return step


@cache
def continuous_step_kernel(
    power: float,
    min_action: float,
    max_action: float,
    max_speed: float,
    min_position: float,
    max_position: float,
    goal_position: float,
    goal_velocity: float,
) -> Callable:
    """The compiled step of ``MountainCarContinuous-v0`` for one set of gymnasium's constants.

    Returns
    -------
    callable
        ``step((state,), action, obs) -> (reward, score, failed, reached)`` as
        :meth:`robots.base.Task.one_copy_kernel` describes it; ``state`` is the one copy's
        ``(position, velocity)`` (float32), read and written in place; ``action`` the force.
    """
    f32 = np.float32
    power32, speed32 = f32(power), f32(max_speed)
    low32, high32 = f32(min_position), f32(max_position)
    goal32, goal_v32 = f32(goal_position), f32(goal_velocity)

    @numba.njit(cache=False)
    def step(args: tuple[np.ndarray], action: float, obs: np.ndarray) -> tuple:
        (state,) = args
        position, velocity = state[0], state[1]  # float32
        a = f32(action)
        slope = 0.0025 * math.cos(np.float64(f32(3.0) * position))  # math.cos: float64
        # force = min(max(a, -1.0), 1.0): the float32 a inside, else a Python float bound.
        if a < min_action or a > max_action:
            bound = min_action if a < min_action else max_action
            velocity = f32(velocity + f32(bound * power - slope))
        else:
            velocity = f32(velocity + f32(a * power32 - f32(slope)))
        if velocity > speed32:
            velocity = speed32
        if velocity < -speed32:
            velocity = -speed32
        position = f32(position + velocity)
        if position > high32:
            position = high32
        if position < low32:
            position = low32
        if position == low32 and velocity < 0:
            velocity = f32(0.0)
        terminated = reached(position, velocity, goal32, goal_v32)
        reward = continuous_reward(terminated, np.float64(a))
        state[0], state[1] = position, velocity
        obs[0], obs[1] = np.float64(position), np.float64(velocity)
        return reward, 1.0, False, terminated

    return step
