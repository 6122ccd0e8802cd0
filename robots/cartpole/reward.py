"""The cart-pole's end-of-step test and reward, written once.

One point of reward (and of score) per control step survived; the episode fails when
:func:`failed` says so. Plain arithmetic, so the same function serves the batch step
(arrays), the one-copy step (floats) and, compiled by numba, the one-copy kernel
(:mod:`robots.cartpole.fast`).
"""

from __future__ import annotations

import numpy as np

REWARD = 1.0  # per control step survived, and the score's unit


def failed(x: float | np.ndarray, theta: float | np.ndarray, x_max: float, theta_max: float):
    """The cart beyond ``±x_max`` or the pole beyond ``±theta_max`` (gymnasium's CartPole)."""
    return np.logical_or(np.abs(x) > x_max, np.abs(theta) > theta_max)
