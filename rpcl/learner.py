"""Reward and Policy Concurrent Learning: Algorithm 1 of the paper, top to bottom.

Read beside Section 3 and Appendix 1. Line numbers ("line 18") refer to Algorithm 1;
equation numbers to Section 3. The same loop trains every method that uses the
actor-critic: RPCL (reward learned from demonstrations), AC with the environment reward,
and the controls (a constant reward, a frozen random reward net); only the reward source
and the reward step differ.

The learner never sees the environment reward unless ``reward_source="env"`` (the AC
baseline): trajectories carry it only so that AC can use it and curves can be logged.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from scipy.signal import lfilter
from torch import nn

from robots import Task
from rpcl.config import RPCLConfig
from rpcl.networks import Critic, NumpyActor, Policy, RewardNet
from rpcl.utility import FibonacciSchedule, eq8_weights, stereo_utility


class NonFiniteError(RuntimeError):
    """A loss or a parameter became NaN or infinite."""


@dataclass
class Trajectory:
    """One episode: observations of ``s_0..s_T`` and the actions ``a_0..a_{T-1}``."""

    obs: np.ndarray  # (T+1, obs_dim)
    actions: np.ndarray  # (T,) ints or (T, dim) floats
    env_rewards: np.ndarray | None = None  # (T,) — for AC-with-env-reward and logs only
    failed: bool = False
    truncated: bool = False
    score: float = 0.0  # the evaluation score — logged, never used to learn or stop

    @property
    def length(self) -> int:
        return len(self.obs) - 1


class DemonstrationSource(Protocol):
    """Gives the demonstration ``τ*_{s0}`` for an initial state (Algorithm 1, line 27)."""

    def demonstrate(self, s0: np.ndarray) -> Trajectory: ...


def run_episode(
    task: Task,
    sim: Any,
    act: Callable[[np.ndarray], np.ndarray],
    s0: np.ndarray,
) -> Trajectory:
    """Roll out ``act`` (observation row -> action row) from full state ``s0`` (B = 1).

    ``act`` must return valid actions (the learner's actors clip to the bounds), so the
    per-step validation of :meth:`Task.check_action` is skipped on this hot path.
    """
    sim.set_state(s0.reshape(1, -1))
    obs = [task.observe(sim.get_state())[0]]
    actions, rewards = [], []
    failed = truncated = False
    score = 0.0
    for t in range(task.time_limit):
        a = act(obs[-1][None, :])
        result = task.step(sim, a)
        obs.append(task.observe(sim.get_state())[0])
        actions.append(a[0])
        rewards.append(result.reward[0])
        score += result.score[0]
        if result.failed[0] or result.reached[0]:
            failed = bool(result.failed[0])
            break
        truncated = t == task.time_limit - 1
    score += float(task.terminal_score(sim.get_state(), np.array([not failed]))[0])
    return Trajectory(
        obs=np.asarray(obs, dtype=np.float32),
        actions=np.asarray(actions),
        env_rewards=np.asarray(rewards, dtype=np.float32),
        failed=failed,
        truncated=truncated,
        score=score,
    )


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


class RPCL:
    """Algorithm 1 (and, by swapping the reward source, the AC baseline and the controls).

    Parameters
    ----------
    task
        The robot task; training draws initial states from its distribution with
        ``task.training_rng(seed)``, never from the evaluation set.
    config
        Hyper-parameters (:class:`rpcl.config.RPCLConfig`).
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
        self.task, self.config, self.seed = task, config, seed
        if config.reward_source == "learned" and config.rho > 0 and demonstrations is None:
            raise ValueError("RPCL with ρ > 0 needs a demonstration source")
        self.demonstrations = demonstrations
        torch.manual_seed(seed)
        # The networks are tiny: intra-op threads only add synchronisation (and fight other
        # runs for the cores), so one run uses one thread.
        torch.set_num_threads(1)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
        self.s0_rng = task.training_rng(seed)
        obs_dim, spec = task.observation_dim, task.action_spec
        act_dim = (spec.n if spec.discrete else spec.shape[0]) or 0
        self.reward_inputs = obs_dim + (act_dim if config.reward_input == "state_action" else 0)

        # Line 1: initialise φ and θ (and the critic of the actor-critic).
        self.policy = Policy(obs_dim, config.policy_hidden, spec)
        self.critic = Critic(obs_dim, config.critic_hidden)
        scale = "tanh" if config.reward_scale == "tanh" else "none"
        self.reward = RewardNet(self.reward_inputs, config.reward_hidden, scale)
        # Line 3: learning rates ε₁ (φ) and ε₂ (θ).
        self.policy_opt = _optimizer(config.policy_optimizer, self.policy, config.policy_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr)
        decay = config.reward_weight_decay if config.reward_scale == "weight_decay" else 0.0
        self.reward_opt = _optimizer(config.reward_optimizer, self.reward, config.reward_lr, decay)
        # Line 2: the inventory M. Lines 4 and 10: the Fibonacci schedule and its index.
        self.inventory = Inventory(config.capacity)
        self.schedule = FibonacciSchedule()
        self.rho = config.rho  # line 5
        self.episode = 0
        self.demonstrations_used = 0
        self.env_steps = 0
        self.reward_updates = 0
        self.margins: list[float] = []  # D of every φ step
        self.stopped_early = False
        self.sim = task.make_simulator(1)
        self._sync_actor()

    # -- acting ---------------------------------------------------------------------------
    def _sync_actor(self) -> None:
        self.actor = NumpyActor(self.policy)

    def _sampling_act(self, actor: NumpyActor) -> Callable[[np.ndarray], np.ndarray]:
        return lambda obs: actor.to_env(actor.sample(obs, self.rng))

    def greedy_act(self, obs: np.ndarray) -> np.ndarray:
        return self.actor.to_env(self.actor.greedy(obs))

    def draw_s0(self) -> np.ndarray:
        """ "Initialize state s0" (lines 15 and 25): the training distribution, own stream."""
        return self.task.sample_initial_states(self.s0_rng, 1)[0]

    def _episode(
        self, actor: NumpyActor, greedy: bool = False, s0: np.ndarray | None = None
    ) -> Trajectory:
        s0 = self.draw_s0() if s0 is None else s0
        if greedy:
            act = lambda obs: actor.to_env(actor.greedy(obs))  # noqa: E731
        else:
            act = self._sampling_act(actor)
        traj = run_episode(self.task, self.sim, act, s0)
        self.env_steps += traj.length
        return traj

    # -- the reward g(·|φ) on a trajectory ------------------------------------------------
    def reward_features(self, traj: Trajectory) -> torch.Tensor:
        """Inputs of g for the transitions ``t = 0..T-1`` (the "reward index" option)."""
        states = traj.obs[1:] if self.config.reward_index == "next" else traj.obs[:-1]
        x = torch.as_tensor(states)
        if self.config.reward_input == "state_action":
            x = torch.cat([x, self._action_features(traj.actions)], dim=1)
        return x

    def _action_features(self, actions: np.ndarray) -> torch.Tensor:
        spec = self.task.action_spec
        if spec.discrete:
            return nn.functional.one_hot(torch.as_tensor(actions, dtype=torch.long), spec.n).float()
        return torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(actions), -1))

    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        """Per-transition rewards the policy learns from, ``r_t`` for ``t = 0..T-1``."""
        source = self.config.reward_source
        if source == "env":
            return torch.as_tensor(traj.env_rewards, dtype=torch.float32)
        if source == "constant":
            return torch.ones(traj.length)
        with torch.no_grad():  # "learned" and "frozen": g(s|φ) with φ held fixed
            return self.reward(self.reward_features(traj))

    # -- line 17-18: the policy step --------------------------------------------------------
    def policy_step(self, traj: Trajectory) -> dict[str, float]:
        """Advantage actor-critic on one trajectory with the current reward.

        ``Â_t = Σ_{j≥t} γ^(j−t) r_j − V̂(s_t)`` (Section 3.3), then
        ``θ ← θ + ε₂ Σ_t ∇ log π_θ(a_t|s_t) Â_t`` (line 18).
        """
        c = self.config
        rewards = self.step_rewards(traj)
        obs = torch.as_tensor(traj.obs[:-1])
        T = traj.length
        tail = 0.0
        if traj.truncated and c.bootstrap_truncation:
            with torch.no_grad():
                tail = float(self.critic(torch.as_tensor(traj.obs[-1:]))[0])
        elif traj.failed and c.terminal == "absorbing" and T > 0:
            tail = float(rewards[-1]) * c.gamma / (1.0 - c.gamma) if c.gamma < 1 else 0.0
        returns = _discounted_cumsum(rewards.numpy().astype(np.float64), c.gamma, tail)
        returns_t = torch.as_tensor(returns, dtype=torch.float32)

        values = self.critic(obs)
        advantage = (returns_t - values).detach()
        if c.advantage_norm and T > 1:
            advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
        dist = self.policy.distribution(obs)
        log_prob = dist.log_prob(self._action_tensor(traj.actions))
        reduce = torch.mean if c.policy_loss == "mean" else torch.sum
        actor_loss = -reduce(log_prob * advantage) - c.entropy_coef * dist.entropy().mean()
        critic_loss = nn.functional.mse_loss(values, returns_t)
        _check_finite("policy loss", actor_loss, critic_loss)

        self.policy_opt.zero_grad()
        actor_loss.backward()
        self.policy_opt.step()
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        _check_finite_params("policy", self.policy, self.critic)
        self._sync_actor()
        return {
            "actor_loss": float(actor_loss),
            "critic_loss": float(critic_loss),
            "learned_return": float(returns[0]) if T else 0.0,
        }

    def _action_tensor(self, actions: np.ndarray) -> torch.Tensor:
        if self.task.action_spec.discrete:
            return torch.as_tensor(actions, dtype=torch.long)
        return torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(actions), -1))

    # -- lines 21-31: the reward step -------------------------------------------------------
    def reward_step(self) -> dict[str, float]:
        """Update φ K times by eq. 8, then decay ρ (lines 23-31)."""
        c = self.config
        plus_actor = NumpyActor(self.policy)  # line 23: θ⁺ ← θ
        margins = []
        for _ in range(c.reward_steps):  # lines 24 and 30: repeat K times
            sampled = self.inventory.sample(c.n_samples, self.rng)  # line 25
            s0 = self.draw_s0()  # line 26
            plus = self._episode(plus_actor, greedy=c.plus_rollout == "greedy", s0=s0)
            demo = None
            if self.rho > 0:  # with ρ = 0 the margin has no weight: no demonstration asked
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
        _check_finite("reward loss", surrogate)
        self.reward_opt.zero_grad()
        surrogate.backward()
        self.reward_opt.step()
        _check_finite_params("reward", self.reward)
        with torch.no_grad():  # D = U(τ⁺) − U(τ*) (line 28), for logs and the stop test
            g_plus = self.reward(plus_x)
            g_demo = self.reward(demo_x) if demo is not None else None
            margin = float(stereo_utility(g_plus, c.gammas))
            if g_demo is not None:
                margin -= float(stereo_utility(g_demo, c.gammas))
        return margin

    # -- the main loop (lines 11-33) --------------------------------------------------------
    def should_stop(self) -> bool:
        """Line 12. Reads only learned quantities (the margins D), never the env reward."""
        c = self.config
        if self.episode <= c.min_episodes or c.stop == "none":
            return False
        recent = self.margins[-c.stop_patience :]
        return len(recent) == c.stop_patience and all(m <= 0.0 for m in recent)

    def train_episode(self) -> dict[str, Any]:
        """One iteration of the loop body (lines 15-32); returns the episode's statistics."""
        c = self.config
        self.episode += 1
        traj = self._episode(self.actor)  # lines 15-16
        stats: dict[str, Any] = {"episode": self.episode, "length": traj.length}
        stats.update(self.policy_step(traj))  # lines 17-18
        stats["env_score"] = traj.score  # logged for the learning curve only
        learns_reward = c.reward_source == "learned"
        if learns_reward:
            # Lines 19-20: store the trajectory (the states, to recompute G with the
            # current φ) — or, read literally, only its G value, which has no φ-gradient.
            self.inventory.add(traj if c.inventory == "states" else None)
            if self.schedule.due(self.episode):  # lines 21-22
                stats.update(self.reward_step())
        stats["demonstrations"] = self.demonstrations_used
        stats["rho"] = self.rho
        return stats

    def train(
        self,
        episodes: int | None = None,
        callback: Callable[[dict[str, Any]], bool | None] | None = None,
    ) -> dict[str, Any]:
        """Run until ``episodes`` (default E) or the stop condition; ``callback`` may stop."""
        total = self.config.episodes if episodes is None else episodes
        start = time.perf_counter()
        while self.episode < total:  # line 11
            if self.should_stop():  # lines 12-14
                self.stopped_early = True
                break
            stats = self.train_episode()
            if callback is not None and callback(stats) is False:
                break
        return {
            "episodes": self.episode,
            "env_steps": self.env_steps,
            "demonstrations": self.demonstrations_used,
            "reward_updates": self.reward_updates,
            "stopped_early": self.stopped_early,
            "wall_time_s": time.perf_counter() - start,
        }

    # -- checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.as_dict(),
            "task": self.task.task_id,
            "seed": self.seed,
            "policy": self.policy.state_dict(),
            "critic": self.critic.state_dict(),
            "reward": self.reward.state_dict(),
            "policy_opt": self.policy_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "reward_opt": self.reward_opt.state_dict(),
            "rng": self.rng.bit_generator.state,
            "s0_rng": self.s0_rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "schedule_index": self.schedule.index,
            "rho": self.rho,
            "episode": self.episode,
            "demonstrations_used": self.demonstrations_used,
            "env_steps": self.env_steps,
            "reward_updates": self.reward_updates,
            "margins": list(self.margins),
            "inventory": self.inventory.items,
            "inventory_position": self.inventory.position,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.reward.load_state_dict(state["reward"])
        self.policy_opt.load_state_dict(state["policy_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.reward_opt.load_state_dict(state["reward_opt"])
        self.rng.bit_generator.state = state["rng"]
        self.s0_rng.bit_generator.state = state["s0_rng"]
        torch.set_rng_state(state["torch_rng"])
        self.schedule.index = state["schedule_index"]
        self.rho = state["rho"]
        self.episode = state["episode"]
        self.demonstrations_used = state["demonstrations_used"]
        self.env_steps = state["env_steps"]
        self.reward_updates = state["reward_updates"]
        self.margins = list(state["margins"])
        self.inventory.items = list(state["inventory"])
        self.inventory.position = state["inventory_position"]
        self._sync_actor()


def _optimizer(kind: str, module: nn.Module, lr: float, weight_decay: float = 0.0):
    if kind == "adam":
        return torch.optim.Adam(module.parameters(), lr=lr, weight_decay=weight_decay)
    return torch.optim.SGD(module.parameters(), lr=lr, weight_decay=weight_decay)


def _discounted_cumsum(rewards: np.ndarray, gamma: float, tail: float) -> np.ndarray:
    """``R_t = Σ_{j≥t} γ^(j−t) r_j + γ^(T−t) tail`` for every t."""
    T = len(rewards)
    out = lfilter([1.0], [1.0, -gamma], rewards[::-1])[::-1]
    return out + tail * gamma ** (T - np.arange(T))


def _check_finite(what: str, *values: torch.Tensor) -> None:
    for v in values:
        if not torch.isfinite(v).all():
            raise NonFiniteError(f"{what} is not finite ({float(v)})")


def _check_finite_params(what: str, *modules: nn.Module) -> None:
    for m in modules:
        for name, p in m.named_parameters():
            if not torch.isfinite(p).all():
                raise NonFiniteError(f"{what} parameter {name} is not finite")
