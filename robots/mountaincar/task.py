"""MountainCar (Moore 1990) as the paper uses it (Section 4.2): steps to reach the goal.

Not a rigid-body robot, so there is no MJCF and no Pinocchio model: the dynamics are
gymnasium's ``MountainCar-v0`` / ``MountainCarContinuous-v0``. :class:`MountainCarBatch`
steps them for a whole batch in NumPy, operation for operation as gymnasium's ``step``
does (``tests/robots/test_mountaincar.py`` checks it equal, bit for bit, to gymnasium's own
environments, :class:`GymnasiumMountainCars`, on the fixed evaluation states); this file
adds the fixed initial-state set, start-state control and the score.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from gymnasium.envs.classic_control.continuous_mountain_car import Continuous_MountainCarEnv
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv

from robots.base import ActionSpec, RobotError, Simulator, StepResult, Task
from robots.mountaincar.render import MountainCarRenderer
from robots.mountaincar.reward import continuous_reward, discrete_reward, reached


class GymnasiumMountainCars(Simulator):
    """``B`` gymnasium MountainCar environments stepped one by one: the reference that
    :class:`MountainCarBatch` is tested against (too slow for evaluation: ~10 µs a step)."""

    def __init__(self, env_class: type, batch_size: int):
        self.envs = [env_class() for _ in range(batch_size)]
        self.batch_size = batch_size

    def get_state(self) -> np.ndarray:
        return np.array([np.asarray(e.state, dtype=np.float64) for e in self.envs])

    def set_state(self, state: np.ndarray, rows: np.ndarray | None = None) -> None:
        for i, env in enumerate(self.envs):
            if rows is None or rows[i]:
                dtype = np.float32 if isinstance(env, Continuous_MountainCarEnv) else np.float64
                env.state = np.array(state[i], dtype=dtype)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One gymnasium ``step`` per copy; returns ``(reward, terminated)`` arrays."""
        rewards, terminated = np.zeros(self.batch_size), np.zeros(self.batch_size, dtype=bool)
        continuous = self.envs and isinstance(self.envs[0], Continuous_MountainCarEnv)
        for i, (env, a) in enumerate(zip(self.envs, actions, strict=True)):
            a = np.asarray(a, dtype=np.float32).reshape(1) if continuous else int(a)
            _, rewards[i], terminated[i], _, _ = env.step(a)
        return rewards, terminated


class MountainCarBatch(Simulator):
    """``B`` MountainCars in NumPy: gymnasium's ``step``, vectorised over the batch.

    The discrete variant (``MountainCar-v0``) keeps its state in float64 and computes in
    float64, as gymnasium does. The continuous one (``MountainCarContinuous-v0``) keeps a
    float32 state, and gymnasium's scalar code then computes in float32 wherever a float32
    meets a Python float (NumPy's promotion rules): products, sums and comparisons are
    float32, ``math.cos`` is float64 on the float32 argument, and an action outside
    ``[-1, 1]`` is clipped to a Python float, whose product with the power stays float64.
    Each of those is reproduced below, so the batch equals gymnasium bit for bit.

    One copy (``B = 1``, training roll-outs) runs gymnasium's scalar arithmetic directly:
    the same numbers without the per-call cost of NumPy on arrays of one element. Its
    state lives in the array ``one`` (position, velocity; the variant's dtype), which the
    compiled step (:mod:`robots.mountaincar.fast`) reads and writes in place.
    """

    def __init__(self, continuous: bool, batch_size: int, goal_velocity: float = 0.0):
        probe = (Continuous_MountainCarEnv if continuous else MountainCarEnv)(
            goal_velocity=goal_velocity
        )
        self.continuous, self.batch_size = continuous, batch_size
        self.min_position, self.max_position = probe.min_position, probe.max_position
        self.max_speed, self.goal_position = probe.max_speed, probe.goal_position
        self.goal_velocity = probe.goal_velocity
        if continuous:
            self.power, self.min_action, self.max_action = probe.power, -1.0, 1.0
        else:
            self.force, self.gravity = probe.force, probe.gravity
        self.dtype = np.float32 if continuous else np.float64
        self.position = np.zeros(batch_size, dtype=self.dtype)
        self.velocity = np.zeros(batch_size, dtype=self.dtype)
        # One copy: gymnasium's scalars (Python floats, or np.float32 when continuous), kept
        # between steps in the array ``one``.
        self.one = np.zeros(2, dtype=self.dtype)

    def get_state(self) -> np.ndarray:
        if self.batch_size == 1:
            return self.one[None].astype(np.float64)
        return np.stack([self.position, self.velocity], axis=1).astype(np.float64)

    def set_state(self, state: np.ndarray, rows: np.ndarray | None = None) -> None:
        state = np.asarray(state)
        if self.batch_size == 1:
            if rows is None or rows[0]:
                self.one[:] = np.array(state[0], dtype=self.dtype)
            return
        cast = state.astype(self.dtype)
        if rows is None:
            self.position[:], self.velocity[:] = cast[:, 0], cast[:, 1]
        else:
            self.position[rows], self.velocity[rows] = cast[rows, 0], cast[rows, 1]

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance every copy one gymnasium step; returns ``(reward, terminated)``."""
        if self.batch_size == 1:
            reward, terminated = self._step_one(actions)
            return np.array([reward]), np.array([terminated])
        if self.continuous:
            return self._step_continuous(np.asarray(actions, dtype=np.float32).reshape(-1))
        return self._step_discrete(np.asarray(actions).reshape(-1))

    def _step_discrete(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # mountain_car.py, step(): every operation in float64.
        p, v = self.position, self.velocity
        v = v + ((action - 1) * self.force + np.cos(3 * p) * (-self.gravity))
        v = np.clip(v, -self.max_speed, self.max_speed)
        p = np.clip(p + v, self.min_position, self.max_position)
        v = np.where((p == self.min_position) & (v < 0), 0.0, v)
        terminated = reached(p, v, self.goal_position, self.goal_velocity)
        self.position, self.velocity = p, v
        return discrete_reward(terminated), terminated

    def _step_continuous(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # continuous_mountain_car.py, step(), with NumPy's float32 promotion spelled out.
        f32 = np.float32
        p, v = self.position, self.velocity
        # force = min(max(a, -1.0), 1.0): a float32 inside the bounds, else a Python float.
        clipped = (a < self.min_action) | (a > self.max_action)
        slope = 0.0025 * np.cos((f32(3) * p).astype(np.float64))  # math.cos: float64
        inside = a * f32(self.power) - slope.astype(f32)  # float32 x float -> float32
        bound = np.where(a < self.min_action, self.min_action, self.max_action)
        outside = (bound * self.power - slope).astype(f32)  # all Python floats: float64
        v = v + np.where(clipped, outside, inside)
        speed = f32(self.max_speed)  # comparisons with a Python float happen in float32
        v = np.where(v > speed, speed, v)
        v = np.where(v < -speed, -speed, v)
        p = p + v
        p = np.where(p > f32(self.max_position), f32(self.max_position), p)
        p = np.where(p < f32(self.min_position), f32(self.min_position), p)
        v = np.where((p == f32(self.min_position)) & (v < 0), f32(0.0), v)
        terminated = reached(p, v, f32(self.goal_position), f32(self.goal_velocity))
        reward = continuous_reward(terminated, a.astype(np.float64))
        self.position, self.velocity = p.astype(f32), v.astype(f32)
        return reward, terminated

    def _step_one(self, action: np.ndarray) -> tuple[float, bool]:
        """gymnasium's scalar ``step`` on the one copy (same types, same operations)."""
        if self.continuous:
            position, velocity = self.one[0], self.one[1]  # np.float32, as gymnasium's
            a = np.float32(np.asarray(action, dtype=np.float32).reshape(-1)[0])
            force = min(max(a, self.min_action), self.max_action)
            velocity += force * self.power - 0.0025 * math.cos(3 * position)
            if velocity > self.max_speed:
                velocity = self.max_speed
            if velocity < -self.max_speed:
                velocity = -self.max_speed
            position += velocity
            if position > self.max_position:
                position = self.max_position
            if position < self.min_position:
                position = self.min_position
            if position == self.min_position and velocity < 0:
                velocity = 0
            terminated = bool(reached(position, velocity, self.goal_position, self.goal_velocity))
            reward = float(continuous_reward(terminated, float(a)))
            self.one[0], self.one[1] = position, velocity  # np.float32(...) of each
            return reward, terminated
        a = int(np.asarray(action).reshape(-1)[0])
        position, velocity = self.one.tolist()
        velocity += (a - 1) * self.force + math.cos(3 * position) * (-self.gravity)
        velocity = min(max(velocity, -self.max_speed), self.max_speed)  # np.clip of a float
        position += velocity
        position = min(max(position, self.min_position), self.max_position)
        if position == self.min_position and velocity < 0:
            velocity = 0.0
        terminated = bool(reached(position, velocity, self.goal_position, self.goal_velocity))
        self.one[0], self.one[1] = position, velocity
        return float(discrete_reward(terminated)), terminated


class MountainCar(Task):
    """Drive an under-powered car up the right hill; score = steps until the goal (lower is
    better), ``time_limit`` when it never gets there.

    Observation ``(position, velocity)``. Discrete: 0 push left, 1 no push, 2 push right
    (``MountainCar-v0``). Continuous: force in ``[-1, 1]`` (``MountainCarContinuous-v0``).
    The goal is gymnasium's: ``x >= 0.5`` (discrete) and ``x >= 0.45`` (continuous).
    """

    name = "mountaincar"
    env_name = "MountainCar"
    description = "MountainCar (gymnasium dynamics), steps to the goal"
    observation_names = ("position", "velocity")
    state_names = ("position", "velocity")
    actions = {  # noqa: RUF012
        "discrete": ActionSpec("discrete", n=3),
        "continuous": ActionSpec("continuous", low=(-1.0,), high=(1.0,)),
    }
    # gymnasium truncates at 200 (discrete) / 999 (continuous) steps; the paper reports
    # episodes longer than 200, so both variants here run to 1000 steps.
    time_limit = 1000
    supports_absorbing = True  # `<task>-absorbing`: see README.md
    control_period = 1.0  # one gymnasium step; the model has no physical time unit
    survival = False
    higher_is_better = False
    score_name = "steps to goal"
    score_cap = None
    # gymnasium's bounds: position in [-1.2, 0.6], |velocity| <= 0.07.
    observation_center = (-0.3, 0.0)
    observation_scale = (0.9, 0.07)

    def __init__(self, variant: str | None = None) -> None:
        super().__init__(variant)
        self.env_class = MountainCarEnv if self.action_spec.discrete else Continuous_MountainCarEnv
        probe = self.env_class()
        self.min_position, self.max_position = probe.min_position, probe.max_position
        self.max_speed, self.goal_position = probe.max_speed, probe.goal_position

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        # gymnasium's reset: position ~ U(-0.6, -0.4), velocity 0.
        return np.stack([rng.uniform(-0.6, -0.4, n), np.zeros(n)], axis=1)

    def check_states(self, states) -> np.ndarray:
        arr = super().check_states(states)
        if np.any((arr[:, 0] < self.min_position) | (arr[:, 0] > self.max_position)):
            raise RobotError(
                f"mountaincar: position must be in [{self.min_position}, {self.max_position}]"
            )
        if np.any(np.abs(arr[:, 1]) > self.max_speed):
            raise RobotError(f"mountaincar: |velocity| must be <= {self.max_speed}")
        return arr

    def state_renderer(self, height: int, width: int) -> MountainCarRenderer:
        """gymnasium's picture of the car on its hill (:mod:`robots.mountaincar.render`)."""
        return MountainCarRenderer(self.env_class, height, width)

    def make_simulator(self, batch_size: int) -> MountainCarBatch:
        return MountainCarBatch(not self.action_spec.discrete, batch_size)

    def gymnasium_simulator(self, batch_size: int) -> GymnasiumMountainCars:
        """``batch_size`` of gymnasium's own environments: the reference dynamics."""
        return GymnasiumMountainCars(self.env_class, batch_size)

    def observe(self, state: np.ndarray) -> np.ndarray:
        return state.copy()

    def step_one(self, sim: Simulator, action: np.ndarray) -> tuple[float, float, bool, bool]:
        """One copy: gymnasium's scalar step (:class:`MountainCarBatch`), no arrays."""
        if not (isinstance(sim, MountainCarBatch) and sim.batch_size == 1):
            return super().step_one(sim, action)
        reward, terminated = sim._step_one(action)
        return float(reward), 1.0, False, bool(terminated)

    def observe_one(self, sim: Simulator) -> np.ndarray:
        return sim.get_state()  # a new (1, 2) array, as observe() copies

    def one_copy_kernel(self, sim: Simulator) -> tuple[Callable, tuple] | None:
        """:meth:`step_one` and :meth:`observe_one` compiled as one step
        (:mod:`robots.mountaincar.fast`) on the one copy's state array."""
        if not (isinstance(sim, MountainCarBatch) and sim.batch_size == 1):
            return None
        from robots.mountaincar import fast  # numba compiles it on first use

        bounds = (sim.max_speed, sim.min_position, sim.max_position)
        goal = (sim.goal_position, sim.goal_velocity)
        if sim.continuous:
            action = (sim.power, sim.min_action, sim.max_action)
            step = fast.continuous_step_kernel(*map(float, (*action, *bounds, *goal)))
        else:
            step = fast.step_kernel(*map(float, (sim.force, sim.gravity, *bounds, *goal)))
        return step, (sim.one,)

    def step(self, sim: Simulator, action: np.ndarray) -> StepResult:
        reward, reached = sim.step(action)
        ones = np.ones(sim.batch_size)
        return StepResult(reward=reward, score=ones, failed=np.zeros_like(reached), reached=reached)
