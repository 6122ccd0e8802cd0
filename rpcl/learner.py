"""Reward and Policy Concurrent Learning: Algorithm 1 of the paper, top to bottom.

Read beside Section 3 and Appendix 1. Line numbers ("line 18") refer to Algorithm 1;
equation numbers to Section 3. The policy side (lines 15-18) is the shared actor-critic of
:mod:`rpcl.actor_critic`; this module adds what makes RPCL: the reward network g(s|φ)
(eq. 1), the inventory M, the Fibonacci schedule, and the φ step of eqs. 6-8.

The same class runs the controls of the evaluation protocol by swapping the reward source
(``reward_source``): "constant" (+1 per step), "frozen" (g never updated), "env" (AC with
the environment reward). The learner never sees the environment reward otherwise:
trajectories carry it only for that baseline and for the learning-curve log.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from robots import Task
from rpcl.actor_critic import (
    ActorCritic,
    DemonstrationSource,
    NonFiniteError,
    Trajectory,
    check_finite,
    check_finite_params,
    demonstrate_all,
    make_optimizer,
    run_episode,
)
from rpcl.config import RPCLConfig
from rpcl.networks import NumpyActor, RewardNet
from rpcl.utility import FibonacciSchedule, eq8_weights, stereo_utility

__all__ = [
    "RPCL",
    "DemonstrationSource",
    "Inventory",
    "NonFiniteError",
    "Trajectory",
    "run_episode",
]


class Inventory:
    """The sample inventory M of capacity N (line 2): a ring buffer of trajectories.

    Sampling returns references to the stored trajectories; nothing is copied.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.items: list[Any] = []
        self.position = 0

    def __len__(self) -> int:
        return len(self.items)

    def add(self, item: Any) -> None:
        if len(self.items) < self.capacity:
            self.items.append(item)
        else:
            self.items[self.position] = item
        self.position = (self.position + 1) % self.capacity

    def sample(self, n: int, rng: np.random.Generator) -> list[Any]:
        idx = rng.choice(len(self.items), size=min(n, len(self.items)), replace=False)
        return [self.items[i] for i in idx]


class RPCL(ActorCritic):
    """Algorithm 1: the actor-critic on a reward g(s|φ) learned concurrently.

    Parameters
    ----------
    task, config, seed
        As :class:`rpcl.actor_critic.ActorCritic`.
    demonstrations
        Where τ* comes from: an online demonstrator or a recorded dataset. Needed only
        when the reward is learned with ρ > 0.
    """

    def __init__(
        self,
        task: Task,
        config: RPCLConfig,
        demonstrations: DemonstrationSource | None = None,
        seed: int = 0,
    ) -> None:
        if config.reward_source == "learned" and config.rho > 0 and demonstrations is None:
            raise ValueError("RPCL with ρ > 0 needs a demonstration source")
        super().__init__(task, config, seed)
        self.demonstrations = demonstrations
        # Line 1: φ. Line 3: its learning rate ε₁.
        scale = "tanh" if config.reward_scale == "tanh" else "none"
        self.reward = RewardNet(self.feature_dim, config.reward_hidden, scale)
        if config.input_scaling == "task":  # the observation part; actions pass unscaled
            center, spread = task.observation_normalizer()
            pad = self.feature_dim - len(center)
            self.reward.net[0].set([*center, *[0.0] * pad], [*spread, *[1.0] * pad])
        decay = config.reward_weight_decay if config.reward_scale == "weight_decay" else 0.0
        self.reward_opt = make_optimizer(
            config.reward_optimizer, self.reward, config.reward_lr, decay
        )
        # Line 2: the inventory M. Lines 4 and 10: the Fibonacci schedule and its index.
        self.inventory = Inventory(config.capacity)
        self.schedule = FibonacciSchedule()
        self.rho = config.rho  # line 5
        self.reward_updates = 0
        self.margins: list[float] = []  # D of every φ step

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        source = self.config.reward_source
        if source == "env":
            return torch.as_tensor(traj.env_rewards, dtype=torch.float32)
        if source == "constant":
            return torch.ones(traj.length)
        with torch.no_grad():  # "learned" and "frozen": g(s|φ) with φ held fixed
            return self.reward(self.reward_features(traj))

    def after_episode(self, traj: Trajectory) -> dict[str, Any]:
        c = self.config
        stats: dict[str, Any] = {}
        if c.reward_source == "learned":
            # Lines 19-20: store the trajectory (the states, to recompute G with the
            # current φ) — or, read literally, only its G value, which has no φ-gradient.
            self.inventory.add(traj if c.inventory == "states" else None)
            if self.schedule.due(self.episode):  # lines 21-22
                stats.update(self.reward_step())
        stats["rho"] = self.rho
        return stats

    # -- lines 21-31: the reward step -------------------------------------------------------
    def reward_step(self) -> dict[str, float]:
        """Update φ K times by eq. 8, then decay ρ (lines 23-31)."""
        c = self.config
        plus_actor = NumpyActor(self.policy)  # line 23: θ⁺ ← θ
        greedy = c.plus_rollout == "greedy"
        margins = []
        if c.reward_rollouts == "batched" and c.reward_steps > 1:
            # θ⁺ is fixed for the whole reward step (line 23), and the K inventory samples,
            # s0 draws, θ⁺ roll-outs and demonstrations (lines 25-27) do not depend on φ:
            # draw them all, run the roll-outs and the demonstrations as one batch each,
            # then take the K φ steps (line 28) in order. The inventory samples and the s0
            # draws come from their own streams in the sequential order; sampled θ⁺
            # actions are drawn per step for the whole batch, so those differ from the
            # sequential path's in value but not in distribution.
            K = c.reward_steps
            samples = [self.inventory.sample(c.n_samples, self.rng) for _ in range(K)]
            s0 = np.stack([self.draw_s0() for _ in range(K)])
            pluses = self._episodes(plus_actor, greedy, s0)
            demos: list[Trajectory | None] = [None] * K
            if self.rho > 0:  # with ρ = 0 the margin has no weight: no demonstration asked
                demos = list(demonstrate_all(self.demonstrations, s0))
                self.demonstrations_used += K
            for sampled, plus, demo in zip(samples, pluses, demos, strict=True):
                margins.append(self._phi_step(sampled, plus, demo))
        else:
            for _ in range(c.reward_steps):  # lines 24 and 30: repeat K times
                sampled = self.inventory.sample(c.n_samples, self.rng)  # line 25
                s0 = self.draw_s0()  # line 26
                plus = self._episode(plus_actor, greedy=greedy, s0=s0)
                demo = None
                if self.rho > 0:  # with ρ = 0 the margin has no weight: no demonstration
                    demo = self.demonstrations.demonstrate(s0)  # line 27
                    self.demonstrations_used += 1
                margins.append(self._phi_step(sampled, plus, demo))
        self.rho *= c.eta  # line 31
        self.reward_updates += 1
        self.margins.extend(margins)
        return {"margin": float(np.mean(margins)), "rho": self.rho}

    def _phi_step(self, sampled: list[Any], plus: Trajectory, demo: Trajectory | None) -> float:
        """One φ step (line 28): descend the eq. 8 gradient.

        Eq. 8 is ``Σ_s c_s ∇g(s)``; the surrogate ``Σ_s c_s g(s)`` has exactly that gradient.
        """
        c = self.config
        use_inventory = c.inventory == "states" and sampled
        inv_x = [self.reward_features(t) for t in sampled] if use_inventory else []
        plus_x = self.reward_features(plus)
        demo_x = self.reward_features(demo) if demo is not None else plus_x[:0]
        inv_w, plus_w, demo_w = eq8_weights(
            [len(x) for x in inv_x], len(plus_x), len(demo_x), c.gamma, c.gammas, self.rho
        )
        xs = [*inv_x, plus_x, demo_x]
        ws = [*inv_w, plus_w, demo_w]
        x = torch.cat(xs)
        w = torch.as_tensor(np.concatenate(ws), dtype=torch.float32)
        g = self.reward(x)
        surrogate = (w * g).sum()
        check_finite("reward loss", surrogate)
        self.reward_opt.zero_grad()
        surrogate.backward()
        self.reward_opt.step()
        check_finite_params("reward", self.reward)
        with torch.no_grad():  # D = U(τ⁺) − U(τ*) (line 28), for logs and the stop test
            g_plus = self.reward(plus_x)
            g_demo = self.reward(demo_x) if demo is not None else None
            margin = float(stereo_utility(g_plus, c.gammas))
            if g_demo is not None:
                margin -= float(stereo_utility(g_demo, c.gammas))
        return margin

    def should_stop(self) -> bool:
        """Line 12's stop condition: reads only learned quantities (the margins D)."""
        c = self.config
        if c.stop == "none":
            return False
        recent = self.margins[-c.stop_patience :]
        return len(recent) == c.stop_patience and all(m <= 0.0 for m in recent)

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "reward_updates": self.reward_updates}

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(),
            "reward": self.reward.state_dict(),
            "reward_opt": self.reward_opt.state_dict(),
            "schedule_index": self.schedule.index,
            "rho": self.rho,
            "reward_updates": self.reward_updates,
            "margins": list(self.margins),
            "inventory": self.inventory.items,
            "inventory_position": self.inventory.position,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.reward.load_state_dict(state["reward"])
        self.reward_opt.load_state_dict(state["reward_opt"])
        self.schedule.index = state["schedule_index"]
        self.rho = state["rho"]
        self.reward_updates = state["reward_updates"]
        self.margins = list(state["margins"])
        self.inventory.items = list(state["inventory"])
        self.inventory.position = state["inventory_position"]
