"""What the store holds, as Python objects: a cell's record, its evaluations and snapshot
scores, and the reason a training diverged."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

Key = tuple[str, str, str, int, str]

# The ``which`` of the evaluations a cell may hold: its final checkpoint (every cell), and
# the policy early-stopped on validation states (a suite's ``early_stop = true``).
FINAL = "final"
EARLY_STOP = "early-stop"


# ``rpcl.train.train_run`` raises "training diverged at episode N: <what>; <where the last
# good checkpoint is>" when a loss or a parameter becomes non-finite.
DIVERGED_MARK = "training diverged"


def divergence(error: str | None) -> str | None:
    """The reason a failed cell's training diverged (``"at episode N: ..."``), or None.

    A diverged cell is a result (the method, read this way, blows up), not a crash: the
    runner stores it as ``failed`` with the traceback, does not re-run it on resume, and the
    tables show it as "diverged" with this reason. The worker marks it so in the record's
    ``failure``; this reading of the text is for records stored before that mark existed
    (:attr:`CellRecord.divergence`), and for the worker's own message.
    """
    if not error or DIVERGED_MARK not in error:
        return None
    lines = [ln for ln in error.strip().splitlines() if DIVERGED_MARK in ln]
    line = lines[-1]
    text = line[line.index(DIVERGED_MARK) + len(DIVERGED_MARK) :].strip()
    # What follows the first ";" says where the last good checkpoint is: not a reason.
    return text.split(";")[0].strip() or "non-finite values"


@dataclass
class Evaluation:
    """Per-initial-state results of one evaluated checkpoint (or demonstrator)."""

    which: str
    initial_states: str
    scores: np.ndarray
    lengths: np.ndarray
    success: np.ndarray
    summary: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "which": self.which,
            "initial_states": self.initial_states,
            "scores": [float(s) for s in self.scores],
            "lengths": [int(n) for n in self.lengths],
            "success": [bool(s) for s in self.success],
            "summary": self.summary,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Evaluation:
        return cls(
            which=d["which"],
            initial_states=d["initial_states"],
            scores=np.asarray(d["scores"], dtype=np.float64),
            lengths=np.asarray(d["lengths"], dtype=np.int64),
            success=np.asarray(d["success"], dtype=bool),
            summary=dict(d.get("summary") or {}),
        )


@dataclass
class Snapshot:
    """Evaluation of one policy snapshot taken during training (at ``episode``)."""

    episode: int
    initial_states: str
    scores: np.ndarray
    success: np.ndarray | None = None
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def mean(self) -> float:
        return float(np.mean(self.scores))

    def to_json(self) -> dict[str, Any]:
        return {
            "episode": int(self.episode),
            "initial_states": self.initial_states,
            "scores": [float(s) for s in self.scores],
            "success": None if self.success is None else [bool(s) for s in self.success],
            "summary": self.summary,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Snapshot:
        success = d.get("success")
        return cls(
            episode=int(d["episode"]),
            initial_states=d["initial_states"],
            scores=np.asarray(d["scores"], dtype=np.float64),
            success=None if success is None else np.asarray(success, dtype=bool),
            summary=dict(d.get("summary") or {}),
        )


@dataclass
class CellRecord:
    """One stored cell (a row of ``cells`` with its evaluations)."""

    robot: str
    method: str
    variant: str
    seed: int
    hash: str
    cell_id: str
    kind: str
    status: str
    cell: dict[str, Any]
    train: dict[str, Any] | None
    worker: dict[str, Any] | None
    error: str | None
    run_dir: str | None
    wall_time_s: float | None
    finished_at: float
    session: int | None
    evaluations: dict[str, Evaluation] = field(default_factory=dict)
    snapshots: list[Snapshot] = field(default_factory=list)  # by episode
    failure: dict[str, Any] | None = None  # the worker's kind of failure; None: not recorded

    @property
    def key(self) -> Key:
        return (self.robot, self.method, self.variant, self.seed, self.hash)

    @property
    def final(self) -> Evaluation | None:
        return self.evaluations.get(FINAL)

    @property
    def early_stop(self) -> Evaluation | None:
        """The early-stopped policy's evaluation (None: the cell ran without the option);
        its ``summary["early_stop"]`` holds the choice made on validation states."""
        return self.evaluations.get(EARLY_STOP)

    @property
    def divergence(self) -> str | None:
        """Why this failed cell's training diverged (``"at episode N: ..."``), or None.

        From the failure kind the worker stored; a failed record stored before there was one
        is read from its traceback, as it always was.
        """
        if self.failure is None:
            return divergence(self.error) if self.status == "failed" else None
        return self.failure.get("reason") if self.failure.get("kind") == "diverged" else None
