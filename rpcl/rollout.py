"""Roll-outs: one episode of a policy on one copy of a task, or a batch of them together.

:class:`Trajectory` is what every learner, demonstrator source and inventory holds;
:func:`run_episode` is the training hot path (one copy, the task's one-copy step), and
:func:`run_episodes` the same for a batch of copies stepped together (a reward step's K
roll-outs, Algorithm 1 line 24). :mod:`rpcl.fast` runs :func:`run_episode`'s sampled
episodes compiled, with the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from robots import Task


@dataclass
class Trajectory:
    """One episode: observations of ``s_0..s_T`` and the actions ``a_0..a_{T-1}``."""

    obs: np.ndarray  # (T+1, obs_dim)
    actions: np.ndarray  # (T,) ints or (T, dim) floats
    env_rewards: np.ndarray | None = None  # (T,) — for AC-with-env-reward and logs only
    failed: bool = False
    reached: bool = False
    truncated: bool = False
    score: float = 0.0  # the evaluation score — logged, never used to learn or stop
    states: np.ndarray | None = None  # (T+1, state_dim) full states, where recorded

    @property
    def length(self) -> int:
        return len(self.obs) - 1


class DemonstrationSource(Protocol):
    """Gives the demonstration ``τ*_{s0}`` for an initial state (Algorithm 1, line 28)."""

    def demonstrate(self, s0: np.ndarray) -> Trajectory: ...


def demonstrate_all(source: DemonstrationSource, s0: np.ndarray) -> list[Trajectory]:
    """``τ*`` for every row of ``s0``: one batch where the source has ``demonstrate_batch``.

    A source may add ``demonstrate_batch(s0: (B, state_dim)) -> list[Trajectory]`` to run
    its demonstrator on all initial states at once (:class:`rpcl.sources.OnlineDemonstrations`
    does); any other source is asked once per state, in order.
    """
    batch = getattr(source, "demonstrate_batch", None)
    if batch is not None:
        return list(batch(s0))
    return [source.demonstrate(row) for row in s0]


def run_episode(
    task: Task,
    sim: Any,
    act: Callable[[np.ndarray], np.ndarray],
    s0: np.ndarray,
) -> Trajectory:
    """Roll out ``act`` (observation row -> action row) from full state ``s0`` (B = 1).

    ``act`` must return valid actions (the learner's actors clip to the bounds), so the
    per-step validation of :meth:`Task.check_action` is skipped on this hot path, which
    steps and observes through the task's one-copy methods (:meth:`Task.step_one`,
    :meth:`Task.observe_one`: Python scalars, no per-step :class:`StepResult`).
    """
    sim.set_state(s0.reshape(1, -1))
    step, observe, limit = task.step_one, task.observe_one, task.time_limit
    o = observe(sim)  # (1, obs_dim): the policy's input, and row 0 is stored
    obs = [o[0]]
    actions, rewards = [], []
    failed = reached = truncated = False
    score = 0.0
    for t in range(limit):
        a = act(o)
        reward, gained, failed, reached = step(sim, a)
        o = observe(sim)
        obs.append(o[0])
        actions.append(a[0])
        rewards.append(reward)
        score += gained
        if failed or reached:
            reached = not failed
            break
        truncated = t == limit - 1
    score += float(task.terminal_score(sim.get_state(), np.array([not failed]))[0])
    return Trajectory(
        obs=np.asarray(obs, dtype=np.float32),
        actions=np.asarray(actions),
        env_rewards=np.asarray(rewards, dtype=np.float32),
        failed=failed,
        reached=reached,
        truncated=truncated,
        score=score,
    )


def run_episodes(
    task: Task,
    sim: Any,
    act: Callable[[np.ndarray], np.ndarray],
    s0: np.ndarray,
    record_states: bool = False,
) -> list[Trajectory]:
    """Roll out ``act`` from every row of ``s0`` together, one episode per copy of ``sim``.

    The batched form of :func:`run_episode`: ``sim`` holds ``B = len(s0)`` copies, ``act``
    maps a batch of observation rows ``(B, obs_dim)`` to a batch of actions, and each
    episode's :class:`Trajectory` has the fields and flags :func:`run_episode` gives it from
    the same initial state. A copy whose episode has ended is held at its final state (as
    :func:`rpcl.evaluation.rollout` does) while the others go on; its actions are ignored.

    Parameters
    ----------
    task
        The task (with its action variant).
    sim
        A simulator of ``len(s0)`` copies (``task.make_simulator(len(s0))``).
    act
        Batched actor; must return valid actions (as for :func:`run_episode`).
    s0
        Full initial states, shape ``(B, state_dim)``.
    record_states
        Also keep each episode's full states ``s_0..s_T`` (:attr:`Trajectory.states`), for
        a start from a state the learner visited (``RPCLConfig.demo_starts``).

    Returns
    -------
    list of Trajectory
        One per row of ``s0``, in order.
    """
    B = len(s0)
    sim.set_state(np.asarray(s0, dtype=np.float64).reshape(B, -1))
    step, observe, limit = task.step, task.observe, task.time_limit
    state = sim.get_state()
    o = observe(state)
    obs, actions, rewards = [o], [], []
    states = [state.copy()] if record_states else None
    alive = np.ones(B, dtype=bool)
    failed, reached = np.zeros(B, dtype=bool), np.zeros(B, dtype=bool)
    lengths, score = np.zeros(B, dtype=np.int64), np.zeros(B)
    null = task.null_action(B)
    for _ in range(limit):
        a = act(o)
        everyone = alive.all()
        if not everyone:
            a = np.where(alive.reshape(-1, *[1] * (a.ndim - 1)), a, null)
        frozen = state
        result = step(sim, a)
        state = sim.get_state()
        if not everyone:
            state[~alive] = frozen[~alive]
            sim.set_state(state, rows=~alive)
        o = observe(state)
        obs.append(o)
        if states is not None:
            states.append(state.copy())
        actions.append(a)
        rewards.append(result.reward)
        score[alive] += result.score[alive]
        lengths[alive] += 1
        ended = alive & (result.failed | result.reached)
        failed |= ended & result.failed
        reached |= ended & ~result.failed
        alive &= ~ended
        if not alive.any():
            break
    # As run_episode: the terminal score of the state each episode ended in, where the
    # episode did not fail.
    score += task.terminal_score(state, ~failed)
    obs_all = np.stack(obs, axis=1).astype(np.float32)  # (B, T+1, obs_dim)
    act_all = np.stack(actions, axis=1)  # (B, T, ...)
    rew_all = np.stack(rewards, axis=1).astype(np.float32)
    states_all = np.stack(states, axis=1) if states is not None else None  # (B, T+1, dim)
    return [
        Trajectory(
            obs=obs_all[i, : lengths[i] + 1],
            actions=act_all[i, : lengths[i]],
            env_rewards=rew_all[i, : lengths[i]],
            failed=bool(failed[i]),
            reached=bool(reached[i]),
            truncated=bool(alive[i]),  # still running at the time limit
            score=float(score[i]),
            states=None if states_all is None else states_all[i, : lengths[i] + 1],
        )
        for i in range(B)
    ]
