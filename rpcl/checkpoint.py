"""Checkpoints of a training run, and the learned policy they hold for evaluation.

A checkpoint is a ``torch.save`` file read back with ``torch.load(weights_only=True)``:
only tensors and plain containers, so loading one can never run code (a pickle that
names any other class or function is refused before anything in it is built). What a
checkpoint may contain:

* the top level: ``{"format": "rpcl-checkpoint", "format_version": 2, "learner": {...}}``
  and, for a training run's ``checkpoint.pt``, ``"meta"`` (the run's ``config.json``);
* inside: ``dict`` (``str`` or ``int`` keys), ``list``, ``tuple``, ``str``, ``int``,
  ``float``, ``bool``, ``None`` and ``torch.Tensor``;
* NumPy arrays as ``{"__ndarray__": tensor}`` and the learner's trajectories (the RPCL
  inventory) as ``{"__dataclass__": "Trajectory", "fields": {...}}``, both turned back into
  their objects on load; no other class is ever rebuilt;
* ``config`` and ``meta`` hold JSON-compatible values only.

:func:`load_checkpoint` checks that structure (nested at most
:data:`rpcl.schema.MAX_DEPTH` levels) and the learner state against its kind's table
(:mod:`rpcl.learner_state`; every field of it when training resumes), and
:func:`load_policy` checks the policy against its task and configuration; every failure
is a :class:`CheckpointError` (a :class:`robots.RobotError`) of one line naming the file
and what is wrong.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import pickle
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from robots import RobotError, Task
from rpcl.config import make_config
from rpcl.files import write_atomic
from rpcl.learner_state import check_learner_state
from rpcl.networks import NumpyActor, Policy
from rpcl.schema import MAX_DEPTH, nesting_depth

if TYPE_CHECKING:
    from rpcl.baselines.maxent import TabularPolicy

CHECKPOINT_NAME = "checkpoint.pt"
FORMAT = "rpcl-checkpoint"
FORMAT_VERSION = 2  # 1: a full pickle (before weights-only loading), refused

_NDARRAY = "__ndarray__"
_DATACLASS = "__dataclass__"
# The only classes a checkpoint may hold (by their short name), rebuilt field by field.
PLAIN_CLASSES: dict[str, str] = {"Trajectory": "rpcl.rollout:Trajectory"}

__all__ = [
    "CHECKPOINT_NAME",
    "FORMAT_VERSION",
    "CheckpointError",
    "LearnedPolicy",
    "from_plain",
    "load_checkpoint",
    "load_policy",
    "save_checkpoint",
    "save_snapshot",
    "to_plain",
]


class CheckpointError(RobotError):
    """A checkpoint file is missing, unreadable, not plain data or of the wrong structure."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 300 else text[:297] + "..."


# -- plain data -----------------------------------------------------------------------------
def to_plain(obj: Any, where: str = "state") -> Any:
    """``obj`` as data ``torch.load(weights_only=True)`` reads: tensors and containers.

    Parameters
    ----------
    obj
        A learner's state: dicts, lists, tuples, scalars, tensors, NumPy arrays and scalars,
        and the dataclasses of :data:`PLAIN_CLASSES`.
    where
        The path of ``obj`` inside the state, for the error message.

    Returns
    -------
    Any
        The same structure with NumPy arrays as ``{"__ndarray__": tensor}``, NumPy scalars
        as Python scalars and dataclasses as ``{"__dataclass__": name, "fields": {...}}``.

    Raises
    ------
    TypeError
        A value of any other type (a programming error: the state is not plain).
    """
    if isinstance(obj, np.generic):  # before float: np.float64 is a float
        return obj.item()
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu()
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise TypeError(f"{where}: a NumPy array of dtype {obj.dtype} cannot be saved")
        return {_NDARRAY: torch.from_numpy(np.array(obj, copy=True, order="C"))}
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str | int) or isinstance(k, bool):
                raise TypeError(f"{where}: key {k!r} is neither a string nor an integer")
            out[k] = to_plain(v, f"{where}.{k}")
        return out
    if isinstance(obj, list | tuple):
        items = [to_plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
        return items if isinstance(obj, list) else tuple(items)
    cls = type(obj)
    name = cls.__name__
    if dataclasses.is_dataclass(obj) and PLAIN_CLASSES.get(name) == (
        f"{cls.__module__}:{cls.__qualname__}"
    ):
        values = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        return {_DATACLASS: name, "fields": to_plain(values, f"{where}.{name}")}
    raise TypeError(f"{where}: a {cls.__module__}.{cls.__qualname__} cannot be saved")


def from_plain(obj: Any) -> Any:
    """The inverse of :func:`to_plain` (arrays and allowed dataclasses rebuilt).

    Raises
    ------
    CheckpointError
        A marked value of the wrong form (an unknown class name, a non-tensor array).
    """
    if isinstance(obj, dict):
        if set(obj) == {_NDARRAY}:
            t = obj[_NDARRAY]
            if not isinstance(t, torch.Tensor):
                raise CheckpointError(f"an array entry holds a {type(t).__name__}")
            return t.numpy().copy()
        if set(obj) == {_DATACLASS, "fields"}:
            name, values = obj[_DATACLASS], obj["fields"]
            if name not in PLAIN_CLASSES or not isinstance(values, dict):
                raise CheckpointError(f"holds an object of unknown class {name!r}")
            module, _, attr = PLAIN_CLASSES[name].partition(":")
            cls = getattr(importlib.import_module(module), attr)
            names = {f.name for f in dataclasses.fields(cls)}
            if set(values) - names or not all(isinstance(k, str) for k in values):
                raise CheckpointError(f"a {name} has unknown fields {sorted(map(str, values))}")
            try:
                return cls(**{k: from_plain(v) for k, v in values.items()})
            except TypeError as exc:
                raise CheckpointError(f"a {name} cannot be rebuilt: {exc}") from None
        return {k: from_plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [from_plain(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(from_plain(v) for v in obj)
    return obj


def _json_problem(value: Any, where: str) -> str | None:
    """Where ``value`` is not JSON-compatible (None when it is)."""
    if value is None or isinstance(value, bool | int | str):
        return None
    if isinstance(value, float):
        return None  # JSON has no inf/NaN, but Python's json writes them: kept as read
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            if (p := _json_problem(v, f"{where}[{i}]")) is not None:
                return p
        return None
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                return f"{where} has the non-string key {k!r}"
            if (p := _json_problem(v, f"{where}.{k}")) is not None:
                return p
        return None
    return f"{where} is a {type(value).__name__}, not a JSON value"


# -- files ----------------------------------------------------------------------------------
def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Write ``state`` atomically (a crash mid-write never leaves a broken checkpoint).

    Parameters
    ----------
    path
        The file to write.
    state
        ``{"learner": ..., "meta": ...}``: turned into plain data by :func:`to_plain`.

    Raises
    ------
    OSError
        The file cannot be written (a full disk, a read-only place): one line naming it;
        the ``.tmp`` beside it is removed and an earlier checkpoint at ``path`` is kept.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    plain = {"format": FORMAT, "format_version": FORMAT_VERSION, **to_plain(state)}
    # Serialised in memory, then written as bytes: torch's file writer reports a full disk
    # as a RuntimeError that names no cause ("unexpected pos 64 vs 0"); a plain write
    # raises the OSError that does (ENOSPC).
    buffer = io.BytesIO()
    torch.save(plain, buffer)
    write_atomic(path, buffer.getvalue(), what="checkpoint")


def save_snapshot(path: str | Path, learner: Any) -> None:
    """Save only what evaluation needs (policy, config, and the reward net if any)."""
    if hasattr(learner, "evaluation_state"):  # a learner whose policy is no Policy (maxent)
        save_checkpoint(path, {"learner": learner.evaluation_state()})
        return
    state = {
        "task": learner.task.task_id,
        "config": learner.config.as_dict(),
        "episode": learner.episode,
        "policy": learner.policy.state_dict(),
    }
    if hasattr(learner, "reward"):
        state["reward"] = learner.reward.state_dict()
    save_checkpoint(path, {"learner": state})


def load_checkpoint(path: str | Path, resume: bool = False) -> dict[str, Any]:
    """Read checkpoint ``path`` (a file, or a run directory holding ``checkpoint.pt``).

    Parameters
    ----------
    path
        The file or run directory.
    resume
        Training resumes from it: its learner state must hold every field its kind's table
        lists (:mod:`rpcl.learner_state`), not only those evaluation reads.

    Returns
    -------
    dict
        ``{"format", "format_version", "learner": {...}}`` (and ``"meta"``), NumPy arrays
        and trajectories rebuilt.

    Raises
    ------
    CheckpointError
        Missing, truncated, not plain data (it would run code), another format version,
        nested deeper than :data:`rpcl.schema.MAX_DEPTH`, a structure that is not a
        checkpoint's, or a learner field of the wrong type or range; one line naming the
        file.
    """
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    unreadable = f"{path} is not a readable checkpoint (truncated or not a torch file)"
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive
        raise CheckpointError(f"{unreadable}: not a zip archive")
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:  # weights_only refused a global, or a bad pickle
        if "GLOBAL" not in str(exc):
            raise CheckpointError(f"{unreadable}: {_first_sentence(exc)}") from None
        reason = _first_line(exc)
        old = (
            " (a checkpoint of rpcl-bench before format_version 2 holds NumPy objects: "
            "train it again)"
            if "numpy" in reason
            else ""
        )
        raise CheckpointError(
            f"{path} is not a plain checkpoint: it holds objects other than tensors and "
            f"plain containers ({reason}); refused, nothing in it was run{old}"
        ) from None
    except Exception as exc:  # truncated, not a torch file, unreadable
        raise CheckpointError(f"{unreadable}: {_first_sentence(exc)}") from None
    if not isinstance(raw, dict):
        raise CheckpointError(f"{path}: a checkpoint is a dict, this file holds a {_kind(raw)}")
    if raw.get("format") != FORMAT or "format_version" not in raw:
        raise CheckpointError(
            f"{path}: not an rpcl-bench checkpoint (no format {FORMAT!r} with a format_version)"
        )
    if raw["format_version"] != FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format_version {raw['format_version']!r}, this package reads "
            f"{FORMAT_VERSION}"
        )
    if nesting_depth(raw) > MAX_DEPTH:
        raise CheckpointError(
            f"{path}: nested more than {MAX_DEPTH} levels deep (a checkpoint nests a few); refused"
        )
    learner = raw.get("learner")
    if not isinstance(learner, dict):
        raise CheckpointError(f"{path}: 'learner' must be a dict, found {_kind(learner)}")
    for key, kind in (("task", str), ("config", dict)):
        if not isinstance(learner.get(key), kind):
            raise CheckpointError(
                f"{path}: learner.{key} must be a {kind.__name__}, found {_kind(learner.get(key))}"
            )
    if "meta" in raw and (p := _json_problem(raw["meta"], "meta")) is not None:
        raise CheckpointError(f"{path}: {p}")
    if (p := _json_problem(learner["config"], "learner.config")) is not None:
        raise CheckpointError(f"{path}: {p}")
    try:
        state = from_plain(raw)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    if (why := check_learner_state(state["learner"], resume=resume)) is not None:
        raise CheckpointError(f"{path}: {why}; refused, nothing was changed")
    return state


def _first_line(exc: BaseException) -> str:
    """The reason line of a weights-only refusal (torch's message is long)."""
    for line in str(exc).splitlines():
        if "GLOBAL" in line or "Unsupported" in line:
            line = line.split(" was not an allowed")[0].split(" whose module")[0]
            return " ".join(line.split()).rstrip(".")
    return _first_sentence(exc)


def _first_sentence(exc: BaseException) -> str:
    text = _one_line(exc)
    return text.split(". ")[0].rstrip(".")


def _kind(value: Any) -> str:
    return "nothing" if value is None else type(value).__name__


class LearnedPolicy:
    """A trained policy as a batched evaluation policy: greedy actions (argmax / mean)."""

    def __init__(self, policy: Policy, greedy: bool = True, seed: int = 0) -> None:
        self.actor = NumpyActor(policy)
        self.greedy = greedy
        self.rng = np.random.default_rng(seed)

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        pass

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        raw = (
            self.actor.greedy(observation)
            if self.greedy
            else self.actor.sample(observation, self.rng)
        )
        return self.actor.to_env(raw)


def load_weights(path: str | Path, module: torch.nn.Module, weights: Any, what: str) -> None:
    """``module.load_state_dict(weights)``, or one :class:`CheckpointError` line saying why not.

    Parameters
    ----------
    path
        The checkpoint file (named in the message).
    module
        The network built from the checkpoint's configuration and task.
    weights
        The checkpoint's state dict for it.
    what
        Its name in the checkpoint (``policy``, ``reward``).
    """
    if not isinstance(weights, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in weights.items()
    ):
        raise CheckpointError(f"{path}: learner.{what} must map parameter names to tensors")
    expected = module.state_dict()
    missing = sorted(set(expected) - set(weights))
    unexpected = sorted(set(weights) - set(expected))
    if missing or unexpected:
        raise CheckpointError(
            f"{path}: learner.{what} does not fit the network its config describes "
            f"(missing {missing}, unexpected {unexpected})"
        )
    for k, v in expected.items():
        if tuple(weights[k].shape) != tuple(v.shape):
            raise CheckpointError(
                f"{path}: learner.{what}.{k} has shape {tuple(weights[k].shape)}, the network "
                f"its config and task describe has {tuple(v.shape)} (other hidden sizes or "
                "another task)"
            )
    try:
        module.load_state_dict(weights)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: learner.{what}: {_one_line(exc)}") from None


def load_policy(path: str | Path, task: Task, greedy: bool = True) -> LearnedPolicy | TabularPolicy:
    """The policy of checkpoint ``path`` (file or run directory), checked against ``task``.

    A ``"kind": "maxent"`` checkpoint holds a tabular policy
    (:class:`rpcl.baselines.maxent.TabularPolicy`) instead of a :class:`Policy` network.

    Raises
    ------
    CheckpointError
        Any problem of the file, its structure, its task or its configuration (one line).
    """
    state = load_checkpoint(path)
    learner = state["learner"]
    if learner["task"] != task.task_id:
        raise CheckpointError(
            f"checkpoint {path} was trained on {learner['task']!r}, not {task.task_id!r}"
        )
    if learner.get("kind") == "maxent":
        from rpcl.baselines.maxent import TabularPolicy

        try:
            return TabularPolicy.from_checkpoint(learner, greedy=greedy)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise CheckpointError(
                f"{path}: not a valid maxent checkpoint ({type(exc).__name__}: {_one_line(exc)})"
            ) from None
    try:
        config = make_config(learner["config"])
    except RobotError as exc:
        raise CheckpointError(f"{path}: learner.config: {exc}") from None
    if "policy" not in learner:
        raise CheckpointError(f"{path}: the checkpoint holds no learner.policy")
    if config.policy_learner != "ac":  # a stable-baselines3 policy's tensors (rpcl.sb3)
        from rpcl import sb3

        model = sb3.evaluation_model(task, config)
        load_weights(path, model.policy, learner["policy"], "policy")
        return sb3.EvaluationPolicy(model, config, task, greedy=greedy)
    policy = Policy(task.observation_dim, config.policy_hidden, task.action_spec)
    load_weights(path, policy, learner["policy"], "policy")
    return LearnedPolicy(policy, greedy=greedy)
