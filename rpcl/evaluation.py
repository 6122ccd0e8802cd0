"""The one evaluation path every method goes through.

:func:`rollout` runs a batched policy from a batch of initial states, all episodes stepped
together (one simulator holding every copy, the policy called once per control step on the
whole batch). :func:`evaluate` does it on a task's fixed evaluation set, so that every
method — demonstrator, learned checkpoint, baseline — sees the same states in the same
order and results are *paired* by index.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from robots import EVALUATION_SIZE, Task, states_hash
from rpcl.files import write_atomic
from rpcl.rollout import run_batch


class Policy(Protocol):
    """A batched policy. Learned policies ignore ``state``; model-based ones may read it."""

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None: ...

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray: ...


@dataclass
class EvaluationResult:
    """Per-initial-state record of a batch of episodes (arrays indexed like the states)."""

    task: str
    policy: str
    initial_states: str  # hash of the initial-state set
    scores: np.ndarray
    lengths: np.ndarray
    success: np.ndarray
    failed: np.ndarray
    final_states: np.ndarray
    higher_is_better: bool
    wall_time: float
    trajectories: list[np.ndarray] | None = None  # states s_0..s_T per episode
    actions: list[np.ndarray] | None = None  # a_0..a_{T-1} per episode
    rewards: list[np.ndarray] | None = None  # environment rewards r_0..r_{T-1} per episode
    reached: np.ndarray | None = None  # the episode ended at its goal
    truncated: np.ndarray | None = None  # still running when the horizon ran out
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_episodes(self) -> int:
        return len(self.scores)

    def summary(self) -> dict[str, Any]:
        """The JSON record of ``--json`` (docs/protocol.md) without per-step trajectories."""
        return {
            "robot": self.task,
            "policy": self.policy,
            "n_episodes": self.n_episodes,
            "initial_states": self.initial_states,
            "score_mean": float(np.mean(self.scores)),
            "score_std": float(np.std(self.scores)),
            "score_median": float(np.median(self.scores)),
            "success_rate": float(np.mean(self.success)),
            "higher_is_better": self.higher_is_better,
            "scores": [float(s) for s in self.scores],
            "lengths": [int(n) for n in self.lengths],
            "success": [bool(s) for s in self.success],
            "final_states": np.asarray(self.final_states).tolist(),
            "wall_time_s": self.wall_time,
            "env_steps": int(np.sum(self.lengths)),
            **self.extra,
        }

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`summary` atomically (:func:`rpcl.files.write_atomic`)."""
        write_atomic(path, json.dumps(self.summary(), indent=1))


def rollout(
    task: Task,
    policy: Policy,
    initial_states: np.ndarray,
    *,
    policy_name: str = "policy",
    record: bool = False,
    record_actions: bool = False,
    max_steps: int | None = None,
    on_step: Callable[[int, int], None] | None = None,
) -> EvaluationResult:
    """Run ``policy`` from each of ``initial_states`` until each episode ends.

    Parameters
    ----------
    task
        The task (with its action variant).
    policy
        Batched policy; called on all rows every step, its actions checked
        (:meth:`Task.check_action`); rows whose episode ended are frozen and their actions
        ignored (:func:`rpcl.rollout.run_batch`, the one batched episode loop).
    initial_states
        Shape ``(B, task.state_dim)``.
    record, record_actions
        Keep each episode's state sequence and environment rewards (and action sequence).
    max_steps
        Override of ``task.time_limit``.
    on_step
        Called after every control step as ``on_step(steps, ended)``: the steps taken so far
        (of at most the horizon) and the episodes ended (e.g. :class:`rpcl.progress.Progress`).
    """
    states = task.check_states(initial_states)
    B = len(states)
    start = time.perf_counter()
    sim = task.make_simulator(B)
    sim.set_state(states)
    state = sim.get_state()
    policy.reset(task.observe(state), state)
    keep = (("states", "rewards") if record else ()) + (("actions",) if record_actions else ())
    batch = run_batch(
        task,
        sim,
        lambda obs, state: task.check_action(policy.act(obs, state), B),
        horizon=max_steps,
        keep=keep,
        on_step=on_step,
    )
    survived = ~batch.failed if task.survival else np.zeros(B, dtype=bool)
    return EvaluationResult(
        task=task.task_id,
        policy=policy_name,
        initial_states=states_hash(task.name, states),
        scores=batch.score,
        lengths=batch.lengths,
        success=batch.reached | survived,
        failed=batch.failed,
        final_states=batch.final_states,
        higher_is_better=task.higher_is_better,
        wall_time=time.perf_counter() - start,
        trajectories=batch.cut(batch.states, extra=1) if record else None,
        actions=batch.cut(batch.actions) if record_actions else None,
        rewards=batch.cut(batch.rewards) if record else None,
        reached=batch.reached,
        truncated=batch.truncated,
    )


def evaluate(
    task: Task,
    policy: Policy,
    n_episodes: int = EVALUATION_SIZE,
    *,
    policy_name: str = "policy",
    record: bool = False,
    on_step: Callable[[int, int], None] | None = None,
) -> EvaluationResult:
    """Evaluate ``policy`` on the first ``n_episodes`` states of the task's fixed set
    (``on_step``: see :func:`rollout`)."""
    return rollout(
        task,
        policy,
        task.evaluation_states(n_episodes),
        policy_name=policy_name,
        record=record,
        on_step=on_step,
    )
