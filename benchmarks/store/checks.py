"""The check of every record of an existing store, made whenever one is opened.

One rule for ``rpcl bench``, ``rpcl bench check`` and the report: a store whose records do
not have their shapes (a column of the wrong type, JSON that does not decode or decodes to
the wrong shape, a ``meta`` row that is not what the runner writes) is refused by all of
them in the same one line, before anything is written to it, so a refused store is left as
it was (no session row added, no cell re-run under a seed stored as text).

Each table's columns are listed with what they hold; a column a store does not have (an
older schema version) is not checked.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from benchmarks.store.files import StoreConnection, StoreError, recovery_hint
from rpcl.schema import MAX_DEPTH, SchemaError, check_value, dataclass_types, nesting_depth

Check = Callable[[Any], str | None]  # why a column's value is wrong, or None


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _text(v: Any) -> str | None:
    return None if isinstance(v, str) else f"is {_what(v)}, not text"


def _integer(v: Any) -> str | None:
    return None if _is_int(v) else f"is {_what(v)}, not an integer"


def _number(v: Any) -> str | None:
    return None if _is_number(v) else f"is {_what(v)}, not a number"


def _optional(check: Check) -> Check:
    return lambda v: None if v is None else check(v)


class _Json:
    """A text column holding JSON of ``shape`` (``nullable``: or NULL)."""

    def __init__(self, shape: Check, nullable: bool = False) -> None:
        self.shape = shape
        self.nullable = nullable

    def read(self, v: Any) -> tuple[Any, str | None]:
        """``(decoded value, why it is wrong or None)``."""
        if v is None and self.nullable:
            return None, None
        if not isinstance(v, str):
            return None, f"is {_what(v)}, not JSON text"
        try:
            value = json.loads(v)
        except (ValueError, RecursionError):
            return None, "is not JSON"
        why = self.shape(value)
        # A list of scalars (the shape said so) nests one level: the depth of the others.
        if why is None and not _flat(value) and nesting_depth(value) > MAX_DEPTH:
            return None, f"nests more than {MAX_DEPTH} levels deep"
        return value, why


def _flat(value: Any) -> bool:
    """A list whose first item is a scalar (then, by its shape, all are)."""
    return isinstance(value, list) and (not value or not isinstance(value[0], list | dict))


def _json(shape: Check) -> _Json:
    return _Json(shape)


def _optional_json(shape: Check) -> _Json:
    return _Json(shape, nullable=True)


def _table(v: Any) -> str | None:
    return None if isinstance(v, dict) else f"holds {_what(v)}, not a JSON object"


def _list_of(kinds: tuple[type, ...], what: str) -> Check:
    """A list whose items are of exactly these types (``bool`` is no number here)."""
    allowed = set(kinds)

    def check(v: Any) -> str | None:
        if not isinstance(v, list):
            return f"holds {_what(v)}, not a list of {what}"
        if set(map(type, v)) <= allowed:  # one pass at C speed: stores hold ~10**7 scores
            return None
        i, x = next((i, x) for i, x in enumerate(v) if type(x) not in allowed)
        return f"item {i + 1} is {_what(x)}, not one of {what}"

    return check


def _fields(types: Callable[[], dict[str, Any]]) -> Check:
    """A JSON object whose keys that ``types()`` lists hold values of their types (a type,
    or a :data:`Check`); other keys, from older or newer code, are not read here."""

    def check(v: Any) -> str | None:
        if not isinstance(v, dict):
            return f"holds {_what(v)}, not a JSON object"
        known = types()
        for key, value in v.items():
            if key not in known:
                continue
            kind = known[key]
            if isinstance(kind, _Nested):
                why = kind.check(value)
            else:
                try:
                    check_value(value, kind)
                    why = None
                except SchemaError as exc:
                    why = str(exc)
            if why is not None:
                return f"key {key!r}: {why}"
        return None

    return check


@dataclass(frozen=True)
class _Nested:
    """A value checked by a :data:`Check` of its own (a table inside a table)."""

    check: Check


@cache
def _cell_types() -> dict[str, Any]:
    """What a cell's definition holds (:class:`benchmarks.suite.Cell`): its fields, and in
    ``config`` (the resolved configuration) each known hyper-parameter of its type."""
    from benchmarks.suite.model import Cell
    from rpcl.config import config_types

    return {**dataclass_types(Cell), "config": _Nested(_fields(config_types))}


def _worker_types() -> dict[str, Any]:
    return {"cpu_time_s": float | None, "source_hash": str}


def _suite_meta(v: Any) -> str | None:
    if not isinstance(v, dict):
        return f"holds {_what(v)}, not a JSON object"
    for key in ("name", "source", "text"):
        if not isinstance(v.get(key), str):
            return f"has no text {key!r}"
    return None


def _expected_keys(v: Any) -> str | None:
    """A list of keys ``[robot, method, variant, seed, hash]``."""
    if not isinstance(v, list):
        return f"holds {_what(v)}, not a list of keys"
    for i, k in enumerate(v):
        if not (
            isinstance(k, list)
            and len(k) == 5
            and all(isinstance(x, str) for x in (*k[:3], k[4]))
            and _is_int(k[3])
        ):
            return f"item {i + 1} is {_what(k)}, not a key [robot, method, variant, seed, hash]"
    return None


_TEXT, _INT, _NUMBER = _text, _integer, _number
_KEY = {"robot": _TEXT, "method": _TEXT, "variant": _TEXT, "seed": _INT, "hash": _TEXT}
_NUMBERS = _json(_list_of((int, float), "numbers"))
COLUMNS: dict[str, dict[str, Check | _Json]] = {
    "cells": {
        **_KEY,
        "cell_id": _TEXT,
        "kind": _TEXT,
        "status": _TEXT,
        "cell_json": _json(_fields(_cell_types)),
        "train_json": _optional_json(_table),
        "worker_json": _optional_json(_fields(_worker_types)),
        "error": _optional(_TEXT),
        "failure_json": _optional_json(_table),
        "run_dir": _optional(_TEXT),
        "wall_time_s": _optional(_NUMBER),
        "finished_at": _NUMBER,
        "session": _optional(_INT),
    },
    "evaluations": {
        **_KEY,
        "which": _TEXT,
        "n": _INT,
        "initial_states": _TEXT,
        "scores": _NUMBERS,
        "lengths": _json(_list_of((int,), "integers")),
        "success": _json(_list_of((bool,), "true or false")),
        "summary_json": _json(_table),
    },
    "snapshots": {
        **_KEY,
        "episode": _INT,
        "n": _INT,
        "initial_states": _TEXT,
        "score_mean": _NUMBER,
        "score_std": _NUMBER,
        "score_median": _NUMBER,
        "success_rate": _optional(_NUMBER),
        "scores": _NUMBERS,
        "summary_json": _json(_table),
    },
    "sessions": {
        "id": _INT,
        "started_at": _NUMBER,
        "finished_at": _optional(_NUMBER),
        "status": _TEXT,
        "suite": _TEXT,
        "suite_text": _TEXT,
        "command": _TEXT,
        "backend": _TEXT,
        "workers": _optional(_INT),
        "source_hash": _TEXT,
        "machine_json": _json(_table),
        "cells_total": _optional(_INT),
        "cells_run": _optional(_INT),
        "cells_failed": _optional(_INT),
    },
}
# The meta rows the runner writes (others are not read): JSON of these shapes.
META: dict[str, _Json] = {
    "suite": _json(_suite_meta),
    "notes": _json(_list_of((str,), "strings")),
    "expected_keys": _json(_expected_keys),
}


def check_records(conn: StoreConnection, path: Path, tables: set[str]) -> None:
    """Refuse the store at ``path`` if any record does not have its shape.

    Parameters
    ----------
    conn
        The open connection (read-only or not: nothing is written).
    path
        The store file, for the message.
    tables
        The tables the file has (an older version lacks some).

    Raises
    ------
    StoreError
        The first damaged record: table, row, column and what is wrong, and how to recover.
    """

    def refuse(where: str, why: str) -> None:
        raise StoreError(
            f"result store {path} holds a damaged record ({where} {why}); {recovery_hint(path)}"
        )

    for table, columns in COLUMNS.items():
        if table not in tables:
            continue
        rows = conn.execute(f"SELECT rowid AS _row, * FROM {table}").fetchall()
        for row in rows:
            names = row.keys()
            decoded: dict[str, Any] = {}
            for column, check in columns.items():
                if column not in names:
                    continue
                if isinstance(check, _Json):
                    decoded[column], why = check.read(row[column])
                else:
                    why = check(row[column])
                if why is not None:
                    refuse(f"{table} row {row['_row']}: {column}", why)
            if table == "evaluations":
                held = {len(decoded[c]) for c in ("scores", "lengths", "success")}
                if held != {row["n"]}:
                    what = f"scores, lengths and success hold {sorted(held)} values"
                    refuse(f"evaluations row {row['_row']}:", f"n = {row['n']} but the {what}")
    for row in conn.execute("SELECT key, value FROM meta").fetchall():
        check = META.get(row["key"]) if isinstance(row["key"], str) else None
        if check is not None and (why := check.read(row["value"])[1]) is not None:
            refuse(f"meta {row['key']!r}:", why)


def _what(v: Any) -> str:
    """A value as a message names it: ``the text 'abc'``, ``a list``, ``null``."""
    if v is None:
        return "null"
    if isinstance(v, str):
        return f"the text {_short(v)}"
    if isinstance(v, bytes):
        return "a blob"
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    if isinstance(v, bool | int | float):
        return repr(v)
    return f"a {type(v).__name__}"


def _short(text: str, width: int = 30) -> str:
    r = repr(text)
    return r if len(r) <= width else r[: width - 4] + "...'"
