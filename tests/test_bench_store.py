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
