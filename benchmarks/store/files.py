"""The file under the store: the checks before SQLite opens it, errors that name it and
how to recover it, a connection whose errors do the same, and the results directory's lock."""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from robots import RobotError


class StoreError(RobotError):
    """A result store that cannot be used: damaged, foreign, locked or missing. The message
    names the file and how to recover."""


class StoreWriteError(OSError):
    """A write the store could not make for a cause outside it (a full disk, a read-only
    place, a lock held too long): exit 1, not bad input. The transaction it was part of is
    rolled back, so the store is as it was before it."""


SQLITE_HEADER = b"SQLite format 3\x00"
PID_NAME = ".rpcl-bench.pid"  # who holds the lock of a results directory


def recovery_hint(path: Path) -> str:
    """How to recover from a store at ``path`` that cannot be used (it is never written to)."""
    return (
        f"it is never overwritten: move it aside (mv {path} {path}.broken) to start a new "
        "store, or restore it from a backup"
    )


def check_store_file(path: Path) -> None:
    """Refuse a file that cannot be a store before SQLite touches it (a zero-length file
    would otherwise be taken for an empty store, and a foreign one overwritten)."""
    if not path.is_file():
        raise StoreError(f"result store {path} is not a file")
    size = path.stat().st_size
    if size == 0:
        raise StoreError(
            f"result store {path} is empty (0 bytes): truncated, or not a store; "
            f"{recovery_hint(path)}"
        )
    with path.open("rb") as fh:
        header = fh.read(len(SQLITE_HEADER))
    if header != SQLITE_HEADER:
        raise StoreError(
            f"{path} is not an SQLite database (damaged, or another kind of file); "
            f"{recovery_hint(path)}"
        )


# What SQLite says when the file, not the place it is in, is at fault.
_DAMAGED = ("malformed", "not a database", "Could not decode")


class StoreConnection:
    """A ``sqlite3`` connection whose errors are :class:`StoreError` naming the file (also
    those met while fetching rows, e.g. text that is not UTF-8 in a damaged page)."""

    def __init__(self, conn: sqlite3.Connection, path: Path) -> None:
        self.conn = conn
        self.path = path

    def error(self, exc: Exception) -> StoreError | StoreWriteError:
        text = " ".join(str(exc).split())[:200]
        operational = isinstance(exc, sqlite3.OperationalError)
        if operational and not any(m in text for m in _DAMAGED):
            # locked, read-only, out of disk: the file is not at fault
            return StoreWriteError(f"result store {self.path}: {text}")
        return StoreError(
            f"result store {self.path} is damaged ({text}); {recovery_hint(self.path)}"
        )

    def execute(self, sql: str, args: tuple | list = ()) -> StoreCursor:
        try:
            return StoreCursor(self.conn.execute(sql, args), self)
        except (sqlite3.DatabaseError, UnicodeDecodeError) as exc:
            raise self.error(exc) from None

    def close(self) -> None:
        self.conn.close()


class StoreCursor:
    """The rows of one statement, fetched under :class:`StoreConnection`'s error handling."""

    def __init__(self, cursor: sqlite3.Cursor, conn: StoreConnection) -> None:
        self.cursor = cursor
        self.conn = conn
        self.lastrowid = cursor.lastrowid

    def fetchone(self) -> Any:
        try:
            return self.cursor.fetchone()
        except (sqlite3.DatabaseError, UnicodeDecodeError) as exc:
            raise self.conn.error(exc) from None

    def fetchall(self) -> list[Any]:
        try:
            return self.cursor.fetchall()
        except (sqlite3.DatabaseError, UnicodeDecodeError) as exc:
            raise self.conn.error(exc) from None


@contextmanager
def lock_results_dir(out: str | Path) -> Iterator[Path]:
    """Hold an advisory lock on a results directory for as long as the block runs.

    ``rpcl bench`` takes it before opening the store, so a second ``rpcl bench`` on the
    same ``--out`` refuses at once, naming the process that holds it. The lock is an
    ``flock`` on the directory itself, so it goes with the process (a killed session never
    leaves it held); the holder's PID is written to ``<out>/.rpcl-bench.pid`` while it
    holds the lock, and the file is removed when it lets go.

    Parameters
    ----------
    out
        The results directory (created if missing).

    Returns
    -------
    Iterator[Path]
        The PID file, while the lock is held.

    Raises
    ------
    StoreError
        Another process holds the lock.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pid_file = out / PID_NAME
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield pid_file
        return
    fd = os.open(out, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                holder = pid_file.read_text().strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise StoreError(
                f"results directory {out} is in use by another rpcl bench (PID {holder}); "
                "wait for it to finish or stop it, or use another --out"
            ) from None
        pid_file.write_text(f"{os.getpid()}\n")
        try:
            yield pid_file
        finally:
            pid_file.unlink(missing_ok=True)
    finally:
        os.close(fd)
