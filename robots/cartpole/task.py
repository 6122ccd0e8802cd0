"""Cart-pole balancing, the paper's CartPole-v0 with its 1000-step limit (Section 4.1).

The physics (masses, pole length, force magnitude, gravity) is in ``model.xml``. This file
holds only the task: what is observed, how actions become controls, where episodes start
and end, and the score.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from robots.base import ActionSpec, StepResult
from robots.mujoco_task import MujocoSimulator, MujocoTask


class CartPole(MujocoTask):
    """Balance the pole; one point per control step survived, up to 1000.

    Observation ``(x, x_dot, theta, theta_dot)`` as gymnasium's CartPole, with
    ``theta > 0`` when the pole leans towards ``+x``. Discrete actions: 0 pushes left
    (control ``-1``, i.e. ``-10 N``), 1 pushes right. Continuous: a force in units of the
    actuator's gear (``[-1, 1]`` -> ``[-10, 10] N``).
    """

    name = "cartpole"
    env_name = "CartPole"
    description = "cart-pole balancing (gymnasium CartPole physics, 1000-step limit)"
    model_path = Path(__file__).with_name("model.xml")
    frame_skip = 2  # 2 x 10 ms = gymnasium's 20 ms control period
    required_joints = ("slider", "hinge")
    required_actuators = ("push",)
    observation_names = ("x", "x_dot", "theta", "theta_dot")
    state_names = ("x", "theta", "x_dot", "theta_dot")  # MuJoCo order: qpos, then qvel
    actions = {  # noqa: RUF012
        "discrete": ActionSpec("discrete", n=2),
        "continuous": ActionSpec("continuous", low=(-1.0,), high=(1.0,)),
    }
    time_limit = 1000
    survival = True
    higher_is_better = True
    score_name = "steps balanced"
    score_cap = 1000.0
    supports_absorbing = True  # `<task>-absorbing`: see README.md

    # Failure thresholds of gymnasium's CartPole (a task choice, not physics).
    x_threshold = 2.4
    theta_threshold = 12 * 2 * np.pi / 360
    # Failure bounds for x and θ, about 1 m/s and 1 rad/s for the velocities.
    observation_scale = (x_threshold, 1.0, theta_threshold, 1.0)
    _limits = np.array([x_threshold, theta_threshold])  # on qpos = (x, θ)
    initial_half_width = 0.05  # every state component uniform in [-0.05, 0.05], as gymnasium

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        w = self.initial_half_width
        return rng.uniform(-w, w, size=(n, self.state_dim))

    _observed = np.array([0, 2, 1, 3])  # state (x, θ, ẋ, θ̇) -> observation (x, ẋ, θ, θ̇)

    def observe(self, state: np.ndarray) -> np.ndarray:
        return state[:, self._observed]

    def control(self, action: np.ndarray) -> np.ndarray:
        """Map a batch of actions to actuator controls, shape ``(B, 1)``."""
        if self.action_spec.discrete:
            return 2.0 * action.reshape(-1, 1) - 1.0  # 0 -> -1 (left), 1 -> +1 (right)
        return action.reshape(-1, 1)

    def step(self, sim: MujocoSimulator, action: np.ndarray) -> StepResult:
        if sim.batch_size == 1:
            reward, score, failed, reached = self.step_one(sim, action)
            return StepResult(
                reward=np.array([reward]),
                score=np.array([score]),
                failed=np.array([failed]),
                reached=np.array([reached]),
            )
        sim.advance(self.control(action), self.frame_skip)
        over = np.abs(sim.qpos) > self._limits  # (B, 2): x and θ against their limits
        failed = over[:, 0] | over[:, 1]
        ones = np.ones(sim.batch_size)
        reached = np.zeros(sim.batch_size, dtype=bool)
        return StepResult(reward=ones, score=ones, failed=failed, reached=reached)

    def step_one(self, sim: MujocoSimulator, action: np.ndarray) -> tuple[float, float, bool, bool]:
        """:meth:`step` for one copy (training roll-outs), on Python floats: the same
        control and the same failure test as the batched path, without its temporaries."""
        a = action.item()
        sim.advance(2.0 * a - 1.0 if self.action_spec.discrete else a, self.frame_skip)
        x, theta = sim.qpos.tolist()[0]
        x_max, theta_max = self._limit_floats
        return 1.0, 1.0, abs(x) > x_max or abs(theta) > theta_max, False

    _limit_floats = tuple(_limits.tolist())

    def observe_one(self, sim: MujocoSimulator) -> np.ndarray:
        """``observe(get_state())`` of the one copy, built from the state's floats. Its
        free-joint-less copy has a zero offset, and ``q - 0.0`` is ``q`` (also for -0.0)."""
        (x, theta), (x_dot, theta_dot) = sim.qpos.tolist()[0], sim.qvel.tolist()[0]
        return np.array([[x, x_dot, theta, theta_dot]])

    def one_copy_kernel(self, sim: MujocoSimulator) -> tuple[Callable, tuple]:
        """:meth:`step_one` and :meth:`observe_one` compiled as one step
        (:mod:`robots.cartpole.fast`), on the MjData arrays of the one-copy ``sim``."""
        from robots.cartpole.fast import step_kernel  # numba compiles it on first use

        step = step_kernel(self.frame_skip, self.action_spec.discrete, *self._limit_floats)
        data = sim.data
        return step, (sim.model._address, data._address, data.qpos, data.qvel, data.ctrl)
