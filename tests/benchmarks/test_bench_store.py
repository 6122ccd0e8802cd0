"""The SQLite result store: atomic cell writes, skip of finished cells, latest records."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks.store import Evaluation, ResultStore


def _ev(scores, which="final"):
    scores = np.asarray(scores, dtype=float)
    return Evaluation(
        which=which,
        initial_states="abc",
        scores=scores,
        lengths=scores.astype(int),
        success=scores > 0,
        summary={"score_mean": float(scores.mean()), "higher_is_better": True},
    )


KEY = ("cartpole", "rpcl", "default", 0, "h1")


def test_roundtrip_and_skip(tmp_path):
    with ResultStore(tmp_path) as store:
        assert store.done_keys() == set()
        store.write_cell(
            key=KEY,
            cell_id="c0",
            kind="train",
            status="done",
            cell={"robot": "cartpole"},
            evaluations=[_ev([1.0, 2.0, 3.0]), _ev([3.0, 3.0, 3.0], "best")],
            train={"episodes": 5},
            wall_time_s=1.5,
        )
        store.write_cell(
            key=(*KEY[:3], 1, "h1"),
            cell_id="c1",
            kind="train",
            status="failed",
            cell={},
            error="Traceback ...\nRuntimeError: boom",
        )
    with ResultStore(tmp_path / "results.sqlite") as store:  # reopened: persisted
        assert store.done_keys() == {KEY}
        assert store.status((*KEY[:3], 1, "h1")) == "failed"
        (rec,) = store.records(status="done")
        assert rec.train == {"episodes": 5} and rec.wall_time_s == 1.5
        assert set(rec.evaluations) == {"final", "best"}
        np.testing.assert_array_equal(rec.final.scores, [1.0, 2.0, 3.0])
        assert rec.final.success.dtype == bool
        (failed,) = store.records(status="failed")
        assert "boom" in failed.error and failed.evaluations == {}


def test_write_is_all_or_nothing(tmp_path, monkeypatch):
    """A failure half-way through a cell's write leaves neither its row nor its scores."""
    store = ResultStore(tmp_path)
    bad = _ev([1.0])
    bad.summary = {"x": object()}  # not JSON: fails after the cell row was inserted
    with pytest.raises(TypeError):
        store.write_cell(
            key=KEY,
            cell_id="c0",
            kind="train",
            status="done",
            cell={},
            evaluations=[_ev([1.0], "best"), bad],
        )
    assert store.records() == []
    rows = store._conn.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    assert rows == 0
    with pytest.raises(ValueError, match="needs at least one evaluation"):
        store.write_cell(key=KEY, cell_id="c0", kind="train", status="done", cell={})
    store.close()


def test_rerun_replaces_and_latest(tmp_path):
    store = ResultStore(tmp_path)
    store.write_cell(key=KEY, cell_id="c", kind="train", status="failed", cell={}, error="x")
    store.write_cell(
        key=KEY, cell_id="c", kind="train", status="done", cell={}, evaluations=[_ev([5.0])]
    )
    assert store.done_keys() == {KEY}
    assert len(store.records()) == 1  # replaced, not duplicated
    newer = (*KEY[:4], "h2")  # same cell, newer code
    store.write_cell(
        key=newer, cell_id="c", kind="train", status="done", cell={}, evaluations=[_ev([7.0])]
    )
    latest = store.latest()
    assert latest[KEY[:4]].hash == "h2"
    store.set_meta("notes", ["a"])
    assert store.get_meta("notes") == ["a"]
    sid = store.begin_session(
        suite="t",
        suite_text="",
        command="rpcl bench",
        backend="local",
        workers=1,
        source_hash="s",
        machine={"cpu_count": 2},
        cells_total=1,
    )
    store.end_session(sid, "complete", 1, 0)
    (s,) = store.sessions()
    assert s["status"] == "complete" and s["machine"] == {"cpu_count": 2}
    assert json.loads(json.dumps(s))  # plain data
    store.close()


# -- the failure kind the worker stores ------------------------------------------------------
LEGACY_DIVERGED = (
    "Traceback (most recent call last):\n  ...\nrobots.base.RobotError: training diverged at "
    "episode 7: critic loss is not finite (inf); no checkpoint had been written yet\n"
)


def _failed(store, key, error, failure=None):
    store.write_cell(
        key=key,
        cell_id="-".join(map(str, key[:4])),
        kind="train",
        status="failed",
        cell={},
        error=error,
        failure=failure,
    )


def test_divergence_is_the_stored_failure_kind_not_the_traceback(tmp_path):
    """A failed cell diverged when its worker said so: a traceback that mentions "training
    diverged" (say, in a message it quotes) does not make a crash a divergence, and a
    divergence needs no such text."""
    diverged = ("cartpole", "rpcl", "a", 0, "h")
    crashed = ("cartpole", "rpcl", "b", 0, "h")
    with ResultStore(tmp_path) as store:
        reason = "at episode 3: actor loss is not finite (nan)"
        _failed(store, diverged, "RuntimeError", {"kind": "diverged", "reason": reason})
        _failed(store, crashed, LEGACY_DIVERGED, {"kind": "crashed"})
        assert store.diverged_keys() == {diverged}
    with ResultStore(tmp_path, readonly=True) as store:
        recs = {r.key: r for r in store.records(status="failed")}
    assert recs[diverged].divergence == reason
    assert recs[diverged].failure == {"kind": "diverged", "reason": reason}
    assert recs[crashed].divergence is None


def _drop_failure_column(path):
    """Make ``path`` a store as written before ``cells.failure_json`` existed."""
    import sqlite3

    conn = sqlite3.connect(path)
    conn.execute("ALTER TABLE cells DROP COLUMN failure_json")
    conn.commit()
    conn.close()


def test_a_store_from_before_the_failure_kind_reads_as_before(tmp_path):
    """A failed record without the failure kind is read from its traceback, as before; the
    store opens read-only unchanged, and opening it for writing adds the column."""
    key = ("cartpole", "rpcl", "paper-literal", 0, "h")
    with ResultStore(tmp_path) as store:
        _failed(store, key, LEGACY_DIVERGED)
        _failed(store, ("cartpole", "rpcl", "x", 0, "h"), "RuntimeError: boom")
    path = tmp_path / "results.sqlite"
    _drop_failure_column(path)
    with ResultStore(tmp_path, readonly=True) as store:
        assert "failure_json" not in store._cell_columns()
        recs = {r.key: r for r in store.records(status="failed")}
        assert store.diverged_keys() == {key}
    assert recs[key].failure is None
    assert recs[key].divergence == "at episode 7: critic loss is not finite (inf)"
    assert recs[("cartpole", "rpcl", "x", 0, "h")].divergence is None
    with ResultStore(tmp_path) as store:
        assert "failure_json" in store._cell_columns()
        assert store.diverged_keys() == {key}  # the old row still reads from its traceback


def test_the_worker_marks_a_divergence_where_it_catches_it():
    """``benchmarks.cell.failure_of``: a ``train_run`` error raised from the learner's
    NonFiniteError is a divergence with train_run's reason; anything else a crash."""
    from benchmarks.cell import failure_of
    from robots import RobotError
    from rpcl.actor_critic import NonFiniteError

    try:
        try:
            raise NonFiniteError("actor loss is not finite (nan)")
        except NonFiniteError as exc:
            raise RobotError(
                "training diverged at episode 12: actor loss is not finite (nan); the last "
                "good checkpoint is kept in run/checkpoint.pt"
            ) from exc
    except RobotError as exc:
        diverged = failure_of(exc)
    assert diverged == {
        "kind": "diverged",
        "reason": "at episode 12: actor loss is not finite (nan)",
    }
    assert failure_of(RuntimeError("training diverged, says the text")) == {"kind": "crashed"}
