"""Reward and Policy Concurrent Learning: Algorithm 1 of the paper, top to bottom.

Read beside Section 3 and Appendix 1. Line numbers ("line 18") refer to Algorithm 1;
equation numbers to Section 3. Algorithm 1 is two learners and one loop:

* the reward learner (:class:`RewardLearner`, lines 1-10 and 19-32): the reward network
  g(s|φ) (eq. 1), the inventory M, the Fibonacci schedule, the θ⁺ roll-outs and the
  demonstrations, the φ step of eqs. 6-8 and the decay of ρ;
* the policy learner (lines 15-18, :mod:`rpcl.policy_learner`): Algorithm 1's actor-critic
  (:mod:`rpcl.actor_critic`, the default) or a stable-baselines3 algorithm (:mod:`rpcl.sb3`);
* :meth:`RPCL.train_step`, which reads lines 11-32 in order (lines 11-14, the loop and its
  stop test, are :class:`rpcl.loop.TrainingLoop`'s).

The controls of the evaluation protocol are other reward sources (:mod:`rpcl.rewards`,
``reward_source``): "constant" (``constant_reward``, +1, per step), "frozen" (g never
updated), "env" (the policy learner with the environment reward). The learner never sees
the environment reward otherwise: trajectories carry it only for that baseline and for the
learning-curve log.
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
from rpcl.diagnostics import probe_actions, probe_observations
from rpcl.loop import TrainingLoop
from rpcl.networks import RewardNet
from rpcl.policy_learner import PolicyLearner
from rpcl.rewards import (
    NetworkReward,
    RewardSource,
    reward_inputs,
    reward_source,
    transition_states,
)
from rpcl.rollout import DemonstrationSource, Trajectory, demonstrate_all, run_episode
from rpcl.utility import FibonacciSchedule, eq8_weights, stereo_weights

__all__ = [
    "RPCL",
    "DemonstrationSource",
    "Inventory",
    "NonFiniteError",
    "RewardLearner",
    "Trajectory",
    "make_policy_learner",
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


class RewardLearner(NetworkReward):
    """The reward half of Algorithm 1: φ, M, F and ρ (lines 1-10), the φ step (lines 19-32).

    It is the "learned" reward source (:mod:`rpcl.rewards`): g(s|φ) with φ held fixed while
    the policy learns, and, after each of the policy learner's episodes, lines 19-32.

    Parameters
    ----------
    task, config
        The task and the run's hyper-parameters.
    demonstrations
        Where τ* comes from (line 28); needed only with ρ > 0.
    policy
        The policy learner: its θ⁺ roll-outs (line 27), its s₀ stream (line 26) and its
        generator (the inventory samples of line 25 are drawn from it).
    """

    def __init__(
        self,
        task: Task,
        config: RPCLConfig,
        demonstrations: DemonstrationSource | None,
        policy: PolicyLearner,
    ) -> None:
        self.task, self.config = task, config
        super().__init__(self)
        self.demonstrations = demonstrations
        self.rng = policy.rng
        spec = task.action_spec
        action_dim = (spec.n if spec.discrete else spec.shape[0]) or 0
        self.feature_dim = task.observation_dim + (
            action_dim if config.reward_input == "state_action" else 0
        )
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
        self.demonstrations_used = 0
        self.demonstrator_env_steps = 0  # the demonstrations' control steps, apart
        # The reward diagnostics' fixed probe inputs (rpcl.diagnostics); never learned from.
        actions = probe_actions(task) if config.reward_input == "state_action" else None
        self.probe_x = reward_inputs(task, config, probe_observations(task), actions)

    def phi_features(self, traj: Trajectory) -> torch.Tensor:
        """Inputs of g for ``s_1..s_T``: G (Section 2.2) and eq. 8 sum ``g(s_j)``,
        ``j = 1..T``, whatever index the policy's rewards use (``reward_index``)."""
        # (s_{t+1}, a_t) under "state_action", as "next" pairs them
        return reward_inputs(self.task, self.config, traj.obs[1:], traj.actions)

    def absorbed_steps(self, traj: Trajectory) -> int:
        """Steps ``traj`` spends held in its terminal state before the horizon (0 unless the
        task is a termination-free version and the episode ended by a terminal event)."""
        return self.task.absorbed_steps(traj.length, traj.failed or traj.reached)

    # -- lines 19-32 --------------------------------------------------------------------------
    def after_episode(
        self, traj: Trajectory, episode: int, policy: PolicyLearner
    ) -> dict[str, Any]:
        """Lines 19-20: store the episode; lines 21-32: the reward step when it is due."""
        c = self.config
        stats: dict[str, Any] = {}
        # Lines 19-20: store the trajectory (the states, to recompute G with the current φ)
        # — or, read literally, only its G value, which has no φ-gradient.
        self.inventory.add(traj if c.inventory == "states" else None)
        if self.schedule.due(episode):  # lines 21-22
            stats.update(self.reward_step(policy))
            stats.update(self.diagnostics())
        stats["rho"] = self.rho
        return stats

    def reward_step(self, policy: PolicyLearner) -> dict[str, float]:
        """Update φ K times by eq. 8, then decay ρ (lines 23-32)."""
        c = self.config
        plus_actor = policy.freeze()  # line 23: θ⁺ ← θ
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
            s0 = np.stack([policy.draw_s0() for _ in range(K)])
            s0, pluses = self._starts(policy, plus_actor, s0, greedy)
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
                s0 = policy.draw_s0()  # line 26
                starts, pluses = self._starts(policy, plus_actor, s0[None], greedy)  # line 27
                s0, plus = starts[0], pluses[0]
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

    def _starts(
        self, policy: PolicyLearner, plus_actor: Any, s0: np.ndarray, greedy: bool
    ) -> tuple[np.ndarray, list[Trajectory]]:
        """Line 27: θ⁺ from each row of ``s0``; with ``demo_starts="visited"`` a row is then
        replaced, with probability ``visited_fraction``, by a uniformly drawn non-terminal
        state of its roll-out, θ⁺ rolled out again from there. Returns the starts the
        demonstrations take (line 28) and θ⁺'s roll-outs from them."""
        c = self.config
        if c.demo_starts == "initial":
            return s0, policy.plus_rollouts(plus_actor, s0, greedy)
        pluses = policy.plus_rollouts(plus_actor, s0, greedy, record_states=True)
        starts = np.array(s0, dtype=np.float64)
        moved = []
        for k, plus in enumerate(pluses):
            if plus.length > 0 and self.rng.random() < c.visited_fraction:
                starts[k] = plus.states[self.rng.integers(plus.length)]  # s_0..s_{T-1}
                moved.append(k)
        if moved:
            again = policy.plus_rollouts(plus_actor, starts[moved], greedy)
            for k, plus in zip(moved, again, strict=True):
                pluses[k] = plus
        for plus in pluses:
            plus.states = None  # the inventory keeps observations only
        return starts, pluses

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

    def state_dict(self) -> dict[str, Any]:
        """φ, its optimiser, the schedule index, ρ, the margins D and the inventory M."""
        return {
            "reward": self.reward.state_dict(),
            "reward_opt": self.reward_opt.state_dict(),
            "schedule_index": self.schedule.index,
            "rho": self.rho,
            "reward_updates": self.reward_updates,
            "margins": list(self.margins),
            "inventory": self.inventory.items,
            "inventory_position": self.inventory.position,
            "demonstrator_env_steps": self.demonstrator_env_steps,
            "demonstrations_used": self.demonstrations_used,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.reward.load_state_dict(state["reward"])
        self.reward_opt.load_state_dict(state["reward_opt"])
        self.schedule.index = state["schedule_index"]
        self.rho = state["rho"]
        self.reward_updates = state["reward_updates"]
        self.margins = list(state["margins"])
        self.inventory.items = list(state["inventory"])
        self.inventory.position = state["inventory_position"]
        self.demonstrator_env_steps = state.get("demonstrator_env_steps", 0)
        self.demonstrations_used = state["demonstrations_used"]


def make_policy_learner(task: Task, config: RPCLConfig, seed: int) -> PolicyLearner:
    """The policy learner ``config.policy_learner`` names (:mod:`rpcl.policy_learner`)."""
    if config.policy_learner == "ac":
        return ActorCritic(task, config, seed)
    from rpcl.sb3 import SB3Learner  # stable-baselines3 is imported only when asked for

    return SB3Learner(task, config, seed)


class RPCL(TrainingLoop):
    """Algorithm 1: a policy learner on a reward g(s|φ) learned concurrently.

    Parameters
    ----------
    task
        The robot task; training draws initial states from its distribution with
        ``task.training_rng(seed)``, never from the evaluation set.
    config
        Hyper-parameters (:class:`rpcl.config.RPCLConfig`); ``policy_learner`` names the
        policy learner, ``reward_source`` the reward it learns from.
    demonstrations
        Where τ* comes from: an online demonstrator or a recorded dataset. Needed only
        when the reward is learned with ρ > 0.
    seed
        Seeds torch, the action sampling and the initial-state stream.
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
        self.task, self.config, self.seed = task, config, seed
        # Line 1: θ, and line 3: ε₂ (the policy learner's); then φ, M, F, ρ (lines 1-10).
        self.policy_learner = make_policy_learner(task, config, seed)
        self.reward_learner = RewardLearner(task, config, demonstrations, self.policy_learner)
        self.rewards: RewardSource = reward_source(self.reward_learner)
        self.episode = 0
        self.stopped_early = False

    def train_step(self) -> dict[str, Any]:
        """One pass of line 11's loop body, lines 15-32 (lines 11-14: :class:`TrainingLoop`)."""
        self.episode += 1
        # Lines 15-18: θ rolled out from a fresh s0 and learning from the rewards g(s|φ).
        traj, learned = self.policy_learner.learn_episode(self.rewards)
        stats: dict[str, Any] = {"episode": self.episode, "length": traj.length, **learned}
        stats["env_score"] = traj.score  # logged for the learning curve only
        # Lines 19-32: store τ, and on the Fibonacci schedule the φ steps and ρ's decay.
        stats.update(self.rewards.after_episode(traj, self.episode, self.policy_learner))
        stats["demonstrations"] = self.reward_learner.demonstrations_used
        return stats

    train_episode = train_step

    def should_stop(self) -> bool:
        """Line 12's stop condition: reads only learned quantities (the margins D).

        "utility": the learner's stereo utility has matched the demonstrations' (D ≥ 0, read
        before each φ step) for ``stop_patience`` consecutive φ steps.
        """
        c = self.config
        if c.stop == "none":
            return False
        recent = self.reward_learner.margins[-c.stop_patience :]
        return len(recent) == c.stop_patience and all(m >= 0.0 for m in recent)

    def close(self) -> None:
        """Release the policy learner's resources (a stable-baselines3 worker thread)."""
        self.policy_learner.close()

    # -- the halves' quantities, read by the run's logs, snapshots and tests --------------------
    @property
    def env_steps(self) -> int:
        """The learner's own control steps (θ and θ⁺ roll-outs); demonstrations apart."""
        return self.policy_learner.env_steps

    @property
    def demonstrations_used(self) -> int:
        return self.reward_learner.demonstrations_used

    @property
    def demonstrator_env_steps(self) -> int:
        return self.reward_learner.demonstrator_env_steps

    @property
    def reward(self) -> RewardNet:
        """The reward network g(·|φ)."""
        return self.reward_learner.reward

    @property
    def policy(self) -> Any:
        """The policy learner's policy network (a :class:`rpcl.networks.Policy` for "ac")."""
        return self.policy_learner.policy

    @property
    def inventory(self) -> Inventory:
        return self.reward_learner.inventory

    @property
    def margins(self) -> list[float]:
        """D of every φ step (line 29), read before the step."""
        return self.reward_learner.margins

    @margins.setter
    def margins(self, value: list[float]) -> None:
        self.reward_learner.margins = list(value)

    def policy_step(self, traj: Trajectory) -> dict[str, float]:
        """Lines 17-18 on ``traj`` with the run's reward (the actor-critic learner's step)."""
        return self.policy_learner.policy_step(traj, self.rewards)

    def __getattr__(self, name: str) -> Any:
        # The actor-critic's own parts (critic, actor, sim, ...) and the reward learner's
        # (rho, schedule, _phi_step, ...) for the tests and the analyses that read them.
        if name in ("policy_learner", "reward_learner"):
            raise AttributeError(name)
        for half in (self.policy_learner, self.reward_learner):
            if hasattr(half, name):
                return getattr(half, name)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def reward_features(self, traj: Trajectory) -> torch.Tensor:
        """Inputs of g for the transitions ``t = 0..T-1`` (the "reward index" option)."""
        states = transition_states(self.config, traj)
        return reward_inputs(self.task, self.config, states, traj.actions)

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        """The rewards the policy learns from on ``traj`` (the reward source's)."""
        return self.rewards.step_rewards(traj)

    def absorbing_reward(self, traj: Trajectory) -> float:
        return self.rewards.absorbing_reward(traj)

    def reward_diagnostics(self) -> dict[str, Any]:
        """Saturation and spread of the reward on the fixed probe set (rpcl.diagnostics)."""
        return self.rewards.diagnostics()

    def summary(self) -> dict[str, Any]:
        """Counters reported beside the score (demonstrations, environment steps; for an SB3
        learner also ``sb3_num_timesteps``, the steps it learned from)."""
        out = {
            "episodes": self.episode,
            "env_steps": self.env_steps,
            "demonstrator_env_steps": self.demonstrator_env_steps,
            "demonstrations": self.demonstrations_used,
            "stopped_early": self.stopped_early,
            "reward_updates": self.reward_learner.reward_updates,
            "policy_learner": self.config.policy_learner,
        }
        sb3_steps = getattr(self.policy_learner, "sb3_num_timesteps", None)
        if sb3_steps is not None:
            out["sb3_num_timesteps"] = sb3_steps
        return out

    def state_dict(self) -> dict[str, Any]:
        """The policy learner's state, then the reward learner's (one flat plain dict)."""
        return {
            **self.policy_learner.state_dict(),
            "kind": type(self).__name__,
            "config": self.config.as_dict(),
            "task": self.task.task_id,
            "seed": self.seed,
            "episode": self.episode,
            **self.reward_learner.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy_learner.load_state_dict(state)
        self.reward_learner.load_state_dict(state)
        self.episode = state["episode"]


def reward_step_size(config: RPCLConfig) -> float:
    """φ's learning rate: ε₁, or ε₁ / H with ``H = 1 / (1 − max(Γ ∪ {γ}))`` under
    ``reward_step_scale="horizon"`` (design (a), see :class:`rpcl.config.RPCLConfig`)."""
    if config.reward_step_scale == "none":
        return config.reward_lr
    return config.reward_lr * (1.0 - max(*config.gammas, config.gamma))
