"""Reward sources: what a policy learner learns from (Algorithm 1's g(s|φ) and its controls).

A policy learner (:mod:`rpcl.policy_learner`) never knows which reward it is given: it asks a
:class:`RewardSource` for the rewards of a finished episode (:meth:`RewardSource.step_rewards`,
the actor-critic) or of one batch of transitions (:meth:`RewardSource.transition_rewards`,
the reward wrapper of the stable-baselines3 learners), and hands every finished episode back
(:meth:`RewardSource.after_episode`), where a learned reward takes its φ step.

The sources of the evaluation protocol (docs/protocol.md), by ``config.reward_source``:

* ``"learned"``: g(s|φ) learned by RPCL (:class:`rpcl.learner.RewardLearner`, which is a source);
  ρ = 0 is this source without demonstrations;
* ``"frozen"``: the same network, never updated (:class:`FrozenReward`);
* ``"constant"``: ``config.constant_reward`` per step, +1 by default (:class:`ConstantReward`);
* ``"env"``: the environment's reward, the "AC with the environment reward" row
  (:class:`EnvironmentReward`); the only source that reads ``traj.env_rewards``.

The controls report the diagnostics of their reward on the learned reward's Fibonacci
schedule, so their learning curves have the same rows.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import torch

from robots import Task
from rpcl.config import RPCLConfig
from rpcl.diagnostics import reward_statistics
from rpcl.networks import action_features
from rpcl.rollout import Trajectory

# The reward learner (rpcl.learner.RewardLearner) and the policy learner
# (rpcl.policy_learner.PolicyLearner) import this module: here they are typed by name only.
RewardLearner = Any
PolicyLearner = Any


class RewardSource(Protocol):
    """The reward a policy learner learns from."""

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        """``r_t`` for ``t = 0..T-1`` of a finished episode (float32, no gradient)."""
        ...

    def absorbing_reward(self, traj: Trajectory) -> float:
        """The reward of one step held in ``s_T`` (termination-free task versions)."""
        ...

    def transition_rewards(
        self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, env: np.ndarray
    ) -> np.ndarray:
        """``r`` of a batch of transitions ``(s_t, a_t, s_{t+1})`` given the environment's
        rewards ``env`` (read by :class:`EnvironmentReward` only), shape ``(B,)``."""
        ...

    def after_episode(
        self, traj: Trajectory, episode: int, policy: PolicyLearner
    ) -> dict[str, Any]:
        """Algorithm 1, lines 19-32, after the policy learner's episode ``episode`` (1-based)."""
        ...

    def diagnostics(self) -> dict[str, Any]:
        """Saturation and spread of the reward on the probe set (:mod:`rpcl.diagnostics`)."""
        ...


def reward_inputs(
    task: Task, config: RPCLConfig, states: np.ndarray, actions: np.ndarray | None
) -> torch.Tensor:
    """Inputs of g: observation rows (float32), then the actions (one-hot where discrete)
    under ``reward_input="state_action"`` (``actions`` is then required)."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))
    if config.reward_input == "state_action":
        if actions is None:
            raise ValueError('reward_input="state_action" needs the actions')
        x = torch.cat([x, action_features(task.action_spec, actions)], dim=1)
    return x


def transition_states(config: RPCLConfig, traj: Trajectory) -> np.ndarray:
    """The state scored for each transition ``t = 0..T-1`` (the "reward index" option):
    ``s_{t+1}`` ("next", as G sums ``g(s_1..s_T)``) or ``s_t`` ("current")."""
    return traj.obs[1:] if config.reward_index == "next" else traj.obs[:-1]


class NetworkReward:
    """g(s|φ) of a reward network held fixed while the policy learns (lines 15-18).

    Parameters
    ----------
    learner
        The :class:`rpcl.learner.RewardLearner` whose network ``reward`` gives g.
    """

    def __init__(self, learner: RewardLearner) -> None:
        self.learner = learner
        self.task, self.config = learner.task, learner.config

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        states = transition_states(self.config, traj)
        x = reward_inputs(self.task, self.config, states, traj.actions)
        with torch.no_grad():
            return self.learner.reward(x)

    def absorbing_reward(self, traj: Trajectory) -> float:
        """``g(s_T)``: an absorbed step stays in ``s_T`` (for both reward indices)."""
        with torch.no_grad():
            return float(self.learner.reward(self.learner.phi_features(traj)[-1:])[0])

    def transition_rewards(
        self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, env: np.ndarray
    ) -> np.ndarray:
        states = next_obs if self.config.reward_index == "next" else obs
        x = reward_inputs(self.task, self.config, states, actions)
        with torch.no_grad():
            return self.learner.reward(x).double().numpy()

    def diagnostics(self) -> dict[str, Any]:
        with torch.no_grad():
            g = self.learner.reward(self.learner.probe_x).numpy()
        return reward_statistics(g, bound=1.0 if self.learner.reward.scale == "tanh" else None)


class FrozenReward(NetworkReward):
    """The frozen-reward control: a random g(s|φ₀), never updated."""

    def after_episode(
        self, traj: Trajectory, episode: int, policy: PolicyLearner
    ) -> dict[str, Any]:
        return _scheduled_diagnostics(self, episode)


class ConstantReward:
    """The constant-reward control: ``config.constant_reward`` per step (+1 by default),
    whatever the state."""

    def __init__(self, learner: RewardLearner) -> None:
        self.learner = learner
        self.value = float(learner.config.constant_reward)

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        return torch.full((traj.length,), self.value)

    def absorbing_reward(self, traj: Trajectory) -> float:
        return self.value

    def transition_rewards(
        self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, env: np.ndarray
    ) -> np.ndarray:
        return np.full(len(obs), self.value)

    def after_episode(
        self, traj: Trajectory, episode: int, policy: PolicyLearner
    ) -> dict[str, Any]:
        return _scheduled_diagnostics(self, episode)

    def diagnostics(self) -> dict[str, Any]:
        return reward_statistics(np.full(len(self.learner.probe_x), self.value), bound=1.0)


class EnvironmentReward:
    """The environment's reward (AC, or another policy learner, with the environment
    reward): the comparison row, never an RPCL method."""

    def __init__(self, learner: RewardLearner) -> None:
        self.learner = learner
        self.task = learner.task

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        return torch.as_tensor(traj.env_rewards, dtype=torch.float32)

    def absorbing_reward(self, traj: Trajectory) -> float:
        return float(self.task.absorbing_reward)

    def transition_rewards(
        self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, env: np.ndarray
    ) -> np.ndarray:
        return np.asarray(env, dtype=np.float64)

    def after_episode(
        self, traj: Trajectory, episode: int, policy: PolicyLearner
    ) -> dict[str, Any]:
        return {"rho": self.learner.rho}

    def diagnostics(self) -> dict[str, Any]:
        return {}


def _scheduled_diagnostics(source: FrozenReward | ConstantReward, episode: int) -> dict[str, Any]:
    """A control's reward diagnostics on the learned reward's Fibonacci schedule (lines 21-22)."""
    stats = source.diagnostics() if source.learner.schedule.due(episode) else {}
    return {**stats, "rho": source.learner.rho}


def reward_source(learner: RewardLearner) -> RewardSource:
    """The source ``learner.config.reward_source`` names; ``"learned"`` is ``learner`` itself."""
    kind = learner.config.reward_source
    if kind == "learned":
        return learner
    return {"frozen": FrozenReward, "constant": ConstantReward, "env": EnvironmentReward}[kind](
        learner
    )
