"""The result store: one SQLite file (stdlib ``sqlite3``) per suite output folder.

Keys are ``(robot, method, variant, seed, hash)`` where ``hash`` covers the cell's
configuration and the package source (:meth:`benchmarks.suite.Cell.config_hash`). A cell is
written in one transaction, and only once its result is complete: its row in ``cells`` and
its evaluations (per-initial-state scores) appear together or not at all, so a suite killed
at any moment (SIGINT, SIGKILL, power cut) never leaves a half-written cell, and a restart
skips exactly the cells whose rows are there.

Tables
------
``cells``
    One row per finished cell: status ``done`` or ``failed`` (with the traceback), the
    cell's definition, the training summary, timing and the worker that ran it.
``evaluations``
    Per cell, one row per evaluated checkpoint (``which``: ``final`` for the checkpoint at
    the end of training or a demonstrator's run; ``best`` and others are free for a trainer
    that keeps more checkpoints): per-initial-state scores, lengths and success flags as
    JSON arrays, in the order of the task's fixed evaluation set.
``snapshots``
    Per training cell, one row per policy snapshot the trainer left in
    ``<run dir>/snapshots/episode-NNNNNN.pt`` (``rpcl.train.train_run`` keeps 10, evenly
    spaced), evaluated on the same fixed states as the final policy: the training episode,
    the mean / std / median score, the success rate and the per-state scores (JSON). They
    are diagnostics of stability across training (final vs best policy), never used for
    training or for choosing a policy.
``sessions``
    One row per ``rpcl bench`` invocation: command, suite text, machine, wall time.

Schema versions: 1 had no ``snapshots`` table; opening a version-1 store adds it (empty),
so older results stay readable and simply have no snapshot scores.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

STORE_NAME = "results.sqlite"
SCHEMA_VERSION = 2

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS cells (
    robot TEXT NOT NULL,
    method TEXT NOT NULL,
    variant TEXT NOT NULL,
    seed INTEGER NOT NULL,
    hash TEXT NOT NULL,
    cell_id TEXT NOT NULL,
    kind TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    cell_json TEXT NOT NULL,
    train_json TEXT,
    worker_json TEXT,
    error TEXT,
    run_dir TEXT,
    wall_time_s REAL,
    finished_at REAL NOT NULL,
    session INTEGER,
    PRIMARY KEY (robot, method, variant, seed, hash)
);
CREATE TABLE IF NOT EXISTS evaluations (
    robot TEXT NOT NULL,
    method TEXT NOT NULL,
    variant TEXT NOT NULL,
    seed INTEGER NOT NULL,
    hash TEXT NOT NULL,
    which TEXT NOT NULL,
    n INTEGER NOT NULL,
    initial_states TEXT NOT NULL,
    scores TEXT NOT NULL,
    lengths TEXT NOT NULL,
    success TEXT NOT NULL,
    summary_json TEXT NOT NULL,
    PRIMARY KEY (robot, method, variant, seed, hash, which),
    FOREIGN KEY (robot, method, variant, seed, hash)
        REFERENCES cells (robot, method, variant, seed, hash) ON DELETE CASCADE
);
CREATE TABLE IF NOT EXISTS snapshots (
    robot TEXT NOT NULL,
    method TEXT NOT NULL,
    variant TEXT NOT NULL,
    seed INTEGER NOT NULL,
    hash TEXT NOT NULL,
    episode INTEGER NOT NULL,
    n INTEGER NOT NULL,
    initial_states TEXT NOT NULL,
    score_mean REAL NOT NULL,
    score_std REAL NOT NULL,
    score_median REAL NOT NULL,
    success_rate REAL,
    scores TEXT NOT NULL,
    summary_json TEXT NOT NULL,
    PRIMARY KEY (robot, method, variant, seed, hash, episode),
    FOREIGN KEY (robot, method, variant, seed, hash)
        REFERENCES cells (robot, method, variant, seed, hash) ON DELETE CASCADE
);
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started_at REAL NOT NULL,
    finished_at REAL,
    status TEXT NOT NULL,
    suite TEXT NOT NULL,
    suite_text TEXT NOT NULL,
    command TEXT NOT NULL,
    backend TEXT NOT NULL,
    workers INTEGER,
    source_hash TEXT NOT NULL,
    machine_json TEXT NOT NULL,
    cells_total INTEGER,
    cells_run INTEGER,
    cells_failed INTEGER
);
"""

Key = tuple[str, str, str, int, str]

# ``rpcl.train.train_run`` raises "training diverged at episode N: <what>; <where the last
# good checkpoint is>" when a loss or a parameter becomes non-finite.
DIVERGED_MARK = "training diverged"


def divergence(error: str | None) -> str | None:
    """The reason a failed cell's training diverged (``"at episode N: ..."``), or None.

    A diverged cell is a result (the method, read this way, blows up), not a crash: the
    runner stores it as ``failed`` with the traceback, does not re-run it on resume, and the
    tables show it as "diverged" with this reason.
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

    @property
    def key(self) -> Key:
        return (self.robot, self.method, self.variant, self.seed, self.hash)

    @property
    def final(self) -> Evaluation | None:
        return self.evaluations.get("final")


class ResultStore:
    """A suite's SQLite result store.

    Parameters
    ----------
    path
        The database file, or a directory (then ``<dir>/results.sqlite``).
    """

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        if path.is_dir() or path.suffix == "":
            path = path / STORE_NAME
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._conn = sqlite3.connect(path, timeout=60.0, isolation_level=None)
        self._conn.row_factory = sqlite3.Row
        self._conn.execute("PRAGMA foreign_keys = ON")
        self._conn.execute("PRAGMA journal_mode = WAL")
        self._conn.execute("PRAGMA synchronous = FULL")
        for stmt in _SCHEMA.split(";"):
            if stmt.strip():
                self._conn.execute(stmt)
        # A version-1 store has just gained the (empty) snapshots table: it is version 2.
        self._conn.execute(
            "INSERT OR REPLACE INTO meta (key, value) VALUES ('schema_version', ?)",
            (str(SCHEMA_VERSION),),
        )

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on any exception)."""
        conn = self._conn
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    # -- writing --------------------------------------------------------------------------
    def write_cell(
        self,
        *,
        key: Key,
        cell_id: str,
        kind: str,
        status: str,
        cell: dict[str, Any],
        evaluations: list[Evaluation] | None = None,
        train: dict[str, Any] | None = None,
        worker: dict[str, Any] | None = None,
        error: str | None = None,
        run_dir: str | None = None,
        wall_time_s: float | None = None,
        session: int | None = None,
        snapshots: list[Snapshot] | None = None,
    ) -> None:
        """Write (or replace) one cell, its evaluations and its snapshot scores in a single
        transaction."""
        if status not in ("done", "failed"):
            raise ValueError(f"status must be 'done' or 'failed', got {status!r}")
        if status == "done" and not evaluations:
            raise ValueError("a done cell needs at least one evaluation")
        with self.transaction() as c:
            for table in ("evaluations", "snapshots"):
                c.execute(
                    f"DELETE FROM {table} WHERE robot=? AND method=? AND variant=? AND seed=? "
                    "AND hash=?",
                    key,
                )
            c.execute(
                "INSERT OR REPLACE INTO cells (robot, method, variant, seed, hash, cell_id, "
                "kind, status, cell_json, train_json, worker_json, error, run_dir, "
                "wall_time_s, finished_at, session) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    *key,
                    cell_id,
                    kind,
                    status,
                    json.dumps(cell, sort_keys=True),
                    json.dumps(train) if train is not None else None,
                    json.dumps(worker) if worker is not None else None,
                    error,
                    run_dir,
                    wall_time_s,
                    time.time(),
                    session,
                ),
            )
            for ev in evaluations or []:
                c.execute(
                    "INSERT INTO evaluations (robot, method, variant, seed, hash, which, n, "
                    "initial_states, scores, lengths, success, summary_json) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        *key,
                        ev.which,
                        len(ev.scores),
                        ev.initial_states,
                        json.dumps([float(s) for s in ev.scores]),
                        json.dumps([int(n) for n in ev.lengths]),
                        json.dumps([bool(s) for s in ev.success]),
                        json.dumps(ev.summary),
                    ),
                )
            for sn in snapshots or []:
                success = None if sn.success is None else float(np.mean(sn.success))
                c.execute(
                    "INSERT INTO snapshots (robot, method, variant, seed, hash, episode, n, "
                    "initial_states, score_mean, score_std, score_median, success_rate, "
                    "scores, summary_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        *key,
                        int(sn.episode),
                        len(sn.scores),
                        sn.initial_states,
                        float(np.mean(sn.scores)),
                        float(np.std(sn.scores)),
                        float(np.median(sn.scores)),
                        success,
                        json.dumps([float(x) for x in sn.scores]),
                        json.dumps(sn.summary),
                    ),
                )

    def set_meta(self, key: str, value: Any) -> None:
        with self.transaction() as c:
            c.execute(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, json.dumps(value))
            )

    def get_meta(self, key: str, default: Any = None) -> Any:
        row = self._conn.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return json.loads(row["value"]) if row else default

    # -- sessions -------------------------------------------------------------------------
    def begin_session(
        self,
        *,
        suite: str,
        suite_text: str,
        command: str,
        backend: str,
        workers: int | None,
        source_hash: str,
        machine: dict[str, Any],
        cells_total: int,
    ) -> int:
        with self.transaction() as c:
            cur = c.execute(
                "INSERT INTO sessions (started_at, status, suite, suite_text, command, backend, "
                "workers, source_hash, machine_json, cells_total, cells_run, cells_failed) "
                "VALUES (?, 'running', ?, ?, ?, ?, ?, ?, ?, ?, 0, 0)",
                (
                    time.time(),
                    suite,
                    suite_text,
                    command,
                    backend,
                    workers,
                    source_hash,
                    json.dumps(machine),
                    cells_total,
                ),
            )
            return int(cur.lastrowid)

    def end_session(self, session: int, status: str, cells_run: int, cells_failed: int) -> None:
        with self.transaction() as c:
            c.execute(
                "UPDATE sessions SET finished_at=?, status=?, cells_run=?, cells_failed=? "
                "WHERE id=?",
                (time.time(), status, cells_run, cells_failed, session),
            )

    def sessions(self) -> list[dict[str, Any]]:
        rows = self._conn.execute("SELECT * FROM sessions ORDER BY id").fetchall()
        out = []
        for r in rows:
            d = dict(r)
            d["machine"] = json.loads(d.pop("machine_json"))
            out.append(d)
        return out

    # -- reading --------------------------------------------------------------------------
    def status(self, key: Key) -> str | None:
        """``done``, ``failed`` or None (not stored) for one key."""
        row = self._conn.execute(
            "SELECT status FROM cells WHERE robot=? AND method=? AND variant=? AND seed=? "
            "AND hash=?",
            key,
        ).fetchone()
        return row["status"] if row else None

    def done_keys(self) -> set[Key]:
        rows = self._conn.execute(
            "SELECT robot, method, variant, seed, hash FROM cells WHERE status='done'"
        ).fetchall()
        return {tuple(r) for r in rows}  # type: ignore[misc]

    def diverged_keys(self) -> set[Key]:
        """Failed cells whose training diverged (a result: not re-run on resume)."""
        rows = self._conn.execute(
            "SELECT robot, method, variant, seed, hash, error FROM cells WHERE status='failed'"
        ).fetchall()
        return {tuple(r)[:5] for r in rows if divergence(r["error"])}  # type: ignore[misc]

    def records(self, status: str | None = None, with_scores: bool = True) -> list[CellRecord]:
        """Every stored cell (oldest first), optionally only those with ``status``."""
        query = "SELECT * FROM cells"
        args: tuple = ()
        if status is not None:
            query += " WHERE status=?"
            args = (status,)
        rows = self._conn.execute(query + " ORDER BY finished_at", args).fetchall()
        records = [self._record(r) for r in rows]
        if with_scores:
            evs = self._conn.execute("SELECT * FROM evaluations").fetchall()
            by_key = {rec.key: rec for rec in records}
            for e in evs:
                k = (e["robot"], e["method"], e["variant"], e["seed"], e["hash"])
                if k in by_key:
                    by_key[k].evaluations[e["which"]] = Evaluation(
                        which=e["which"],
                        initial_states=e["initial_states"],
                        scores=np.asarray(json.loads(e["scores"]), dtype=np.float64),
                        lengths=np.asarray(json.loads(e["lengths"]), dtype=np.int64),
                        success=np.asarray(json.loads(e["success"]), dtype=bool),
                        summary=json.loads(e["summary_json"]),
                    )
            snaps = self._conn.execute("SELECT * FROM snapshots ORDER BY episode").fetchall()
            for e in snaps:
                k = (e["robot"], e["method"], e["variant"], e["seed"], e["hash"])
                if k in by_key:
                    by_key[k].snapshots.append(
                        Snapshot(
                            episode=int(e["episode"]),
                            initial_states=e["initial_states"],
                            scores=np.asarray(json.loads(e["scores"]), dtype=np.float64),
                            summary={
                                **json.loads(e["summary_json"]),
                                "score_mean": e["score_mean"],
                                "score_std": e["score_std"],
                                "score_median": e["score_median"],
                                "success_rate": e["success_rate"],
                            },
                        )
                    )
        return records

    def latest(self, status: str | None = "done") -> dict[tuple[str, str, str, int], CellRecord]:
        """The newest record per ``(robot, method, variant, seed)`` (any source hash)."""
        out: dict[tuple[str, str, str, int], CellRecord] = {}
        for rec in self.records(status=status):
            out[(rec.robot, rec.method, rec.variant, rec.seed)] = rec  # oldest first
        return out

    @staticmethod
    def _record(r: sqlite3.Row) -> CellRecord:
        return CellRecord(
            robot=r["robot"],
            method=r["method"],
            variant=r["variant"],
            seed=int(r["seed"]),
            hash=r["hash"],
            cell_id=r["cell_id"],
            kind=r["kind"],
            status=r["status"],
            cell=json.loads(r["cell_json"]),
            train=json.loads(r["train_json"]) if r["train_json"] else None,
            worker=json.loads(r["worker_json"]) if r["worker_json"] else None,
            error=r["error"],
            run_dir=r["run_dir"],
            wall_time_s=r["wall_time_s"],
            finished_at=float(r["finished_at"]),
            session=r["session"],
        )
