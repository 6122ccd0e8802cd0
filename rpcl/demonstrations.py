"""Recorded demonstrations: a demonstrator's trajectories in one ``.npz`` file with metadata.

A demonstrator reaches the learner only as recorded demonstrations or as a callable policy
(design.md), so this module takes *any* batched policy plus its name and parameters; it
never imports ``controllers/``. Recording goes through :func:`rpcl.evaluation.rollout`, the
same code path as evaluation.

File layout (``numpy.savez_compressed``, no pickles):

``initial_states``
    ``(N, state_dim)``, the recorded episodes' first states.
``states`` / ``state_offsets``
    Every episode's states ``s_0 .. s_T`` concatenated; episode ``i`` is
    ``states[state_offsets[i]:state_offsets[i + 1]]``.
``actions`` / ``action_offsets``
    The same for ``a_0 .. a_{T-1}`` (absent when actions were not recorded).
``terminated``
    ``(N,)``, whether the episode ended by failure or goal (``False``: truncated at the
    time limit). The environment's score and reward are *not* stored: the learner never
    sees them.
``metadata``
    A JSON string: robot, task, demonstrator name and parameters, the hash of the initial
    states, the package, NumPy and MuJoCo versions.

:func:`load_demonstrations` checks that metadata against what the caller expects and
refuses a mismatch with a :class:`robots.RobotError` naming the field.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from robots import EVALUATION_SIZE, RobotError, Task, split_task_id, states_hash
from rpcl.evaluation import Policy, rollout

FORMAT_VERSION = 1

__all__ = [
    "FORMAT_VERSION",
    "DemonstrationSet",
    "load_demonstrations",
    "overlaps_evaluation_set",
    "record_demonstrations",
    "training_initial_states",
]


def _package_version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def _normalise(params: dict[str, Any] | None) -> dict[str, Any]:
    """``params`` as it reads back from JSON (tuples become lists, NumPy scalars floats)."""
    return json.loads(json.dumps(params or {}, default=_json_default, sort_keys=True))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"demonstrator parameter of type {type(obj).__name__} is not JSON-able")


def _params_equal(a: Any, b: Any, rtol: float = 1e-9) -> bool:
    """Equality of JSON-normalised parameters; floats to ``rtol`` (a gain recomputed with
    another BLAS may differ in the last bits)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_params_equal(a[k], b[k], rtol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return False
        return all(_params_equal(x, y, rtol) for x, y in zip(a, b, strict=True))
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300)
    return a == b


def training_initial_states(task: Task, n: int, seed: int) -> np.ndarray:
    """``n`` initial states drawn from ``task.training_rng(seed)`` (never the evaluation set).

    Parameters
    ----------
    task
        The task whose initial-state distribution is sampled.
    n
        Number of states (at least 1).
    seed
        Seed of the training stream.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, task.state_dim)``.
    """
    if n < 1:
        raise RobotError(f"need at least one demonstration episode, got {n}")
    return task.check_states(task.sample_initial_states(task.training_rng(seed), n))


def overlaps_evaluation_set(task: Task, states: np.ndarray) -> bool:
    """Whether any of ``states`` is (to 1e-12) one of the task's evaluation initial states."""
    evaluation = np.round(task.evaluation_states(EVALUATION_SIZE), 12)
    rows = {r.tobytes() for r in evaluation}
    return any(r.tobytes() in rows for r in np.round(task.check_states(states), 12))


@dataclass
class DemonstrationSet:
    """Demonstration episodes of one demonstrator on one task.

    Attributes
    ----------
    task
        Task id (``"cartpole"``, ``"cartpole-continuous"``).
    robot
        Robot name (``Task.name``).
    demonstrator
        The demonstrator's name.
    params
        Its parameters (``Demonstrator.params()``), JSON-normalised.
    initial_states
        ``(N, state_dim)``.
    trajectories
        ``N`` arrays of shape ``(T_i + 1, state_dim)``: states ``s_0 .. s_T``.
    actions
        ``N`` arrays of shape ``(T_i, ...)``, or ``None`` when not recorded.
    terminated
        ``(N,)`` booleans: the episode ended by failure or goal rather than the time limit.
    metadata
        Everything else recorded with the set (versions, hash, seed, state names).
    """

    task: str
    robot: str
    demonstrator: str
    params: dict[str, Any]
    initial_states: np.ndarray
    trajectories: list[np.ndarray]
    actions: list[np.ndarray] | None = None
    terminated: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.initial_states = np.asarray(self.initial_states, dtype=np.float64)
        n = len(self.trajectories)
        if self.initial_states.ndim != 2 or len(self.initial_states) != n:
            raise RobotError(
                f"demonstrations: {n} trajectories but initial states of shape "
                f"{self.initial_states.shape}"
            )
        for i, traj in enumerate(self.trajectories):
            if traj.ndim != 2 or traj.shape[1] != self.initial_states.shape[1]:
                raise RobotError(f"demonstrations: trajectory {i} has shape {traj.shape}")
            # Not bit-equal: a simulator may hold its state in float32 (MountainCarContinuous).
            if not np.allclose(traj[0], self.initial_states[i], rtol=1e-6, atol=1e-7):
                raise RobotError(f"demonstrations: trajectory {i} does not start at its s0")
        if self.actions is not None:
            if len(self.actions) != n:
                raise RobotError(f"demonstrations: {len(self.actions)} action sequences for {n}")
            for i, (traj, act) in enumerate(zip(self.trajectories, self.actions, strict=True)):
                if len(act) != len(traj) - 1:
                    raise RobotError(
                        f"demonstrations: episode {i} has {len(traj)} states but "
                        f"{len(act)} actions (expected {len(traj) - 1})"
                    )
        if self.terminated is None:
            self.terminated = np.zeros(n, dtype=bool)
        self.terminated = np.asarray(self.terminated, dtype=bool).reshape(n)
        self.params = _normalise(self.params)

    def __len__(self) -> int:
        return len(self.trajectories)

    @property
    def lengths(self) -> np.ndarray:
        """Number of control steps of each episode, shape ``(N,)``."""
        return np.array([len(t) - 1 for t in self.trajectories], dtype=np.int64)

    @property
    def initial_states_hash(self) -> str:
        """:func:`robots.states_hash` of the initial states."""
        return states_hash(self.robot, self.initial_states)

    def nearest(self, s0: np.ndarray) -> int | np.ndarray:
        """Index of the recorded initial state nearest (Euclidean) to ``s0``.

        For demonstrators that cannot be re-run from an arbitrary state: the learner uses
        the demonstration whose start is closest.

        Parameters
        ----------
        s0
            One state ``(state_dim,)`` or a batch ``(B, state_dim)``.

        Returns
        -------
        int or numpy.ndarray
            An index for one state, an integer array ``(B,)`` for a batch.
        """
        arr = np.asarray(s0, dtype=np.float64)
        single = arr.ndim == 1
        arr = np.atleast_2d(arr)
        if arr.ndim != 2 or arr.shape[1] != self.initial_states.shape[1]:
            raise RobotError(
                f"nearest: a state has {self.initial_states.shape[1]} components, "
                f"got shape {np.shape(s0)}"
            )
        d2 = ((arr[:, None, :] - self.initial_states[None, :, :]) ** 2).sum(axis=2)
        idx = np.argmin(d2, axis=1)
        return int(idx[0]) if single else idx

    def observations(self, task: Task) -> list[np.ndarray]:
        """Each trajectory as the policy's observations ``task.observe(s_t)``."""
        return [task.observe(traj) for traj in self.trajectories]

    # -- files --------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the set to ``path`` (``.npz``) atomically; return the path written."""
        path = Path(path)
        if not path.parent.is_dir():
            raise RobotError(f"cannot write demonstrations: directory {path.parent} missing")
        offsets = np.cumsum([0] + [len(t) for t in self.trajectories]).astype(np.int64)
        arrays: dict[str, np.ndarray] = {
            "initial_states": self.initial_states,
            "states": np.concatenate(self.trajectories, axis=0),
            "state_offsets": offsets,
            "terminated": self.terminated,
        }
        if self.actions is not None:
            arrays["actions"] = np.concatenate(self.actions, axis=0)
            arrays["action_offsets"] = np.cumsum([0] + [len(a) for a in self.actions]).astype(
                np.int64
            )
        meta = {
            **self.metadata,
            "format_version": FORMAT_VERSION,
            "robot": self.robot,
            "task": self.task,
            "demonstrator": self.demonstrator,
            "params": self.params,
            "initial_states": self.initial_states_hash,
            "n_episodes": len(self),
            "has_actions": self.actions is not None,
        }
        arrays["metadata"] = np.array(json.dumps(meta, default=_json_default, sort_keys=True))
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> DemonstrationSet:
        """Read a set written by :meth:`save` (no metadata checks: see
        :func:`load_demonstrations`)."""
        path = Path(path)
        if not path.is_file():
            raise RobotError(f"demonstration file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except Exception as exc:
            raise RobotError(f"{path} is not a demonstration file: {exc}") from exc
        missing = {"initial_states", "states", "state_offsets", "metadata"} - set(data)
        if missing:
            raise RobotError(f"{path} is not a demonstration file (lacks {sorted(missing)})")
        meta = json.loads(str(data["metadata"]))
        if meta.get("format_version") != FORMAT_VERSION:
            raise RobotError(
                f"{path}: demonstration format_version {meta.get('format_version')!r}, "
                f"this package reads {FORMAT_VERSION}"
            )
        so = data["state_offsets"]
        trajectories = [data["states"][so[i] : so[i + 1]] for i in range(len(so) - 1)]
        actions = None
        if "actions" in data:
            ao = data["action_offsets"]
            actions = [data["actions"][ao[i] : ao[i + 1]] for i in range(len(ao) - 1)]
        core = {"robot", "task", "demonstrator", "params"}
        return cls(
            task=meta["task"],
            robot=meta["robot"],
            demonstrator=meta["demonstrator"],
            params=meta["params"],
            initial_states=data["initial_states"],
            trajectories=trajectories,
            actions=actions,
            terminated=data.get("terminated"),
            metadata={k: v for k, v in meta.items() if k not in core},
        )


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
        # Ended by failure or goal; a goal reached on the very last step counts too.
        terminated=result.failed
        | (result.lengths < task.time_limit)
        | (result.success & (not task.survival)),
        metadata=metadata,
    )


def load_demonstrations(
    path: str | Path,
    *,
    task: Task | str | None = None,
    demonstrator: str | None = None,
    params: dict[str, Any] | None = None,
    initial_states: str | None = None,
) -> DemonstrationSet:
    """Load a demonstration file and check it is the one the caller expects.

    Parameters
    ----------
    path
        A file written by :meth:`DemonstrationSet.save`.
    task
        Expected task (a :class:`robots.Task` or a task id): robot, variant and state size
        must match.
    demonstrator
        Expected demonstrator name.
    params
        Expected demonstrator parameters (compared after JSON normalisation).
    initial_states
        Expected hash of the initial states (:func:`robots.states_hash`).

    Returns
    -------
    DemonstrationSet

    Raises
    ------
    robots.RobotError
        The file is missing or malformed, or a field differs; the message names the field.
    """
    demos = DemonstrationSet.load(path)

    def mismatch(field_name: str, found: Any, expected: Any) -> RobotError:
        return RobotError(
            f"{path}: demonstration {field_name} mismatch: the file holds {found!r}, "
            f"expected {expected!r}"
        )

    if task is not None:
        if isinstance(task, str):
            task_id, robot = task, split_task_id(task)[0]
        else:
            task_id, robot = task.task_id, task.name
        if demos.robot != robot:
            raise mismatch("robot", demos.robot, robot)
        if demos.task != task_id:
            raise mismatch("task", demos.task, task_id)
        if not isinstance(task, str) and demos.initial_states.shape[1] != task.state_dim:
            raise mismatch("state_dim", demos.initial_states.shape[1], task.state_dim)
    if demonstrator is not None and demos.demonstrator != demonstrator:
        raise mismatch("demonstrator", demos.demonstrator, demonstrator)
    if params is not None and not _params_equal(demos.params, _normalise(params)):
        raise mismatch("params", demos.params, _normalise(params))
    if initial_states is not None and demos.initial_states_hash != initial_states:
        raise mismatch("initial_states", demos.initial_states_hash, initial_states)
    if demos.metadata.get("initial_states") not in (None, demos.initial_states_hash):
        raise RobotError(f"{path}: initial states do not match their recorded hash (corrupt)")
    return demos
