"""The advantage actor-critic (Section 3.3 of the paper): Algorithm 1's policy learner.

One episode, top to bottom: roll out π_θ from a fresh initial state, score each
transition with a reward, take one actor-critic step (Algorithm 1, lines 15-18). It is
the default policy learner of RPCL (``policy_learner="ac"``, :mod:`rpcl.policy_learner`:
:meth:`ActorCritic.learn_episode` with a reward source of :mod:`rpcl.rewards`, θ⁺ roll-outs
by :meth:`ActorCritic.plus_rollouts`). The IRL baselines GAIL and max-margin subclass it
and run its own loop (:meth:`ActorCritic.train_episode`), defining the reward in
:meth:`ActorCritic.step_rewards` and its update in :meth:`ActorCritic.after_episode`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from scipy.signal import lfilter
from torch import nn

from robots import Task
from rpcl.config import RPCLConfig
from rpcl.loop import TrainingLoop
from rpcl.networks import Critic, NumpyActor, Policy, action_features
from rpcl.rewards import RewardSource
from rpcl.rollout import Trajectory, run_episode, run_episodes
from rpcl.utility import geometric_sum

if TYPE_CHECKING:
    from rpcl.fast import CompiledEpisodes


class NonFiniteError(RuntimeError):
    """A loss or a parameter became NaN or infinite."""


class ActorCritic(TrainingLoop):
    """Advantage actor-critic on a reward supplied by the subclass.

    Parameters
    ----------
    task
        The robot task; training draws initial states from its distribution with
        ``task.training_rng(seed)``, never from the evaluation set.
    config
        Hyper-parameters (:class:`rpcl.config.RPCLConfig`).
    seed
        Seeds torch, the action sampling and the initial-state stream.
    """

    # Sampled one-copy roll-outs through rpcl.fast where the task has a compiled step (the
    # same numbers); False keeps every roll-out in run_episode (the tests compare the two).
    compiled_rollouts: bool = True

    def __init__(self, task: Task, config: RPCLConfig, seed: int = 0) -> None:
        self.task, self.config, self.seed = task, config, seed
        torch.manual_seed(seed)
        # The networks are tiny: intra-op threads only add synchronisation (and fight other
        # runs for the cores), so one run uses one thread.
        torch.set_num_threads(1)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
        self.s0_rng = task.training_rng(seed)
        obs_dim, spec = task.observation_dim, task.action_spec
        self.action_dim = (spec.n if spec.discrete else spec.shape[0]) or 0
        self.feature_dim = obs_dim + (
            self.action_dim if config.reward_input == "state_action" else 0
        )
        # θ (Algorithm 1, line 1) and the critic V̂; ε₂ is θ's learning rate (line 3).
        self.policy = Policy(obs_dim, config.policy_hidden, spec, config.init_log_std)
        self.critic = Critic(obs_dim, config.critic_hidden)
        if config.input_scaling == "task":
            center, scale = task.observation_normalizer()
            self.policy.net[0].set(center, scale)
            self.critic.net[0].set(center, scale)
        self.policy_opt = make_optimizer(config.policy_optimizer, self.policy, config.policy_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr)
        self.episode = 0
        self.env_steps = 0  # the learner's own control steps (θ and θ⁺ roll-outs)
        self.demonstrator_env_steps = 0  # the demonstrations' control steps, apart
        self.demonstrations_used = 0
        self.stopped_early = False
        self.sim = task.make_simulator(1)
        self._batch_sims: dict[int, Any] = {}  # batch size -> simulator (reward steps)
        self._compiled: CompiledEpisodes | bool | None = False  # not looked up yet
        self._sync_actor()
        # Built and compiled here (on a throwaway copy), before a training clock starts: the
        # first episode's time is an episode's, not numba's ~2 s.
        compiled = self._compiled_episodes()
        if compiled is not None and compiled.supports(self.actor):
            compiled.warm_up(self.actor)

    # -- acting ---------------------------------------------------------------------------
    def _sync_actor(self) -> None:
        self.actor = NumpyActor(self.policy)

    def _sampling_act(self, actor: NumpyActor) -> Callable[[np.ndarray], np.ndarray]:
        rng, sample = self.rng, actor.sample
        if actor.discrete:  # to_env is the identity on discrete actions
            return lambda obs: sample(obs, rng)
        return lambda obs: actor.to_env(sample(obs, rng))

    def draw_s0(self) -> np.ndarray:
        """ "Initialize state s0" (lines 15 and 26): the training distribution, own stream."""
        return self.task.sample_initial_states(self.s0_rng, 1)[0]

    def _episode(
        self, actor: NumpyActor, greedy: bool = False, s0: np.ndarray | None = None
    ) -> Trajectory:
        s0 = self.draw_s0() if s0 is None else s0
        compiled = self._compiled_episodes()
        if not greedy and compiled is not None and compiled.supports(actor):
            # The same trajectory and draws as run_episode below, in one compiled call.
            traj = Trajectory(**compiled.run(actor, self.rng, s0))
        else:
            if greedy:
                act = lambda obs: actor.to_env(actor.greedy(obs))  # noqa: E731
            else:
                act = self._sampling_act(actor)
            traj = run_episode(self.task, self.sim, act, s0)
        self.env_steps += traj.length
        return traj

    def _compiled_episodes(self) -> CompiledEpisodes | None:
        """The compiled roll-outs of :mod:`rpcl.fast` where the task has a compiled step
        (built once, by the constructor, which also compiles them: ~2 s per process), else
        ``None``."""
        if self._compiled is False:
            from rpcl.fast import CompiledEpisodes

            ok = self.compiled_rollouts and CompiledEpisodes.available(self.task, self.sim)
            self._compiled = CompiledEpisodes(self.task, self.sim) if ok else None
        return self._compiled

    def _episodes(
        self, actor: NumpyActor, greedy: bool, s0: np.ndarray, record_states: bool = False
    ) -> list[Trajectory]:
        """One episode from each row of ``s0``, all stepped together (:func:`run_episodes`).

        The ``len(s0)``-copy simulator is built once and kept: a scheduled reward step asks
        for the same number of roll-outs every time (K, Algorithm 1 line 24).
        """
        if greedy:
            act = lambda obs: actor.to_env(actor.greedy(obs))  # noqa: E731
        else:
            act = self._sampling_act(actor)
        B = len(s0)
        if B not in self._batch_sims:
            self._batch_sims[B] = self.task.make_simulator(B)
        trajs = run_episodes(self.task, self._batch_sims[B], act, s0, record_states)
        self.env_steps += sum(t.length for t in trajs)
        return trajs

    # -- the reward g(·|φ) on a trajectory ------------------------------------------------
    def reward_features(self, traj: Trajectory) -> torch.Tensor:
        """Inputs of g for the transitions ``t = 0..T-1`` (the "reward index" option)."""
        states = traj.obs[1:] if self.config.reward_index == "next" else traj.obs[:-1]
        x = torch.as_tensor(states)
        if self.config.reward_input == "state_action":
            x = torch.cat([x, self.action_features(traj.actions)], dim=1)
        return x

    def action_features(self, actions: np.ndarray) -> torch.Tensor:
        return action_features(self.task.action_spec, actions)

    # -- the termination-free task versions --------------------------------------------------
    def absorbed_steps(self, traj: Trajectory) -> int:
        """Steps ``traj`` spends held in its terminal state before the horizon (0 unless the
        task is a termination-free version and the episode ended by a terminal event)."""
        return self.task.absorbed_steps(traj.length, traj.failed or traj.reached)

    def absorbing_reward(self, traj: Trajectory) -> float:
        """Reward of one absorbed step: the task's for the environment reward, otherwise
        the reward of the episode's last transition, held ("keeping its reward")."""
        if self.config.reward_source == "env":
            return float(self.task.absorbing_reward)
        return float(self.step_rewards(traj)[-1])

    # -- what a method defines -------------------------------------------------------------
    def step_rewards(self, traj: Trajectory) -> torch.Tensor:
        """Per-transition rewards the policy learns from, ``r_t`` for ``t = 0..T-1``."""
        return torch.as_tensor(traj.env_rewards, dtype=torch.float32)

    def after_episode(self, traj: Trajectory) -> dict[str, Any]:
        """The method's reward update after the policy step (nothing for a fixed reward)."""
        return {}

    def summary(self) -> dict[str, Any]:
        """Counters reported beside the score (demonstrations, environment steps)."""
        return {
            "episodes": self.episode,
            "env_steps": self.env_steps,
            "demonstrator_env_steps": self.demonstrator_env_steps,
            "demonstrations": self.demonstrations_used,
            "stopped_early": self.stopped_early,
        }

    # -- line 17-18: the policy step --------------------------------------------------------
    def policy_step(self, traj: Trajectory, source: RewardSource | None = None) -> dict[str, float]:
        """Advantage actor-critic on one trajectory with the current reward.

        ``Â_t = Σ_{j≥t} γ^(j−t) r_j − V̂(s_t)`` (Section 3.3), then
        ``θ ← θ + ε₂ Σ_t ∇ log π_θ(a_t|s_t) Â_t`` (line 18). The rewards ``r_t`` are
        ``source``'s (:mod:`rpcl.rewards`), or the method's own :meth:`step_rewards`.
        """
        c = self.config
        source = self if source is None else source
        rewards = source.step_rewards(traj)
        obs = torch.as_tensor(traj.obs[:-1])
        T = traj.length
        tail = 0.0
        absorbed = self.absorbed_steps(traj)
        if absorbed:  # termination-free task: s_T is held to the time limit, earning its reward
            # ... where it is truncated like every episode: bootstrapped with the absorbed
            # state's exact value r/(1−γ), so the tail is r/(1−γ) in all; without the
            # bootstrap the horizon is fixed and the tail is the k steps' rewards alone.
            r = source.absorbing_reward(traj)
            bootstrap = c.bootstrap_truncation and c.gamma < 1
            tail = r / (1.0 - c.gamma) if bootstrap else r * geometric_sum(c.gamma, absorbed)
        elif traj.truncated and c.bootstrap_truncation:
            with torch.no_grad():
                tail = float(self.critic(torch.as_tensor(traj.obs[-1:]))[0])
        elif (traj.failed or traj.reached) and c.terminal == "absorbing" and T > 0:
            tail = float(rewards[-1]) * c.gamma / (1.0 - c.gamma) if c.gamma < 1 else 0.0
        returns = _discounted_cumsum(rewards.numpy().astype(np.float64), c.gamma, tail)
        returns_t = torch.as_tensor(returns, dtype=torch.float32)

        with torch.no_grad():
            values = self.critic(obs)
        if c.gae_lambda == 1.0:  # Monte-Carlo returns minus V̂ (Section 3.3)
            advantage, targets = returns_t - values, returns_t
        else:
            advantage = gae_advantages(rewards, values, tail, c.gamma, c.gae_lambda)
            targets = advantage + values  # the λ-returns
        if c.advantage_norm and T > 1:
            advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
        actions = self._action_tensor(traj.actions)
        old_log_prob = None
        if c.ppo_clip is not None and c.policy_epochs > 1:
            with torch.no_grad():
                old_log_prob = self.policy.distribution(obs).log_prob(actions)

        actor_losses, critic_losses = [], []
        for batch in self._minibatches(T, c.policy_epochs):
            dist = self.policy.distribution(obs[batch])
            log_prob = dist.log_prob(actions[batch])
            if old_log_prob is None:  # one pass: the plain policy gradient of line 18
                actor_loss = actor_objective(
                    log_prob, advantage[batch], dist.entropy(), c.entropy_coef, c.policy_loss
                )
            else:
                actor_loss = clipped_objective(
                    log_prob,
                    old_log_prob[batch],
                    advantage[batch],
                    dist.entropy(),
                    c.entropy_coef,
                    c.policy_loss,
                    c.ppo_clip,
                )
            check_finite("policy loss", actor_loss)
            self.policy_opt.zero_grad()
            actor_loss.backward()
            self.policy_opt.step()
            actor_losses.append(actor_loss.item())
        for batch in self._minibatches(T, c.critic_epochs):
            critic_loss = nn.functional.mse_loss(self.critic(obs[batch]), targets[batch])
            check_finite("critic loss", critic_loss)
            self.critic_opt.zero_grad()
            critic_loss.backward()
            self.critic_opt.step()
            critic_losses.append(critic_loss.item())
        check_finite_params("policy", self.policy, self.critic)
        self._sync_actor()
        return {
            "actor_loss": actor_losses[0],
            "critic_loss": critic_losses[0],
            "learned_return": float(returns[0]) if T else 0.0,
        }

    def _minibatches(self, T: int, epochs: int) -> list[slice | torch.Tensor]:
        """Index sets of the gradient steps of one policy step: ``epochs`` passes over the
        episode's ``T`` steps, each split into ``policy_minibatches`` random minibatches
        (torch's generator); one pass of one batch is the whole episode, in order."""
        m = min(self.config.policy_minibatches, max(T, 1))
        if m == 1:
            return [slice(None)] * epochs
        return [chunk for _ in range(epochs) for chunk in torch.tensor_split(torch.randperm(T), m)]

    def _action_tensor(self, actions: np.ndarray) -> torch.Tensor:
        if self.task.action_spec.discrete:
            return torch.as_tensor(actions, dtype=torch.long)
        return torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(actions), -1))

    # -- the policy-learner protocol (rpcl.policy_learner) ----------------------------------
    def learn_episode(self, rewards: RewardSource) -> tuple[Trajectory, dict[str, Any]]:
        """Lines 15-18: one sampled episode of π_θ from a fresh s₀, then one actor-critic
        step on ``rewards``."""
        traj = self._episode(self.actor)  # lines 15-16
        return traj, self.policy_step(traj, rewards)  # lines 17-18

    def freeze(self) -> NumpyActor:
        """Line 23: θ⁺ ← θ (a NumPy copy of the policy's weights)."""
        return NumpyActor(self.policy)

    def plus_rollouts(
        self, plus: NumpyActor, s0: np.ndarray, greedy: bool, record_states: bool = False
    ) -> list[Trajectory]:
        """Line 27: θ⁺ from each row of ``s0``: one row alone on the one-copy path (the
        sequential reward step), more rows, or recorded states, stepped together
        (:func:`run_episodes`)."""
        if len(s0) == 1 and not record_states:
            return [self._episode(plus, greedy=greedy, s0=s0[0])]
        return self._episodes(plus, greedy, s0, record_states)

    def close(self) -> None:
        """Nothing to release (the simulators are the process's)."""

    # -- the loop ---------------------------------------------------------------------------
    def train_episode(self) -> dict[str, Any]:
        """One iteration: lines 15-18 of Algorithm 1, then the method's reward update."""
        self.episode += 1
        traj = self._episode(self.actor)  # lines 15-16
        stats: dict[str, Any] = {"episode": self.episode, "length": traj.length}
        stats.update(self.policy_step(traj))  # lines 17-18
        stats["env_score"] = traj.score  # logged for the learning curve only
        stats.update(self.after_episode(traj))
        stats["demonstrations"] = self.demonstrations_used
        return stats

    def train_step(self) -> dict[str, Any]:
        """The loop's step (:class:`rpcl.loop.TrainingLoop`): one episode."""
        return self.train_episode()

    # -- checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "kind": type(self).__name__,
            "config": self.config.as_dict(),
            "task": self.task.task_id,
            "seed": self.seed,
            "policy": self.policy.state_dict(),
            "critic": self.critic.state_dict(),
            "policy_opt": self.policy_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "rng": self.rng.bit_generator.state,
            "s0_rng": self.s0_rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "episode": self.episode,
            "env_steps": self.env_steps,
            "demonstrator_env_steps": self.demonstrator_env_steps,
            "demonstrations_used": self.demonstrations_used,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.policy_opt.load_state_dict(state["policy_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.rng.bit_generator.state = state["rng"]
        self.s0_rng.bit_generator.state = state["s0_rng"]
        torch.set_rng_state(state["torch_rng"])
        self.episode = state["episode"]
        self.env_steps = state["env_steps"]
        self.demonstrator_env_steps = state.get("demonstrator_env_steps", 0)
        self.demonstrations_used = state["demonstrations_used"]
        self._sync_actor()


def actor_objective(
    log_prob: torch.Tensor,
    advantage: torch.Tensor,
    entropy: torch.Tensor,
    entropy_coef: float,
    policy_loss: str,
) -> torch.Tensor:
    """The actor's loss ``−reduce_t(log π(a_t|s_t) Â_t) − c_H · reduce_t(H[π(·|s_t)])``.

    ``policy_loss="mean"`` reduces over the steps by their mean, ``"sum"`` by line 18's
    ``Σ_t``; the entropy bonus is reduced the same way, so its weight relative to the
    policy-gradient term does not depend on the option.
    """
    reduce = torch.mean if policy_loss == "mean" else torch.sum
    return -reduce(log_prob * advantage) - entropy_coef * reduce(entropy)


def clipped_objective(
    log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantage: torch.Tensor,
    entropy: torch.Tensor,
    entropy_coef: float,
    policy_loss: str,
    clip: float,
) -> torch.Tensor:
    """PPO's clipped surrogate (Schulman et al. 2017, eq. 7) as a loss, with the entropy bonus.

    ``−reduce_t(min(r_t Â_t, clip(r_t, 1 − ε, 1 + ε) Â_t)) − c_H · reduce_t(H[π(·|s_t)])``
    with ``r_t = π_θ(a_t|s_t) / π_old(a_t|s_t)``, reduced as :func:`actor_objective`
    reduces. At ``θ = θ_old`` its gradient is :func:`actor_objective`'s: the clip only
    stops a step's reuse of one episode's data once the ratio has left ``[1 − ε, 1 + ε]``
    in the advantage's direction.

    Parameters
    ----------
    log_prob, old_log_prob
        ``log π(a_t|s_t)`` under the current policy (with gradient) and under the policy
        that collected the episode.
    advantage
        ``Â_t``.
    entropy
        ``H[π(·|s_t)]`` under the current policy.
    entropy_coef
        ``c_H``.
    policy_loss
        ``"mean"`` or ``"sum"`` over the steps.
    clip
        ε, the ratio's half-width.

    Returns
    -------
    torch.Tensor
        The scalar loss.
    """
    reduce = torch.mean if policy_loss == "mean" else torch.sum
    ratio = torch.exp(log_prob - old_log_prob)
    surrogate = torch.minimum(ratio * advantage, ratio.clamp(1 - clip, 1 + clip) * advantage)
    return -reduce(surrogate) - entropy_coef * reduce(entropy)


def gae_advantages(
    rewards: torch.Tensor, values: torch.Tensor, tail: float, gamma: float, lam: float
) -> torch.Tensor:
    """GAE(λ) (Schulman et al. 2016): ``Â_t = Σ_{j≥t} (γλ)^(j−t) δ_j`` with the TD errors
    ``δ_t = r_t + γ V̂(s_{t+1}) − V̂(s_t)``.

    Parameters
    ----------
    rewards
        ``r_0..r_{T−1}``.
    values
        ``V̂(s_0..s_{T−1})``.
    tail
        The value after the last transition, as the Monte-Carlo return's tail: ``V̂(s_T)``
        at a bootstrapped time limit, the absorbed value of a held terminal state, else 0.
    gamma, lam
        γ and λ; λ = 1 gives the Monte-Carlo return minus ``V̂(s_t)``, λ = 0 the one-step
        TD error.

    Returns
    -------
    torch.Tensor
        ``Â_0..Â_{T−1}`` (float32, no gradient).
    """
    r = rewards.detach().numpy().astype(np.float64)
    v = values.detach().numpy().astype(np.float64)
    following = np.append(v[1:], tail)
    delta = r + gamma * following - v
    return torch.as_tensor(_discounted_cumsum(delta, gamma * lam, 0.0), dtype=torch.float32)


def make_optimizer(kind: str, module: nn.Module, lr: float, weight_decay: float = 0.0):
    if kind == "adam":
        return torch.optim.Adam(module.parameters(), lr=lr, weight_decay=weight_decay)
    return torch.optim.SGD(module.parameters(), lr=lr, weight_decay=weight_decay)


def _discounted_cumsum(rewards: np.ndarray, gamma: float, tail: float) -> np.ndarray:
    """``R_t = Σ_{j≥t} γ^(j−t) r_j + γ^(T−t) tail`` for every t."""
    T = len(rewards)
    out = lfilter([1.0], [1.0, -gamma], rewards[::-1])[::-1]
    return out + tail * gamma ** (T - np.arange(T))


def check_finite(what: str, *values: torch.Tensor) -> None:
    for v in values:
        if not torch.isfinite(v).all():
            raise NonFiniteError(f"{what} is not finite ({float(v)})")


def check_finite_params(what: str, *modules: nn.Module) -> None:
    for m in modules:
        for name, p in m.named_parameters():
            if not torch.isfinite(p).all():
                raise NonFiniteError(f"{what} parameter {name} is not finite")
