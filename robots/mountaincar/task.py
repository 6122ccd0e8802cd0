"""MountainCar (Moore 1990) as the paper uses it (Section 4.2): steps to reach the goal.

Not a rigid-body robot, so there is no MJCF and no Pinocchio model: the dynamics are
gymnasium's own ``MountainCar-v0`` / ``MountainCarContinuous-v0`` classes, stepped as they
are; this file adds the fixed initial-state set, start-state control and the score.
"""

from __future__ import annotations

import numpy as np
from gymnasium.envs.classic_control.continuous_mountain_car import Continuous_MountainCarEnv
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv

from robots.base import ActionSpec, RobotError, Simulator, StepResult, Task


class GymnasiumMountainCars(Simulator):
    """``B`` gymnasium MountainCar environments; state = ``(position, velocity)``."""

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

    def step(self, actions: list) -> tuple[np.ndarray, np.ndarray]:
        rewards, terminated = np.zeros(self.batch_size), np.zeros(self.batch_size, dtype=bool)
        for i, (env, a) in enumerate(zip(self.envs, actions, strict=True)):
            _, rewards[i], terminated[i], _, _ = env.step(a)
        return rewards, terminated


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

    def make_simulator(self, batch_size: int) -> GymnasiumMountainCars:
        return GymnasiumMountainCars(self.env_class, batch_size)

    def observe(self, state: np.ndarray) -> np.ndarray:
        return state.copy()

    def step(self, sim: GymnasiumMountainCars, action: np.ndarray) -> StepResult:
        if self.action_spec.discrete:
            actions = [int(a) for a in action]
        else:
            actions = [np.asarray(a, dtype=np.float32).reshape(1) for a in action]
        reward, reached = sim.step(actions)
        ones = np.ones(sim.batch_size)
        return StepResult(reward=reward, score=ones, failed=np.zeros_like(reached), reached=reached)
