"""GAIL: generative adversarial imitation learning (Ho & Ermon 2016), on the shared actor-critic.

Ho & Ermon's eq. 17 finds a saddle point of ``E_π[log D(s,a)] + E_πE[log(1 − D(s,a))] −
λH(π)``, with their D the probability that a pair comes from the *policy*. Here D is the
probability that it comes from the *demonstrator* (the usual code convention; the same
objective with D ↦ 1 − D), ``D(x) = σ(f_ψ(x))``:

* discriminator step (their Algorithm 1, step 4), ascending
  ``Ê_τE[log D(x)] + Ê_τi[log(1 − D(x))]`` — the binary cross-entropy with the
  demonstrations labelled 1 and the policy's transitions 0;
* policy step (step 5) on the cost ``log(1 − D)``, i.e. the reward
  ``r_t = −log(1 − D(x_t)) = softplus(f_ψ(x_t))`` (``gail_reward="positive"``), by the
  same advantage actor-critic as RPCL (:class:`rpcl.actor_critic.ActorCritic`: one
  sampled episode, one actor-critic step, its entropy bonus playing λH(π)) instead of TRPO.

So GAIL here differs from RPCL only in the reward and its update: ``step_rewards`` is the
discriminator's reward, ``after_episode`` the discriminator's step(s) on the new episode's
transitions against as many demonstration transitions drawn at random.

The reward's sign matters at episode ends (Kostrikov et al. 2019): ``−log(1 − D) > 0`` is a
survival bonus (helps the cart-pole, keeps MountainCar away from its goal, which ends the
episode); ``"negative"`` (``log D < 0``) is a per-step cost; ``"logit"`` (``f_ψ = log D −
log(1 − D)``, AIRL's form) can be either.

Inputs ``x``: ``(s_t, a_t)`` (``disc_input="state_action"``, Ho & Ermon) with discrete
actions one-hot, or the state reached ``s_{t+1}`` (``"state"``, state-only imitation),
standardised with the demonstrations' mean and standard deviation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from robots import Task
from rpcl.actor_critic import ActorCritic, check_finite, check_finite_params
from rpcl.baselines import BaselineConfig, demo_counts
from rpcl.config import RPCLConfig
from rpcl.demonstration_files import DemonstrationSet
from rpcl.networks import mlp
from rpcl.rollout import Trajectory


@dataclass(frozen=True)
class GAILConfig(BaselineConfig):
    """GAIL settings (the actor-critic's are :class:`rpcl.config.RPCLConfig`'s).

    Attributes
    ----------
    disc_input
        ``"state_action"``: D(s_t, a_t) as Ho & Ermon; ``"state"``: D(s_{t+1}).
    disc_hidden
        Hidden layers of f_ψ (ReLU).
    disc_lr
        Adam learning rate of ψ.
    disc_steps
        Discriminator steps after every episode.
    disc_batch
        Transitions per class in one discriminator step (the new episode's, subsampled if
        longer, and as many demonstration transitions drawn uniformly).
    gail_reward
        ``"positive"``: −log(1 − D); ``"negative"``: log D; ``"logit"``: log D − log(1 − D).
    """

    disc_input: Literal["state_action", "state"] = "state_action"
    disc_hidden: tuple[int, ...] = (64, 64)
    disc_lr: float = 1e-3
    disc_steps: int = 1
    disc_batch: int = 256
    gail_reward: Literal["positive", "negative", "logit"] = "positive"

    def validate(self) -> None:
        super().validate()
        if any(int(h) < 1 for h in self.disc_hidden):
            self.bad("disc_hidden", "layer sizes must be positive")
        if not self.disc_lr > 0:
            self.bad("disc_lr", "learning rates must be positive")
        for name in ("disc_steps", "disc_batch"):
            if getattr(self, name) < 1:
                self.bad(name, "must be >= 1")


class Discriminator(nn.Module):
    """``f_ψ(x)``, the logit of D(x) = P(x comes from the demonstrator), on ``x`` scaled by
    the fixed first layer to ``(x − mean) / std``."""

    def __init__(self, mean: torch.Tensor, std: torch.Tensor, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = mlp(len(mean), hidden, 1)
        self.net[0].set(mean, std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


class GAIL(ActorCritic):
    """The actor-critic on a discriminator's reward, the discriminator trained after each
    episode (Ho & Ermon 2016, Algorithm 1).

    Parameters
    ----------
    task, config, seed
        As :class:`rpcl.actor_critic.ActorCritic`.
    settings
        :class:`GAILConfig`.
    demonstrations
        Recorded demonstrations (with actions for ``disc_input="state_action"``).
    """

    Settings = GAILConfig

    def __init__(
        self,
        task: Task,
        config: RPCLConfig,
        settings: GAILConfig,
        demonstrations: DemonstrationSet,
        seed: int = 0,
    ) -> None:
        if settings.disc_input == "state_action" and demonstrations.actions is None:
            raise ValueError("GAIL on (state, action) needs demonstrations with actions")
        super().__init__(task, config, seed)
        self.settings = settings
        self.counts = demo_counts(demonstrations)
        self.demonstrations_used = self.counts["demonstrations"]
        obs = demonstrations.observations(task)
        acts = demonstrations.actions or [np.zeros(len(o) - 1) for o in obs]
        # x of every demonstration transition, the positives of the discriminator.
        self.demo_x = torch.cat(
            [
                self.disc_features(Trajectory(obs=o.astype(np.float32), actions=a))
                for o, a in zip(obs, acts, strict=True)
            ]
        )
        mean, std = self.demo_x.mean(dim=0), self.demo_x.std(dim=0)
        std = torch.where(std > 1e-6, std, torch.ones_like(std))
        if settings.disc_input == "state_action" and task.action_spec.discrete:
            mean[task.observation_dim :], std[task.observation_dim :] = 0.0, 1.0  # one-hot
        self.discriminator = Discriminator(mean, std, settings.disc_hidden)
        self.disc_opt = torch.optim.Adam(self.discriminator.parameters(), lr=settings.disc_lr)
        self.disc_updates = 0
        self.disc_accuracy: list[float] = []  # accuracy of every discriminator step

    # -- the discriminator's input and reward -----------------------------------------------
    def disc_features(self, traj: Trajectory) -> torch.Tensor:
        """``x_t`` for ``t = 0..T-1``: ``(s_t, a_t)`` or the state reached ``s_{t+1}``."""
        if self.settings.disc_input == "state":
            return torch.as_tensor(traj.obs[1:], dtype=torch.float32)
        obs = torch.as_tensor(traj.obs[:-1], dtype=torch.float32)
        return torch.cat([obs, self.action_features(traj.actions)], dim=1)

    @torch.no_grad()
    def discriminate(self, x: torch.Tensor) -> torch.Tensor:
        """D(x), the probability that ``x`` comes from the demonstrator."""
        return torch.sigmoid(self.discriminator(x))

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        """The policy's reward from the discriminator (Ho & Ermon, Algorithm 1, step 5)."""
        with torch.no_grad():
            logit = self.discriminator(self.disc_features(traj))
        kind = self.settings.gail_reward
        if kind == "positive":
            return nn.functional.softplus(logit)  # −log(1 − D)
        if kind == "negative":
            return -nn.functional.softplus(-logit)  # log D
        return logit  # log D − log(1 − D)

    # -- the discriminator's update ---------------------------------------------------------
    def discriminator_step(self, policy_x: torch.Tensor) -> dict[str, float]:
        """One Adam step ascending ``Ê_E[log D] + Ê_π[log(1 − D)]`` (eq. 17, step 4).

        Parameters
        ----------
        policy_x
            The policy's transitions (negatives); at most ``disc_batch`` are used, against
            as many demonstration transitions drawn uniformly (positives).
        """
        n = min(len(policy_x), self.settings.disc_batch)
        if n < len(policy_x):
            policy_x = policy_x[torch.as_tensor(self.rng.choice(len(policy_x), n, replace=False))]
        demo_x = self.demo_x[torch.as_tensor(self.rng.integers(0, len(self.demo_x), n))]
        logits = self.discriminator(torch.cat([demo_x, policy_x]))
        labels = torch.cat([torch.ones(n), torch.zeros(n)])
        loss = nn.functional.binary_cross_entropy_with_logits(logits, labels)
        check_finite("discriminator loss", loss)
        self.disc_opt.zero_grad()
        loss.backward()
        self.disc_opt.step()
        check_finite_params("discriminator", self.discriminator)
        self.disc_updates += 1
        accuracy = float(((logits > 0).float() == labels).float().mean())
        self.disc_accuracy.append(accuracy)
        return {"disc_loss": loss.item(), "disc_accuracy": accuracy}

    def after_episode(self, traj: Trajectory) -> dict[str, Any]:
        if traj.length == 0:
            return {}
        x = self.disc_features(traj)
        stats: dict[str, float] = {}
        for _ in range(self.settings.disc_steps):
            stats = self.discriminator_step(x)
        return stats

    # -- reporting and checkpoints ----------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        recent = self.disc_accuracy[-100:]
        return {
            **super().summary(),
            **self.counts,
            "disc_updates": self.disc_updates,
            "disc_accuracy_last100": float(np.mean(recent)) if recent else float("nan"),
        }

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(),
            "settings": self.settings.as_dict(),
            "discriminator": self.discriminator.state_dict(),
            "disc_opt": self.disc_opt.state_dict(),
            "disc_updates": self.disc_updates,
            "disc_accuracy": list(self.disc_accuracy),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.discriminator.load_state_dict(state["discriminator"])
        self.disc_opt.load_state_dict(state["disc_opt"])
        self.disc_updates = state["disc_updates"]
        self.disc_accuracy = list(state["disc_accuracy"])
