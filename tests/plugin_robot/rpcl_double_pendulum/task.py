"""Keep a double pendulum upright: MJCF and task spec only, no demonstrator code."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from robots.base import ActionSpec, StepResult
from robots.mujoco_task import MujocoSimulator, MujocoTask


class DoublePendulum(MujocoTask):
    """One point per control step with both links within 0.5 rad of upright."""

    name = "double-pendulum"
    env_name = "DoublePendulum"
    description = "double pendulum balanced upright (a test robot from its own distribution)"
    model_path = Path(__file__).with_name("model.xml")
    frame_skip = 4  # 4 x 5 ms = 20 ms
    required_joints = ("shoulder", "elbow")
    required_actuators = ("shoulder_motor", "elbow_motor")
    observation_names = ("q1", "q2", "v1", "v2")
    state_names = ("q1", "q2", "v1", "v2")
    actions: ClassVar[dict[str, ActionSpec]] = {
        "continuous": ActionSpec("continuous", low=(-1.0, -1.0), high=(1.0, 1.0)),
    }
    time_limit = 300
    survival = True
    score_name = "steps upright"
    score_cap = 300.0
    limit = 0.5  # rad: failure angle of either joint
    observation_scale = (limit, limit, 2.0, 2.0)  # Bryson limits for lqr: 0.5 rad, 2 rad/s

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(-0.1, 0.1, size=(n, self.state_dim))

    def observe(self, state: np.ndarray) -> np.ndarray:
        return np.asarray(state, dtype=np.float64).copy()

    def step(self, sim: MujocoSimulator, action: np.ndarray) -> StepResult:
        sim.advance(action.reshape(-1, 2), self.frame_skip)
        failed = np.abs(sim.qpos).max(axis=1) > self.limit
        ones = np.ones(sim.batch_size)
        return StepResult(reward=ones, score=ones, failed=failed, reached=np.zeros_like(failed))
