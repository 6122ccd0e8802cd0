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
from robots.cartpole.reward import REWARD, failed
from robots.mujoco_task import MujocoSimulator, MujocoTask, joint_addresses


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
    initial_half_width = 0.05  # every state component uniform in [-0.05, 0.05], as gymnasium

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        w = self.initial_half_width
        return rng.uniform(-w, w, size=(n, self.state_dim))

    def __init__(self, variant: str | None = None, model_path: str | Path | None = None):
        super().__init__(variant, model_path)
        (q_cart, v_cart), (q_pole, v_pole) = (
            joint_addresses(self.model, j) for j in self.required_joints
        )
        #: qpos addresses of the cart's position x and the pole's angle θ
        self.x, self.theta = q_cart.start, q_pole.start
        #: qvel addresses of their velocities (in the state: ``nq +`` them)
        self.x_dot, self.theta_dot = v_cart.start, v_pole.start
        nq = self.model.nq
        # state (qpos, qvel) -> observation (x, ẋ, θ, θ̇)
        self._observed = np.array([self.x, nq + self.x_dot, self.theta, nq + self.theta_dot])

    def observe(self, state: np.ndarray) -> np.ndarray:
        return state[:, self._observed]

    def control(self, action: np.ndarray) -> np.ndarray:
        """Map a batch of actions to actuator controls, shape ``(B, 1)``."""
        if self.action_spec.discrete:
            return 2.0 * action.reshape(-1, 1) - 1.0  # 0 -> -1 (left), 1 -> +1 (right)
        return action.reshape(-1, 1)

    def step(self, sim: MujocoSimulator, action: np.ndarray) -> StepResult:
        if sim.batch_size == 1:
            reward, score, fell, reached = self.step_one(sim, action)
            return StepResult(
                reward=np.array([reward]),
                score=np.array([score]),
                failed=np.array([fell]),
                reached=np.array([reached]),
            )
        sim.advance(self.control(action), self.frame_skip)
        q = sim.qpos
        ended = failed(q[:, self.x], q[:, self.theta], self.x_threshold, self.theta_threshold)
        ones = np.full(sim.batch_size, REWARD)
        reached = np.zeros(sim.batch_size, dtype=bool)
        return StepResult(reward=ones, score=ones, failed=ended, reached=reached)

    def step_one(self, sim: MujocoSimulator, action: np.ndarray) -> tuple[float, float, bool, bool]:
        """:meth:`step` for one copy (training roll-outs): the same control, reward and
        failure test (:mod:`robots.cartpole.reward`) as the batched path, without its
        temporaries."""
        a = action.item()
        sim.advance(2.0 * a - 1.0 if self.action_spec.discrete else a, self.frame_skip)
        q = sim.qpos[0]
        ended = failed(q[self.x], q[self.theta], self.x_threshold, self.theta_threshold)
        return REWARD, REWARD, bool(ended), False

    def observe_one(self, sim: MujocoSimulator) -> np.ndarray:
        """``observe(get_state())`` of the one copy, built from the state's floats. Its
        free-joint-less copy has a zero offset, and ``q - 0.0`` is ``q`` (also for -0.0)."""
        q, v = sim.qpos.tolist()[0], sim.qvel.tolist()[0]
        return np.array([[q[self.x], v[self.x_dot], q[self.theta], v[self.theta_dot]]])

    def one_copy_kernel(self, sim: MujocoSimulator) -> tuple[Callable, tuple]:
        """:meth:`step_one` and :meth:`observe_one` compiled as one step
        (:mod:`robots.cartpole.fast`), on the MjData arrays of the one-copy ``sim``."""
        from robots.cartpole.fast import step_kernel  # numba compiles it on first use

        addresses = (self.x, self.theta, self.x_dot, self.theta_dot)
        limits = (self.x_threshold, self.theta_threshold)
        step = step_kernel(self.frame_skip, self.action_spec.discrete, addresses, limits)
        data = sim.data
        return step, (sim.model._address, data._address, data.qpos, data.qvel, data.ctrl)
