"""Recording demonstrations: a demonstrator's trajectories from training initial states.

A demonstrator reaches the learner only as recorded demonstrations or as a callable policy
(docs/architecture.md), so this module takes *any* batched policy plus its name and
parameters; it never imports ``controllers/``. Recording goes through
:func:`rpcl.evaluation.rollout`, the same code path as evaluation; the file it is saved to
is :mod:`rpcl.demonstration_files`'s.
"""

from __future__ import annotations

import platform
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np

from robots import RobotError, Task
from rpcl.config import SIZE_MAXIMA
from rpcl.demonstration_files import DemonstrationSet, overlaps_evaluation_set
from rpcl.evaluation import Policy, rollout


def _package_version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def training_initial_states(task: Task, n: int, seed: int) -> np.ndarray:
    """``n`` initial states drawn from ``task.training_rng(seed)`` (never the evaluation set).

    Parameters
    ----------
    task
        The task whose initial-state distribution is sampled.
    n
        Number of states, in ``[1, SIZE_MAXIMA["demo_episodes"]]`` (``rpcl.config``).
    seed
        Seed of the training stream.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, task.state_dim)``.
    """
    top = SIZE_MAXIMA["demo_episodes"]
    if not 1 <= n <= top:
        raise RobotError(f"demonstration episodes must be in [1, {top}], got {n}")
    return task.check_states(task.sample_initial_states(task.training_rng(seed), n))


def record_demonstrations(
    task: Task,
    policy: Policy,
    initial_states: np.ndarray,
    *,
    name: str,
    params: dict[str, Any] | None = None,
    record_actions: bool = True,
    seed: int | None = None,
    allow_evaluation_states: bool = False,
) -> DemonstrationSet:
    """Run ``policy`` from each initial state and keep the trajectories.

    Parameters
    ----------
    task
        The task (with its action variant).
    policy
        Any batched policy (a demonstrator, a learned policy).
    initial_states
        ``(N, state_dim)``; draw them with :func:`training_initial_states`.
    name
        The demonstrator's name, stored and checked on load.
    params
        The parameters that define it (``Demonstrator.params()``), stored and checked.
    record_actions
        Also keep the actions (states are always kept).
    seed
        The training seed the states were drawn with, stored for provenance.
    allow_evaluation_states
        Demonstrations from the fixed evaluation set would leak it into training; refused
        unless this is set.

    Returns
    -------
    DemonstrationSet
    """
    states = task.check_states(initial_states)
    if not allow_evaluation_states and overlaps_evaluation_set(task, states):
        raise RobotError(
            f"{task.task_id}: demonstration initial states include states of the fixed "
            "evaluation set; draw them with task.training_rng(seed)"
        )
    result = rollout(
        task, policy, states, policy_name=name, record=True, record_actions=record_actions
    )
    assert result.trajectories is not None
    metadata: dict[str, Any] = {
        "rpcl_bench_version": _package_version("rpcl-bench"),
        "numpy_version": np.__version__,
        "mujoco_version": _package_version("mujoco"),
        "python_version": platform.python_version(),
        "state_names": list(task.state_names),
        "observation_names": list(task.observation_names),
        "control_period_s": float(task.control_period),
        "time_limit": int(task.time_limit),
        "seed": seed,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    return DemonstrationSet(
        task=task.task_id,
        robot=task.name,
        demonstrator=name,
        params=params or {},
        initial_states=states,
        trajectories=result.trajectories,
        actions=result.actions,
        # Ended by failure or goal (a goal reached on the very last step too), not by the
        # time limit.
        terminated=~result.truncated,
        metadata=metadata,
    )
