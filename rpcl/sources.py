"""Where demonstrations come from (Algorithm 1, line 28: "Obtain a demonstration τ*_{s0}").

:class:`OnlineDemonstrations` runs a demonstrator — any batched policy, such as the
model-based controllers — from the very same ``s0`` as the learner's roll-out;
:class:`NoisyPolicy` degrades one on purpose. (The baselines learn from a recorded
:class:`rpcl.demonstration_files.DemonstrationSet` instead.)

The learner receives either as a :class:`rpcl.learner.DemonstrationSource`; it never
imports a controller.
"""

from __future__ import annotations

import numpy as np

from robots import Task
from rpcl.evaluation import Policy, rollout
from rpcl.learner import Trajectory


class NoisyPolicy:
    """With probability ``epsilon`` replace each action by a uniformly random one (D-REX's
    noise injection), to degrade a demonstrator on purpose."""

    def __init__(self, policy: Policy, task: Task, epsilon: float, seed: int = 0) -> None:
        self.policy, self.task, self.epsilon = policy, task, epsilon
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(11,)))

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        self.policy.reset(observation, state)

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        action = np.asarray(self.policy.act(observation, state))
        if self.epsilon <= 0:
            return action
        B, spec = len(observation), self.task.action_spec
        replace = self.rng.random(B) < self.epsilon
        if spec.discrete:
            random = self.rng.integers(0, spec.n, size=B)
            return np.where(replace, random, action)
        random = self.rng.uniform(spec.low, spec.high, size=(B, *spec.shape))
        return np.where(replace[:, None], random, action.reshape(B, *spec.shape))


def _trajectory(task: Task, states: np.ndarray, actions: np.ndarray | None) -> Trajectory:
    obs = task.observe(np.asarray(states)).astype(np.float32)
    acts = np.asarray(actions) if actions is not None else np.zeros(len(obs) - 1)
    return Trajectory(obs=obs, actions=acts)


class OnlineDemonstrations:
    """Run ``policy`` from ``s0`` every time a demonstration is asked for."""

    def __init__(self, task: Task, policy: Policy, name: str = "demonstrator") -> None:
        self.task, self.policy, self.name = task, policy, name
        self.count = 0

    def demonstrate(self, s0: np.ndarray) -> Trajectory:
        return self.demonstrate_batch(s0[None, :])[0]

    def demonstrate_batch(self, s0: np.ndarray) -> list[Trajectory]:
        """``τ*`` from every row of ``s0`` ``(B, state_dim)``, the demonstrator run once on
        the whole batch (one ``B``-copy simulator, one policy call per control step).

        Parameters
        ----------
        s0
            Initial states, shape ``(B, state_dim)``.

        Returns
        -------
        list of Trajectory
            One demonstration per row, in order, with its evaluation score.
        """
        result = rollout(
            self.task,
            self.policy,
            s0,
            policy_name=self.name,
            record=True,
            record_actions=True,
        )
        self.count += len(s0)
        out = []
        for i, (states, actions) in enumerate(
            zip(result.trajectories, result.actions, strict=True)
        ):
            traj = _trajectory(self.task, states, actions)
            traj.score = float(result.scores[i])
            traj.env_rewards = result.rewards[i].astype(np.float32)
            traj.failed, traj.reached = bool(result.failed[i]), bool(result.reached[i])
            traj.truncated = bool(result.truncated[i])
            out.append(traj)
        return out
