"""Behaviour cloning: supervised learning of the demonstrator's actions (Table 3, first row).

The policy is RPCL's network (:class:`rpcl.networks.Policy` with ``config.policy_hidden``),
fitted to the recorded pairs ``(s_t, a*_t)`` of the demonstrations by maximum likelihood::

    θ* = argmax_θ  (1/N) Σ_(s,a*) log π_θ(a* | s)

which is the cross-entropy for discrete actions and the Gaussian negative log-likelihood
for continuous ones (``continuous_loss="nll"``; ``"mse"`` fits the mean alone,
``‖μ_θ(s) − a*‖²``). BC never runs the policy in the environment: ``env_steps`` is 0, and
what it costs is the demonstrations (``demonstrations``, ``demo_transitions``).

Inputs are standardised with the demonstrations' mean and standard deviation
(``normalize``; otherwise the actor-critic's ``input_scaling``), which lets the cart-pole's
and the MountainCar's unequal scales train at one learning rate. The standardisation is
the network's fixed first layer (:class:`rpcl.networks.InputScaling`), so the checkpoint is
a plain ``Policy`` that :func:`rpcl.checkpoint.load_policy` reads like RPCL's.

The training loop: E (``config.episodes``, ``--episodes``) epochs of shuffled minibatches.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from robots import Task
from rpcl.actor_critic import check_finite
from rpcl.baselines import BaselineConfig, demo_counts
from rpcl.config import RPCLConfig
from rpcl.demonstration_files import DemonstrationSet
from rpcl.loop import TrainingLoop
from rpcl.networks import Policy


@dataclass(frozen=True)
class BCConfig(BaselineConfig):
    """Behaviour-cloning settings (the network is ``RPCLConfig.policy_hidden``).

    Attributes
    ----------
    bc_lr
        Adam learning rate.
    batch_size
        Minibatch size (transitions).
    continuous_loss
        ``"nll"``: Gaussian negative log-likelihood of the demonstrator's action (mean and
        standard deviation); ``"mse"``: squared error of the mean only.
    normalize
        Standardise the inputs with the demonstrations' statistics; ``False``: scale them
        as the actor-critic does (``RPCLConfig.input_scaling``).
    """

    bc_lr: float = 1e-3
    batch_size: int = 256
    continuous_loss: Literal["nll", "mse"] = "nll"
    normalize: bool = True

    def validate(self) -> None:
        super().validate()
        if not self.bc_lr > 0:
            self.bad("bc_lr", "learning rates must be positive")
        if self.batch_size < 1:
            self.bad("batch_size", "must be >= 1")


class BehaviourCloning(TrainingLoop):
    """Fit π_θ to the demonstrations' actions; same interface as the actor-critic trainers.

    Parameters
    ----------
    task
        The robot task.
    config
        The network shape (``policy_hidden``) and E (``episodes``: epochs).
    settings
        :class:`BCConfig`.
    demonstrations
        Recorded demonstrations with actions.
    seed
        Seeds the initialisation and the minibatch order.
    """

    Settings = BCConfig
    needs_actions = True

    def __init__(
        self,
        task: Task,
        config: RPCLConfig,
        settings: BCConfig,
        demonstrations: DemonstrationSet,
        seed: int = 0,
    ) -> None:
        if demonstrations.actions is None:
            raise ValueError("behaviour cloning needs demonstrations with recorded actions")
        self.task, self.config, self.settings, self.seed = task, config, settings, seed
        torch.manual_seed(seed)
        torch.set_num_threads(1)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(13,)))
        self.counts = demo_counts(demonstrations)
        # The dataset: (s_t, a*_t) for t = 0..T-1 of every demonstration.
        obs = np.concatenate([o[:-1] for o in demonstrations.observations(task)])
        actions = np.concatenate(demonstrations.actions)
        self.obs = torch.as_tensor(obs, dtype=torch.float32)
        if task.action_spec.discrete:
            self.actions = torch.as_tensor(actions, dtype=torch.long)
        else:
            self.actions = torch.as_tensor(actions, dtype=torch.float32).reshape(len(obs), -1)
        # θ: RPCL's policy network, its fixed first layer standardising the input.
        self.policy = Policy(task.observation_dim, config.policy_hidden, task.action_spec)
        if settings.normalize:
            std = obs.std(axis=0)
            self.policy.net[0].set(obs.mean(axis=0), np.where(std > 1e-6, std, 1.0))
        elif config.input_scaling == "task":
            self.policy.net[0].set(*task.observation_normalizer())
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=settings.bc_lr)
        self.episode = 0  # epochs done (the loop counter ``rpcl.train`` resumes from)
        self.env_steps = 0
        self.last: dict[str, float] = {}
        self.stopped_early = False

    # -- the loss ------------------------------------------------------------------------
    def loss(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """−(1/B) Σ log π_θ(a*|s) (cross-entropy / Gaussian NLL), or the mean's MSE."""
        dist = self.policy.distribution(obs)
        if not self.task.action_spec.discrete and self.settings.continuous_loss == "mse":
            mean = dist.mean.clamp(self.policy.low, self.policy.high)
            return nn.functional.mse_loss(mean, actions)
        return -dist.log_prob(actions).mean()

    @torch.no_grad()
    def fit_metrics(self) -> dict[str, float]:
        """On the whole dataset: the loss, and action accuracy (discrete) or the mean's MSE."""
        dist = self.policy.distribution(self.obs)
        out = {"bc_loss": float(self.loss(self.obs, self.actions))}
        if self.task.action_spec.discrete:
            out["train_accuracy"] = float((dist.probs.argmax(-1) == self.actions).float().mean())
        else:
            mean = dist.mean.clamp(self.policy.low, self.policy.high)
            out["train_action_mse"] = float(((mean - self.actions) ** 2).mean())
        return out

    def train_step(self) -> dict[str, Any]:
        """One pass over the dataset in shuffled minibatches of ``batch_size``."""
        self.episode += 1
        order = torch.as_tensor(self.rng.permutation(len(self.obs)))
        losses = []
        for i in range(0, len(order), self.settings.batch_size):
            idx = order[i : i + self.settings.batch_size]
            loss = self.loss(self.obs[idx], self.actions[idx])
            check_finite("behaviour-cloning loss", loss)
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            losses.append(loss.item())
        self.last = self.fit_metrics()
        return {
            "episode": self.episode,
            "length": len(self.obs),
            "learned_return": -self.last["bc_loss"],  # the log-likelihood per step
            "actor_loss": float(np.mean(losses)),
            "demonstrations": self.counts["demonstrations"],
            **self.last,
        }

    def summary(self) -> dict[str, Any]:
        return {
            "episodes": 0,  # no episodes in the environment
            "epochs": self.episode,
            "env_steps": self.env_steps,
            **self.counts,
            "stopped_early": self.stopped_early,
            **self.last,
        }

    # -- checkpoints (the keys rpcl.checkpoint.load_policy reads: task, config, policy) -----
    def state_dict(self) -> dict[str, Any]:
        return {
            "kind": type(self).__name__,
            "config": self.config.as_dict(),
            "settings": self.settings.as_dict(),
            "task": self.task.task_id,
            "seed": self.seed,
            "policy": self.policy.state_dict(),  # with its input scaling
            "optimizer": self.optimizer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "episode": self.episode,
            "last": dict(self.last),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.episode = state["episode"]
        self.last = dict(state["last"])
