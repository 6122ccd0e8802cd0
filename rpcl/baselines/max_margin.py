"""Apprenticeship learning by the projection method (Abbeel & Ng 2004, Sec. 3.1).

The reward is linear in stated state features, ``R(s) = w·φ(s)``; a policy's feature
expectations are ``μ(π) = E[Σ_t γ^t φ(s_t) | π]`` (their eq. 3), so its value under R is
``w·μ(π)``, and a policy whose μ is close to the demonstrator's μ_E does about as well as
the demonstrator under *every* such reward (their eq. 4-5). The projection algorithm:

1. π^(0) (the initial, random policy), μ̄^(0) = μ^(0) = μ(π^(0)).
2. ``w^(i) = μ_E − μ̄^(i−1)``, the margin ``t^(i) = ‖μ_E − μ̄^(i−1)‖₂``.
3. If ``t^(i) ≤ ε`` stop.
4. RL: π^(i) for the reward ``R = w^(i)·φ``.
5. ``μ^(i) = μ(π^(i))``.
6. Project μ_E onto the line through μ̄^(i−1) and μ^(i):
   ``μ̄^(i) = μ̄^(i−1) + [(μ^(i) − μ̄^(i−1))·(μ_E − μ̄^(i−1)) / ‖μ^(i) − μ̄^(i−1)‖²]
   (μ^(i) − μ̄^(i−1))``; ``i ← i + 1``, back to 2.

Step 4 is the shared advantage actor-critic (:class:`rpcl.actor_critic.ActorCritic`),
warm-started from π^(i−1): ``iteration_episodes`` (M) episodes per outer iteration on
``r_t = ŵ·φ(s_{t+1})`` with ``ŵ = w/‖w‖`` (the scale of R does not change its optimal
policy; the unit norm keeps the actor-critic's step sizes alike across iterations). The
transition ``s_t → s_{t+1}`` earns the features of the state it reaches, so that
``Σ_t γ^t r_t = ŵ·μ`` exactly with ``μ = Σ_{t=0}^{T−1} γ^t φ(s_{t+1})``, γ the
actor-critic's (``RPCLConfig.gamma``). μ^(i) is estimated from ``mu_episodes`` fresh
sampled roll-outs of π^(i); μ_E from the demonstrations.

Features, all of the standardised observation ``z = clip((o − m_E)/s_E, −5, 5)`` (m_E,
s_E the demonstrations' per-feature mean and standard deviation; the clip bounds φ as the
paper assumes), each set ending with the constant 1:

* ``"rbf"`` (default): per observation feature, Gaussian bumps ``exp(−(z − c)²/2)`` at
  ``c ∈ {−2, −1, 0, 1, 2}``, so φ ∈ [0, 1]^k as Abbeel & Ng assume and w can say *where*
  along each feature the demonstrator stays;
* ``"quadratic"``: ``[z, z², 1]``;
* ``"linear"``: ``[z, 1]``.

The constant's expectation ``Σ_t γ^t`` is the discounted episode length: w learns whether
the demonstrator's episodes are longer (cart-pole) or shorter (MountainCar).

Abbeel & Ng return every π^(i) and let the user pick (or mix them by a QP). The policy
kept here (``select``) is the π^(i) whose μ^(i) is closest to μ_E (``"closest"``) or the
last one (``"last"``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch

from robots import Task
from rpcl.actor_critic import ActorCritic
from rpcl.baselines import BaselineConfig, demo_counts
from rpcl.config import RPCLConfig
from rpcl.demonstration_files import DemonstrationSet
from rpcl.rollout import Trajectory

FEATURE_CLIP = 5.0
RBF_CENTERS = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])


@dataclass(frozen=True)
class MaxMarginConfig(BaselineConfig):
    """Projection-method settings (the inner actor-critic's are RPCLConfig's).

    Attributes
    ----------
    features
        ``"rbf"``: Gaussian bumps of each z at −2..2 and 1; ``"quadratic"``: φ = [z, z², 1];
        ``"linear"``: φ = [z, 1] (z the standardised, clipped observation).
    iteration_episodes
        M: actor-critic episodes per outer iteration (step 4).
    mu_episodes
        Roll-outs estimating μ(π^(i)) (step 5), counted in ``env_steps``.
    margin_epsilon
        ε of step 3 (0: run all E episodes).
    select
        The policy kept: ``"closest"`` μ^(i) to μ_E, or the ``"last"``.
    """

    features: Literal["rbf", "quadratic", "linear"] = "rbf"
    iteration_episodes: int = 50
    mu_episodes: int = 10
    margin_epsilon: float = 0.0
    select: Literal["closest", "last"] = "closest"

    def validate(self) -> None:
        super().validate()
        for name in ("iteration_episodes", "mu_episodes"):
            if getattr(self, name) < 1:
                self.bad(name, "must be >= 1")
        if self.margin_epsilon < 0:
            self.bad("margin_epsilon", "must be >= 0")


class MaxMargin(ActorCritic):
    """Abbeel & Ng's projection method with the shared actor-critic as its RL step.

    Parameters
    ----------
    task, config, seed
        As :class:`rpcl.actor_critic.ActorCritic` (``config.episodes`` = E, all
        actor-critic episodes; E / M outer iterations).
    settings
        :class:`MaxMarginConfig`.
    demonstrations
        Recorded demonstrations (states only are used).
    """

    Settings = MaxMarginConfig

    def __init__(
        self,
        task: Task,
        config: RPCLConfig,
        settings: MaxMarginConfig,
        demonstrations: DemonstrationSet,
        seed: int = 0,
    ) -> None:
        super().__init__(task, config, seed)
        self.settings = settings
        self.counts = demo_counts(demonstrations)
        self.demonstrations_used = self.counts["demonstrations"]
        demo_obs = demonstrations.observations(task)
        states = np.concatenate([o[1:] for o in demo_obs])
        self.feature_mean = states.mean(axis=0)
        std = states.std(axis=0)
        self.feature_std = np.where(std > 1e-6, std, 1.0)
        # μ_E: the demonstrations' average discounted feature counts.
        self.mu_expert = np.mean([self.feature_expectation(o) for o in demo_obs], axis=0)
        self.mu_bar: np.ndarray | None = None  # μ̄^(i−1) (None before step 1)
        self.w = np.zeros_like(self.mu_expert)  # w^(i)
        self.iteration = 0  # i − 1: outer iterations finished
        self.margins: list[float] = []  # t^(i), i = 1, 2, ...
        self.mu_distances: list[float] = []  # ‖μ^(i) − μ_E‖, i = 0, 1, ...
        self.best_policy = copy.deepcopy(self.policy.state_dict())

    # -- φ and μ ---------------------------------------------------------------------------
    @property
    def feature_names(self) -> list[str]:
        names = list(self.task.observation_names)
        if self.settings.features == "rbf":
            return [f"rbf({n}, {c:g})" for n in names for c in RBF_CENTERS] + ["1"]
        squares = [f"{n}^2" for n in names] if self.settings.features == "quadratic" else []
        return [*names, *squares, "1"]

    def features(self, obs: np.ndarray) -> np.ndarray:
        """φ(s) for a batch of observations ``(B, obs_dim)`` -> ``(B, k)``."""
        z = np.clip((obs - self.feature_mean) / self.feature_std, -FEATURE_CLIP, FEATURE_CLIP)
        kind = self.settings.features
        if kind == "rbf":  # (B, d, 5) -> (B, 5d), feature-major like feature_names
            parts = [np.exp(-0.5 * (z[:, :, None] - RBF_CENTERS) ** 2).reshape(len(z), -1)]
        else:
            parts = [z, z**2] if kind == "quadratic" else [z]
        return np.concatenate([*parts, np.ones((len(z), 1))], axis=1)

    def feature_expectation(self, obs: np.ndarray) -> np.ndarray:
        """``Σ_{t=0}^{T−1} γ^t φ(s_{t+1})`` of one episode's observations ``s_0..s_T``."""
        phi = self.features(np.asarray(obs[1:], dtype=np.float64))
        return (self.config.gamma ** np.arange(len(phi))) @ phi

    def estimate_mu(self) -> np.ndarray:
        """μ(π) of the current policy from ``mu_episodes`` sampled roll-outs (step 5)."""
        trajs = [self._episode(self.actor) for _ in range(self.settings.mu_episodes)]
        return np.mean([self.feature_expectation(t.obs) for t in trajs], axis=0)

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        """``r_t = ŵ·φ(s_{t+1})``, ŵ = w / ‖w‖ (step 4's reward)."""
        norm = np.linalg.norm(self.w)
        w = self.w / norm if norm > 0 else self.w
        return torch.as_tensor(self.features(traj.obs[1:]) @ w, dtype=torch.float32)

    # -- the outer loop ----------------------------------------------------------------------
    def start(self) -> dict[str, float]:
        """Step 1: μ^(0) of the random initial policy; then step 2 for i = 1."""
        mu0 = self.estimate_mu()
        self.mu_distances.append(float(np.linalg.norm(mu0 - self.mu_expert)))
        self.mu_bar = mu0
        return self._new_weights()

    def _new_weights(self) -> dict[str, float]:
        """Step 2: ``w = μ_E − μ̄``, ``t = ‖w‖``."""
        self.w = self.mu_expert - self.mu_bar
        t = float(np.linalg.norm(self.w))
        self.margins.append(t)
        return {"margin": t}

    def finish_iteration(self) -> dict[str, float]:
        """Steps 5, 6 and 2: μ^(i), the projection, the next w and t."""
        mu = self.estimate_mu()
        distance = float(np.linalg.norm(mu - self.mu_expert))
        if distance <= min(self.mu_distances):
            self.best_policy = copy.deepcopy(self.policy.state_dict())
        self.mu_distances.append(distance)
        d = mu - self.mu_bar
        dd = float(d @ d)
        if dd > 0:
            self.mu_bar = self.mu_bar + (d @ (self.mu_expert - self.mu_bar)) / dd * d
        self.iteration += 1
        return {**self._new_weights(), "mu_distance": distance, "iteration": self.iteration}

    def train_episode(self) -> dict[str, Any]:
        if self.mu_bar is None:
            self.start()
        return super().train_episode()

    def after_episode(self, traj: Trajectory) -> dict[str, Any]:
        if self.episode % self.settings.iteration_episodes == 0:
            return self.finish_iteration()
        return {}

    def should_stop(self) -> bool:
        """Step 3: ``t ≤ ε`` (reads only feature expectations, never the env reward)."""
        eps = self.settings.margin_epsilon
        return eps > 0 and bool(self.margins) and self.margins[-1] <= eps

    # -- reporting and checkpoints ----------------------------------------------------------
    def selected_policy(self) -> dict[str, torch.Tensor]:
        if self.settings.select == "last":
            return self.policy.state_dict()
        return self.best_policy

    def summary(self) -> dict[str, Any]:
        return {
            **super().summary(),
            **self.counts,
            "iterations": self.iteration,
            "features": self.feature_names,
            "margins": [round(t, 4) for t in self.margins],
            "mu_distances": [round(d, 4) for d in self.mu_distances],
            "w": [round(float(v), 4) for v in self.w],
        }

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        return {
            **state,
            "settings": self.settings.as_dict(),
            "policy": self.selected_policy(),  # the policy load_policy evaluates
            "train_policy": state["policy"],  # the actor-critic's, to resume
            "best_policy": self.best_policy,
            "mu_bar": self.mu_bar,
            "w": self.w,
            "iteration": self.iteration,
            "margins": list(self.margins),
            "mu_distances": list(self.mu_distances),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict({**state, "policy": state["train_policy"]})
        self.best_policy = state["best_policy"]
        self.mu_bar, self.w = state["mu_bar"], state["w"]
        self.iteration = state["iteration"]
        self.margins = list(state["margins"])
        self.mu_distances = list(state["mu_distances"])
