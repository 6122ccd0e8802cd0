"""The cart-pole's one-copy control step, compiled (for training throughput).

The step of :meth:`robots.cartpole.task.CartPole.step_one` and the observation of
:meth:`~robots.cartpole.task.CartPole.observe_one` as one numba function that calls MuJoCo's
C ``mj_step`` directly: the same control (``2a - 1`` or the force itself), the same
``frame_skip`` physics steps, the same reward and failure test
(:mod:`robots.cartpole.reward`, compiled), so the same numbers bit for bit
(``tests/robots/test_one_copy.py``). :mod:`rpcl.fast` runs a whole training episode through
it without returning to Python per step.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numba
import numpy as np

from robots.cartpole.reward import REWARD, failed
from robots.mujoco_task import c_mj_step

failed_compiled = numba.njit(failed)


@cache
def step_kernel(
    frame_skip: int,
    discrete: bool,
    addresses: tuple[int, int, int, int],
    limits: tuple[float, float],
) -> Callable:
    """The compiled step for one set of task constants (compiled on first call, ~1 s).

    Parameters
    ----------
    frame_skip
        Physics steps per control step.
    discrete
        Whether the action is an index (0 pushes left, 1 right) or the force itself.
    addresses
        The ``qpos`` addresses of x and θ, then the ``qvel`` addresses of ẋ and θ̇.
    limits
        The failure thresholds on ``|x|`` and ``|θ|``.

    Returns
    -------
    callable
        ``step((model, data, qpos, qvel, ctrl), action, obs) -> (reward, score, failed,
        reached)`` as :meth:`robots.mujoco_task.MujocoTask.one_copy_kernel` describes it.
    """
    mj_step = c_mj_step()
    q_x, q_theta, v_x, v_theta = addresses
    x_max, theta_max = limits

    @numba.njit(cache=False)
    def step(
        args: tuple[int, int, np.ndarray, np.ndarray, np.ndarray], action: float, obs: np.ndarray
    ) -> tuple[float, float, bool, bool]:
        model, data, qpos, qvel, ctrl = args
        ctrl[0] = 2.0 * action - 1.0 if discrete else action
        for _ in range(frame_skip):
            mj_step(model, data)
        x, theta = qpos[q_x], qpos[q_theta]
        obs[0], obs[1], obs[2], obs[3] = x, qvel[v_x], theta, qvel[v_theta]
        return REWARD, REWARD, failed_compiled(x, theta, x_max, theta_max), False

    return step
