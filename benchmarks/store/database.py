"""The result store itself: the schema and :class:`ResultStore` (writing cells and
sessions in transactions, reading records)."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import sqlite3
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.store.checks import check_records
from benchmarks.store.files import (
    StoreConnection,
    StoreError,
    StoreWriteError,
    check_store_file,
    recovery_hint,
)
from benchmarks.store.records import CellRecord, Evaluation, Key, Snapshot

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
    failure_json TEXT,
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


_TABLES = ("meta", "cells", "evaluations")  # every version has these


def _write_schema(conn: Any, cell_columns: set[str]) -> None:
    """The tables (those missing: a version-1 store gains ``snapshots``) and the version."""
    for stmt in _SCHEMA.split(";"):
        if stmt.strip():
            conn.execute(stmt)
    if cell_columns and "failure_json" not in cell_columns:  # a store from before it
        conn.execute("ALTER TABLE cells ADD COLUMN failure_json TEXT")
    conn.execute(
        "INSERT OR REPLACE INTO meta (key, value) VALUES ('schema_version', ?)",
        (str(SCHEMA_VERSION),),
    )


def _create(path: Path) -> None:
    """A new, empty store at ``path``, created atomically: written beside it, then renamed.

    A failure on the way (a full disk) leaves nothing at ``path`` and nothing beside it,
    so a later run starts a new store instead of refusing a half-created one.

    Raises
    ------
    StoreWriteError
        The file could not be written (exit 1: not the input's fault).
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.new")
    leftovers = [tmp, tmp.with_name(tmp.name + "-journal")]
    try:
        conn = sqlite3.connect(tmp, isolation_level=None)
        try:
            conn.execute("BEGIN IMMEDIATE")
            _write_schema(conn, set())
            conn.execute("COMMIT")
        finally:
            conn.close()
        os.replace(tmp, path)
    except (sqlite3.Error, OSError) as exc:
        for p in leftovers:
            p.unlink(missing_ok=True)
        raise StoreWriteError(f"cannot create result store {path}: {exc}") from None


def _reading(method: Callable[..., Any]) -> Callable[..., Any]:
    """A reader whose undecodable rows (damaged JSON, values of the wrong type) raise
    :class:`StoreError` naming the file, not a bare decoding error."""

    @functools.wraps(method)
    def read(self: ResultStore, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except (ValueError, TypeError, KeyError, IndexError) as exc:
            if isinstance(exc, StoreError):
                raise
            raise StoreError(
                f"result store {self.path} holds a damaged record ({type(exc).__name__}: "
                f"{' '.join(str(exc).split())[:120]}); {recovery_hint(self.path)}"
            ) from None

    return read


class ResultStore:
    """A suite's SQLite result store.

    Opening checks the file: a zero-length, foreign or damaged file is refused with a
    :class:`StoreError` naming it and how to recover, and is never overwritten.

    Parameters
    ----------
    path
        The database file, or a directory (then ``<dir>/results.sqlite``).
    readonly
        Open for reading only (``rpcl bench check``, the report): the file is never
        changed, and a missing store is an error rather than created.
    check_records
        Check every record's shape (:mod:`benchmarks.store.checks`; seconds on a store of
        10**7 scores). False only where the caller has just checked this very file.
    """

    def __init__(
        self, path: str | Path, readonly: bool = False, check_records: bool = True
    ) -> None:
        path = Path(path)
        if path.is_dir() or path.suffix == "":
            path = path / STORE_NAME
        self.path = path
        self.readonly = readonly
        self._check_records = check_records
        exists = path.exists()
        if exists:
            check_store_file(path)
        elif readonly:
            raise StoreError(f"no result store at {path} (run `rpcl bench` first)")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            _create(path)
        try:
            if readonly:
                # Without a write-ahead log beside it (no writer is active) the file is read
                # as immutable: SQLite then creates no -wal / -shm files next to it.
                wal = path.with_name(path.name + "-wal").exists()
                uri = f"{path.resolve().as_uri()}?mode=ro" + ("" if wal else "&immutable=1")
                raw = sqlite3.connect(uri, uri=True, timeout=60.0, isolation_level=None)
            else:
                raw = sqlite3.connect(path, timeout=60.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open result store {path}: {exc}") from None
        raw.row_factory = sqlite3.Row
        self._conn = StoreConnection(raw, path)
        try:
            self._check_content()  # every record too: before anything is written
            if not readonly:
                self._conn.execute("PRAGMA foreign_keys = ON")
                self._conn.execute("PRAGMA journal_mode = WAL")
                self._conn.execute("PRAGMA synchronous = FULL")
                # All or nothing: a write that fails half-way (a full disk) leaves the
                # store as it was, never a file with some of the tables.
                with self.transaction() as c:
                    _write_schema(c, self._cell_columns())
        except BaseException:
            self._conn.close()
            raise
        self._tables = self._table_names()

    def _cell_columns(self) -> set[str]:
        return {r[1] for r in self._conn.execute("PRAGMA table_info(cells)").fetchall()}

    def _table_names(self) -> set[str]:
        rows = self._conn.execute("SELECT name FROM sqlite_master WHERE type='table'")
        return {r[0] for r in rows.fetchall()}

    def _check_content(self) -> None:
        """The integrity check of an existing file: SQLite's, then the store's tables."""
        path = self.path
        problems = [r[0] for r in self._conn.execute("PRAGMA quick_check").fetchall()]
        if problems != ["ok"]:
            raise StoreError(
                f"result store {path} is damaged (integrity check: "
                f"{str(problems[0]).splitlines()[0]}); "
                f"{recovery_hint(path)}"
            )
        tables = self._table_names()
        missing = [t for t in _TABLES if t not in tables]
        if missing:
            raise StoreError(
                f"{path} is an SQLite file but not an rpcl-bench result store (no table "
                f"{', '.join(missing)}); {recovery_hint(path)}"
            )
        row = self._conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        version = row[0] if row else None
        if version not in ("1", str(SCHEMA_VERSION)):
            raise StoreError(
                f"result store {path} has schema_version {version!r}; this rpcl-bench reads "
                f"1 and {SCHEMA_VERSION} (a newer version wrote it?); {recovery_hint(path)}"
            )
        if self._check_records:
            check_records(self._conn, path, tables)

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on any exception)."""
        if self.readonly:
            raise StoreError(f"result store {self.path} is open read-only")
        conn = self._conn
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
            conn.execute("COMMIT")
        except BaseException:
            if conn.conn.in_transaction:  # SQLite may have rolled back already (disk full)
                with contextlib.suppress(StoreError, OSError):
                    conn.execute("ROLLBACK")
            raise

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
        failure: dict[str, Any] | None = None,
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
                "kind, status, cell_json, train_json, worker_json, error, failure_json, "
                "run_dir, wall_time_s, finished_at, session) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    *key,
                    cell_id,
                    kind,
                    status,
                    json.dumps(cell, sort_keys=True),
                    json.dumps(train) if train is not None else None,
                    json.dumps(worker) if worker is not None else None,
                    error,
                    json.dumps(failure) if failure is not None else None,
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

    @_reading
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
        """Start a session (``running`` until :meth:`end_session`); return its id."""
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

    def heartbeat(self, session: int, cells_run: int, cells_failed: int) -> None:
        """Record that ``session`` is alive and its counts so far (after every result)."""
        with self.transaction() as c:
            c.execute(
                "UPDATE sessions SET finished_at=?, cells_run=?, cells_failed=? WHERE id=?",
                (time.time(), cells_run, cells_failed, session),
            )

    def mark_killed(self) -> list[dict[str, Any]]:
        """Mark the sessions still ``running`` as ``killed``; return them.

        Call it holding the results directory's lock (:func:`lock_results_dir`): no other
        session on this store is then alive, so one still ``running`` was killed mid-run.
        Its ``finished_at`` stays the time of its last stored result (:meth:`heartbeat`),
        so the time it worked still counts.
        """
        with self.transaction() as c:
            rows = c.execute("SELECT id FROM sessions WHERE status='running'").fetchall()
            c.execute(
                "UPDATE sessions SET status='killed', finished_at=COALESCE(finished_at, "
                "started_at) WHERE status='running'"
            )
        ids = {r[0] for r in rows}
        return [s for s in self.sessions() if s["id"] in ids]

    @_reading
    def sessions(self) -> list[dict[str, Any]]:
        if "sessions" not in self._tables:  # an old store opened read-only
            return []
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
        return {r.key for r in self.records(status="failed", with_scores=False) if r.divergence}

    @_reading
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
            snaps = (
                self._conn.execute("SELECT * FROM snapshots ORDER BY episode").fetchall()
                if "snapshots" in self._tables  # a version-1 store opened read-only
                else []
            )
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
            failure=(
                json.loads(r["failure_json"])
                if "failure_json" in r.keys() and r["failure_json"]
                else None
            ),
        )
