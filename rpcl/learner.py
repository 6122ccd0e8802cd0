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
    NonFiniteError,
    check_finite,
    check_finite_params,
    make_optimizer,
)
from rpcl.config import RPCLConfig
from rpcl.diagnostics import probe_actions, probe_observations, reward_statistics, torch_inputs
from rpcl.networks import NumpyActor, RewardNet
from rpcl.rollout import DemonstrationSource, Trajectory, demonstrate_all, run_episode
from rpcl.utility import FibonacciSchedule, eq8_weights, stereo_weights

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
            config.reward_optimizer, self.reward, reward_step_size(config), decay
        )
        # Line 2: the inventory M. Lines 4 and 10: the Fibonacci schedule and its index.
        self.inventory = Inventory(config.capacity)
        self.schedule = FibonacciSchedule()
        self.rho = config.rho  # line 5
        self.reward_updates = 0
        self.margins: list[float] = []  # D of every φ step, read before the step (line 29)
        # The reward diagnostics' fixed probe inputs (rpcl.diagnostics); never learned from.
        actions = probe_actions(task) if config.reward_input == "state_action" else None
        self.probe_x = torch_inputs(task, probe_observations(task), actions)

    def phi_features(self, traj: Trajectory) -> torch.Tensor:
        """Inputs of g for ``s_1..s_T``: G (Section 2.2) and eq. 8 sum ``g(s_j)``,
        ``j = 1..T``, whatever index the policy's rewards use (``reward_index``)."""
        x = torch.as_tensor(traj.obs[1:])
        if self.config.reward_input == "state_action":  # (s_{t+1}, a_t), as "next" pairs them
            x = torch.cat([x, self.action_features(traj.actions)], dim=1)
        return x

    def absorbing_reward(self, traj: Trajectory) -> float:
        """``g(s_T)``: an absorbed step stays in ``s_T`` (for both reward indices)."""
        if self.config.reward_source in ("learned", "frozen"):
            with torch.no_grad():
                return float(self.reward(self.phi_features(traj)[-1:])[0])
        if self.config.reward_source == "constant":
            return 1.0
        return super().absorbing_reward(traj)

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
                stats.update(self.reward_diagnostics())
        elif c.reward_source in ("constant", "frozen") and self.schedule.due(self.episode):
            stats.update(self.reward_diagnostics())  # the controls' rewards, on one schedule
        stats["rho"] = self.rho
        return stats

    def reward_diagnostics(self) -> dict[str, Any]:
        """Saturation and spread of the reward on the fixed probe set (rpcl.diagnostics)."""
        source = self.config.reward_source
        if source == "env":
            return {}
        if source == "constant":
            return reward_statistics(np.ones(len(self.probe_x)), bound=1.0)
        with torch.no_grad():
            g = self.reward(self.probe_x).numpy()
        return reward_statistics(g, bound=1.0 if self.reward.scale == "tanh" else None)

    # -- lines 21-32: the reward step -------------------------------------------------------
    def reward_step(self) -> dict[str, float]:
        """Update φ K times by eq. 8, then decay ρ (lines 23-32)."""
        c = self.config
        plus_actor = NumpyActor(self.policy)  # line 23: θ⁺ ← θ
        greedy = c.plus_rollout == "greedy"
        margins = []
        if c.reward_rollouts == "batched" and c.reward_steps > 1:
            # θ⁺ is fixed for the whole reward step (line 23), and the K inventory samples,
            # s0 draws, θ⁺ roll-outs and demonstrations (lines 25-28) do not depend on φ:
            # draw them all, run the roll-outs and the demonstrations as one batch each,
            # then take the K φ steps (lines 29-30) in order. The inventory samples and the
            # s0 draws come from their own streams in the sequential order; sampled θ⁺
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
                self.demonstrator_env_steps += sum(d.length for d in demos)
            for sampled, plus, demo in zip(samples, pluses, demos, strict=True):
                margins.append(self._phi_step(sampled, plus, demo))
        else:
            for _ in range(c.reward_steps):  # lines 24 and 31: repeat K times
                sampled = self.inventory.sample(c.n_samples, self.rng)  # line 25
                s0 = self.draw_s0()  # line 26
                plus = self._episode(plus_actor, greedy=greedy, s0=s0)  # line 27
                demo = None
                if self.rho > 0:  # with ρ = 0 the margin has no weight: no demonstration
                    demo = self.demonstrations.demonstrate(s0)  # line 28
                    self.demonstrations_used += 1
                    self.demonstrator_env_steps += demo.length
                margins.append(self._phi_step(sampled, plus, demo))  # lines 29-30
        self.rho *= c.eta  # line 32
        self.reward_updates += 1
        self.margins.extend(margins)
        return {"margin": float(np.mean(margins)), "rho": self.rho}

    def _phi_step(self, sampled: list[Any], plus: Trajectory, demo: Trajectory | None) -> float:
        """Line 29: D = U(τ⁺) − U(τ*) under the current φ; line 30: one φ step down eq. 8.

        Eq. 8 is ``Σ_s c_s ∇g(s)``; the surrogate ``Σ_s c_s g(s)`` has exactly that gradient.
        The φ-update designs of :class:`rpcl.config.RPCLConfig` act here: the scale
        regulariser adds ``λ · mean_s g(s)²`` over the step's states, the trust region
        bounds the gradient's norm, the horizon scaling is in the step size ε₁ / H.
        Returns D, read before the step: the φ the policy was trained on.
        """
        c = self.config
        use_inventory = c.inventory == "states" and sampled
        inventory = list(sampled) if use_inventory else []
        inv_x = [self.phi_features(t) for t in inventory]
        plus_x = self.phi_features(plus)
        demo_x = self.phi_features(demo) if demo is not None else plus_x[:0]
        plus_k = self.absorbed_steps(plus)
        demo_k = self.absorbed_steps(demo) if demo is not None else 0
        inv_w, plus_w, demo_w = eq8_weights(
            [len(x) for x in inv_x],
            len(plus_x),
            len(demo_x),
            c.gamma,
            c.gammas,
            self.rho,
            inventory_absorbed=[self.absorbed_steps(t) for t in inventory],
            plus_absorbed=plus_k,
            demo_absorbed=demo_k,
        )
        x = torch.cat([*inv_x, plus_x, demo_x])
        w = torch.as_tensor(np.concatenate([*inv_w, plus_w, demo_w]), dtype=torch.float32)
        g = self.reward(x)
        with torch.no_grad():  # line 29: D (for the logs and the stop test)
            n_plus, n_demo = len(plus_x), len(demo_x)
            g_plus = g[len(x) - n_plus - n_demo : len(x) - n_demo].double().numpy()
            margin = float(stereo_weights(c.gammas, n_plus, plus_k) @ g_plus)
            if demo is not None:
                g_demo = g[len(x) - n_demo :].double().numpy()
                margin -= float(stereo_weights(c.gammas, n_demo, demo_k) @ g_demo)
        surrogate = (w * g).sum()
        if c.reward_l2 > 0:  # design (c): a finite minimiser g(s) = −N c_s / (2λ)
            surrogate = surrogate + c.reward_l2 * (g**2).mean()
        check_finite("reward loss", surrogate)
        self.reward_opt.zero_grad()
        surrogate.backward()
        if c.reward_grad_clip is not None:  # design (b): a trust region on the step
            torch.nn.utils.clip_grad_norm_(self.reward.parameters(), c.reward_grad_clip)
        self.reward_opt.step()  # line 30
        check_finite_params("reward", self.reward)
        return margin

    def should_stop(self) -> bool:
        """Line 12's stop condition: reads only learned quantities (the margins D).

        "utility": the learner's stereo utility has matched the demonstrations' (D ≥ 0, read
        before each φ step) for ``stop_patience`` consecutive φ steps.
        """
        c = self.config
        if c.stop == "none":
            return False
        recent = self.margins[-c.stop_patience :]
        return len(recent) == c.stop_patience and all(m >= 0.0 for m in recent)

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


def reward_step_size(config: RPCLConfig) -> float:
    """φ's learning rate: ε₁, or ε₁ / H with ``H = 1 / (1 − max(Γ ∪ {γ}))`` under
    ``reward_step_scale="horizon"`` (design (a), see :class:`rpcl.config.RPCLConfig`)."""
    if config.reward_step_scale == "none":
        return config.reward_lr
    return config.reward_lr * (1.0 - max(*config.gammas, config.gamma))
