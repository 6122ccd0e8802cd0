"""The demonstration file: a demonstrator's trajectories in one ``.npz`` file with metadata.

:class:`DemonstrationSet` is what a file holds; :func:`load_demonstrations` reads one and
checks it against what the caller expects. Recording one is :mod:`rpcl.demonstrations`'s.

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

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robots import EVALUATION_SIZE, RobotError, Task, split_task_id, states_hash
from rpcl.files import write_atomic

FORMAT_VERSION = 1


class DemonstrationError(RobotError):
    """A demonstration file is missing, malformed, or not the one expected. One line
    naming the file and what is wrong."""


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
        buffer = io.BytesIO()  # the archive in memory, then one atomic write of its bytes
        np.savez_compressed(buffer, **arrays)
        write_atomic(path, buffer.getvalue())  # a full disk: one line (exit 1), no .tmp left
        return path

    @classmethod
    def load(cls, path: str | Path) -> DemonstrationSet:
        """Read a set written by :meth:`save`, checked structurally (the caller's
        expectations are :func:`load_demonstrations`'s).

        Raises
        ------
        DemonstrationError
            Not an ``.npz`` of this layout, metadata missing or of the wrong type, offsets
            that do not cut the arrays into episodes, non-finite states, initial states
            that do not match their recorded hash; one line naming the file.
        """
        path = Path(path)
        if not path.is_file():
            raise DemonstrationError(f"demonstration file not found: {path}")
        if not zipfile.is_zipfile(path):  # savez writes a zip archive; never a pickle
            raise DemonstrationError(
                f"{path} is not a demonstration file: not an .npz archive (truncated, or "
                "another kind of file)"
            )
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except Exception as exc:  # a damaged member, an object (pickled) array
            text = " ".join(str(exc).split())
            if "allow_pickle" in text:
                text = "it holds pickled objects, which are never loaded"
            raise DemonstrationError(
                f"{path} is not a demonstration file: {text[:200] or type(exc).__name__}"
            ) from None
        try:
            return cls._from_arrays(data, path)
        except DemonstrationError:
            raise
        except RobotError as exc:
            raise DemonstrationError(f"{path}: {exc}") from None

    @classmethod
    def _from_arrays(cls, data: dict[str, np.ndarray], path: Path) -> DemonstrationSet:
        def bad(what: str) -> DemonstrationError:
            return DemonstrationError(f"{path}: {what}")

        missing = {"initial_states", "states", "state_offsets", "metadata"} - set(data)
        if missing:
            raise bad(f"not a demonstration file (lacks {sorted(missing)})")
        raw = data["metadata"]
        if raw.shape != () or raw.dtype.kind != "U":
            raise bad("metadata is not a JSON string")
        try:
            meta = json.loads(str(raw))
        except (json.JSONDecodeError, RecursionError):
            raise bad("metadata is not valid JSON") from None
        if not isinstance(meta, dict):
            raise bad("metadata is not a JSON object")
        if meta.get("format_version") != FORMAT_VERSION:
            raise bad(
                f"demonstration format_version {meta.get('format_version')!r}, this package "
                f"reads {FORMAT_VERSION}"
            )
        for key, kind in _META_TYPES.items():
            if key not in meta:
                raise bad(f"metadata has no {key!r} (provenance: {', '.join(_META_TYPES)})")
            if not isinstance(meta[key], kind) or isinstance(meta[key], bool) != (kind is bool):
                raise bad(f"metadata {key}={meta[key]!r} is not a {kind.__name__}")
        robot, _ = split_task_id(meta["task"])
        if robot != meta["robot"]:
            raise bad(f"metadata robot {meta['robot']!r} is not the robot of task {meta['task']!r}")
        s0 = _float_array(data["initial_states"], 2, "initial_states", bad)
        states = _float_array(data["states"], 2, "states", bad)
        n = len(s0)
        if n != meta["n_episodes"]:
            raise bad(f"{n} initial states, metadata says n_episodes={meta['n_episodes']}")
        if states.shape[1] != s0.shape[1]:
            raise bad(f"states have {states.shape[1]} components, initial states {s0.shape[1]}")
        so = _offsets(data["state_offsets"], n, len(states), "state_offsets", bad, min_len=1)
        trajectories = [states[so[i] : so[i + 1]] for i in range(n)]
        actions = None
        if meta["has_actions"]:
            if "actions" not in data or "action_offsets" not in data:
                raise bad("metadata says has_actions but actions/action_offsets are missing")
            acts = data["actions"]
            if acts.dtype.kind not in "biuf" or acts.ndim < 1:
                raise bad(f"actions of dtype {acts.dtype} and shape {acts.shape}")
            ao = _offsets(data["action_offsets"], n, len(acts), "action_offsets", bad)
            actions = [acts[ao[i] : ao[i + 1]] for i in range(n)]
        terminated = data.get("terminated")
        if terminated is not None and (terminated.dtype != bool or terminated.shape != (n,)):
            raise bad(
                f"terminated must be {n} booleans, found {terminated.dtype} {terminated.shape}"
            )
        core = {"robot", "task", "demonstrator", "params"}
        demos = cls(
            task=meta["task"],
            robot=meta["robot"],
            demonstrator=meta["demonstrator"],
            params=meta["params"],
            initial_states=s0,
            trajectories=trajectories,
            actions=actions,
            terminated=terminated,
            metadata={k: v for k, v in meta.items() if k not in core},
        )
        if meta["initial_states"] != demos.initial_states_hash:
            raise bad("initial states do not match their recorded hash (corrupt)")
        return demos


# What every demonstration file's metadata holds, with its JSON type (its provenance).
_META_TYPES: dict[str, type] = {
    "robot": str,
    "task": str,
    "demonstrator": str,
    "params": dict,
    "initial_states": str,
    "n_episodes": int,
    "has_actions": bool,
}


def _float_array(a: np.ndarray, ndim: int, name: str, bad: Any) -> np.ndarray:
    if a.dtype.kind not in "iuf" or a.ndim != ndim or 0 in a.shape[1:]:
        raise bad(f"{name} must be a {ndim}-D array of numbers, found {a.dtype} {a.shape}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise bad(f"{name} hold NaN or inf")
    return a


def _offsets(
    a: np.ndarray, n: int, total: int, name: str, bad: Any, min_len: int = 0
) -> np.ndarray:
    """Episode offsets: ``n + 1`` integers from 0 to ``total``, each step at least
    ``min_len``."""
    if a.dtype.kind not in "iu" or a.shape != (n + 1,):
        raise bad(f"{name} must be {n + 1} integers, found {a.dtype} {a.shape}")
    a = a.astype(np.int64)
    if a[0] != 0 or a[-1] != total or (np.diff(a) < min_len).any():
        raise bad(
            f"{name} do not cut {total} rows into {n} episodes (from 0, increasing, "
            f"ending at {total}): {a[:4].tolist()}{'...' if n > 3 else ''}"
        )
    return a


def _actions_problem(actions: list[np.ndarray], spec: Any) -> str | None:
    """Why recorded ``actions`` are not actions of the space ``spec`` (None when they are).

    Discrete: integers in ``[0, n)``, one per step. Continuous: finite vectors of the
    space's dimension (not clipped: a demonstrator's action is recorded as it asked, and
    the task clips it to its bounds when it steps).
    """
    for i, act in enumerate(actions):
        where = f"the actions of episode {i + 1}"
        if spec.discrete:
            if act.ndim != 1:
                return f"{where} have shape {act.shape}; a discrete task takes one per step"
            integral = act.dtype.kind in "iub" or (
                act.dtype.kind == "f" and bool(np.all(np.isfinite(act) & (act == np.round(act))))
            )
            if not integral:
                bad = act[~(np.isfinite(act) & (act == np.round(act)))][0]
                return (
                    f"{where} hold {bad.item()!r}, not an action index (integers in [0, {spec.n}))"
                )
            outside = act[(act < 0) | (act >= spec.n)]
            if len(outside):
                return (
                    f"{where} hold {outside[0].item()!r}, outside the task's {spec.n} actions "
                    f"[0, {spec.n})"
                )
        else:
            dim = spec.shape[0]
            if act.ndim != 2 or act.shape[1] != dim:
                return f"{where} have shape {act.shape}; the task takes vectors of {dim}"
            if not np.all(np.isfinite(act)):
                return f"{where} are not all finite (NaN or inf)"
    return None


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
        The file is missing or malformed, a field differs (the message names the field),
        or, given a :class:`robots.Task`, its actions are not of the task's action space.
    """
    demos = DemonstrationSet.load(path)

    def mismatch(field_name: str, found: Any, expected: Any) -> DemonstrationError:
        return DemonstrationError(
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
    if task is not None and not isinstance(task, str) and demos.actions is not None:
        if (why := _actions_problem(demos.actions, task.action_spec)) is not None:
            raise DemonstrationError(f"{path}: {why}")
    if (
        task is not None
        and not isinstance(task, str)
        and overlaps_evaluation_set(task, demos.initial_states)
    ):
        raise DemonstrationError(
            f"{path}: its initial states include states of the fixed evaluation set; "
            "demonstrations must come from task.training_rng(seed)"
        )
    return demos


def demonstration_provenance(path: str | Path, task: Task) -> dict[str, Any]:
    """What a run records of the demonstration file it learns from (checked on load).

    Returns
    -------
    dict
        ``file``, ``task``, ``demonstrator``, ``params``, ``initial_states`` (hash),
        ``n_episodes``, ``seed``.
    """
    demos = load_demonstrations(path, task=task)
    return {
        "file": str(path),
        "task": demos.task,
        "demonstrator": demos.demonstrator,
        "params": demos.params,
        "initial_states": demos.initial_states_hash,
        "n_episodes": len(demos),
        "seed": demos.metadata.get("seed"),
    }
