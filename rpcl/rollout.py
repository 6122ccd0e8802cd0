"""Roll-outs: one episode of a policy on one copy of a task, or a batch of them together.

:class:`Trajectory` is what every learner, demonstrator source and inventory holds;
:func:`run_episode` is the training hot path (one copy, the task's one-copy step), and
:func:`run_episodes` the same for a batch of copies stepped together (a reward step's K
roll-outs, Algorithm 1 line 24). :mod:`rpcl.fast` runs :func:`run_episode`'s sampled
episodes compiled, with the same numbers. :func:`run_batch` is the one batched episode loop,
of :func:`run_episodes` and of the evaluation (:func:`rpcl.evaluation.rollout`).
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
    score += float(task.terminal_score(sim.get_state(), np.array([reached]))[0])
    return Trajectory(
        obs=np.asarray(obs, dtype=np.float32),
        actions=np.asarray(actions),
        env_rewards=np.asarray(rewards, dtype=np.float32),
        failed=failed,
        reached=reached,
        truncated=truncated,
        score=score,
    )


@dataclass
class EpisodeBatch:
    """``B`` episodes stepped together by :func:`run_batch` (arrays indexed like the rows).

    The per-step arrays hold the horizon actually run, ``T = max(lengths)``; row ``i``'s
    episode is its first ``lengths[i]`` steps (:meth:`cut`), the rest repeats its frozen end.
    """

    score: np.ndarray  # (B,) evaluation score: the steps' scores plus Task.terminal_score
    lengths: np.ndarray  # (B,) control steps of each episode
    failed: np.ndarray  # (B,) ended in failure
    reached: np.ndarray  # (B,) ended at its goal (and not in failure on that step)
    truncated: np.ndarray  # (B,) still running when the horizon ran out
    final_states: np.ndarray  # (B, state_dim) the state each episode ended in
    states: np.ndarray | None = None  # (B, T+1, state_dim) s_0..s_T, when kept
    observations: np.ndarray | None = None  # (B, T+1, obs_dim) observations of s_0..s_T
    actions: np.ndarray | None = None  # (B, T, ...) a_0..a_{T-1}
    rewards: np.ndarray | None = None  # (B, T) environment rewards r_0..r_{T-1}

    def cut(self, steps: np.ndarray, extra: int = 0) -> list[np.ndarray]:
        """Row ``i`` of a per-step array cut to its episode: ``lengths[i] + extra`` entries
        (``extra = 1`` for states and observations, which include ``s_T``), each a copy (a
        kept episode does not hold the whole batch's array)."""
        return [steps[i, : n + extra].copy() for i, n in enumerate(self.lengths)]


KEPT = ("states", "observations", "actions", "rewards")  # what run_batch can keep per step


def run_batch(
    task: Task,
    sim: Any,
    act: Callable[[np.ndarray, np.ndarray], np.ndarray],
    *,
    horizon: int | None = None,
    keep: tuple[str, ...] = (),
    on_step: Callable[[int, int], None] | None = None,
) -> EpisodeBatch:
    """Run ``B`` episodes together, one per copy of ``sim``, from the states it holds.

    The one batched episode loop (of :func:`run_episodes` and
    :func:`rpcl.evaluation.rollout`). Every control step calls ``act`` once on the whole
    batch; a copy whose episode has ended (failure or goal) is then fed
    :meth:`Task.null_action` and held at its final state while the others go on. An
    episode's score is the sum of its steps' scores plus :meth:`Task.terminal_score` of the
    state it ended in.

    Parameters
    ----------
    task
        The task (with its action variant).
    sim
        A simulator of ``B`` copies, set to the initial states.
    act
        ``act(observations (B, obs_dim), states (B, state_dim)) -> actions``; must return
        valid actions (wrap it in :meth:`Task.check_action` where they may not be).
    horizon
        Control steps at most (default ``task.time_limit``).
    keep
        Which per-step arrays to keep (of :data:`KEPT`).
    on_step
        Called after every control step as ``on_step(steps, ended)``: the steps taken so far
        and the episodes ended (e.g. :class:`rpcl.progress.Progress`).
    """
    if unknown := set(keep) - set(KEPT):
        raise ValueError(f"run_batch keeps {KEPT}, not {sorted(unknown)}")
    step, observe = task.step, task.observe
    horizon = task.time_limit if horizon is None else horizon
    state = sim.get_state()
    B = len(state)
    obs = observe(state)
    states = [state] if "states" in keep else None
    observations = [obs] if "observations" in keep else None
    actions: list[np.ndarray] | None = [] if "actions" in keep else None
    rewards: list[np.ndarray] | None = [] if "rewards" in keep else None
    alive = np.ones(B, dtype=bool)
    failed, reached = np.zeros(B, dtype=bool), np.zeros(B, dtype=bool)
    lengths, score = np.zeros(B, dtype=np.int64), np.zeros(B)
    null = task.null_action(B)
    for t in range(horizon):
        a = act(obs, state)
        everyone = alive.all()
        if not everyone:
            a = np.where(alive.reshape(-1, *[1] * (a.ndim - 1)), a, null)
        frozen = state
        result = step(sim, a)
        state = sim.get_state()
        if not everyone:
            state[~alive] = frozen[~alive]
            sim.set_state(state, rows=~alive)
        obs = observe(state)
        if states is not None:
            states.append(state)
        if observations is not None:
            observations.append(obs)
        if actions is not None:
            actions.append(a)
        if rewards is not None:
            rewards.append(result.reward)
        score[alive] += result.score[alive]
        lengths[alive] += 1
        ended = alive & (result.failed | result.reached)
        failed |= ended & result.failed
        reached |= ended & ~result.failed
        alive &= ~ended
        if on_step is not None:
            on_step(t + 1, B - int(alive.sum()))
        if not alive.any():
            break
    score += task.terminal_score(state, reached)

    def stacked(steps: list[np.ndarray] | None) -> np.ndarray | None:
        if steps is None:
            return None
        return np.stack(steps, axis=1) if steps else np.zeros((B, 0))

    return EpisodeBatch(
        score=score,
        lengths=lengths,
        failed=failed,
        reached=reached,
        truncated=alive,
        final_states=state,
        states=stacked(states),
        observations=stacked(observations),
        actions=stacked(actions),
        rewards=stacked(rewards),
    )


def run_episodes(
    task: Task,
    sim: Any,
    act: Callable[[np.ndarray], np.ndarray],
    s0: np.ndarray,
    record_states: bool = False,
) -> list[Trajectory]:
    """Roll out ``act`` from every row of ``s0`` together, one episode per copy of ``sim``.

    The batched form of :func:`run_episode` (through :func:`run_batch`): ``sim`` holds
    ``B = len(s0)`` copies, ``act`` maps a batch of observation rows ``(B, obs_dim)`` to a
    batch of actions, and each episode's :class:`Trajectory` has the fields and flags
    :func:`run_episode` gives it from the same initial state.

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
    keep = ("observations", "actions", "rewards") + (("states",) if record_states else ())
    batch = run_batch(task, sim, lambda obs, state: act(obs), keep=keep)
    obs = batch.cut(batch.observations.astype(np.float32), extra=1)
    rewards = batch.cut(batch.rewards.astype(np.float32))
    states = batch.cut(batch.states, extra=1) if record_states else [None] * B
    return [
        Trajectory(
            obs=o,
            actions=a,
            env_rewards=r,
            failed=bool(batch.failed[i]),
            reached=bool(batch.reached[i]),
            truncated=bool(batch.truncated[i]),
            score=float(batch.score[i]),
            states=states[i],
        )
        for i, (o, a, r) in enumerate(zip(obs, batch.cut(batch.actions), rewards, strict=True))
    ]
