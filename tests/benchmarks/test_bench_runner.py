"""The suite runner: a real SIGKILL and resume, crash isolation, Ray = local."""

from __future__ import annotations

import csv
import itertools
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks.results import collect
from benchmarks.runner import run_suite
from benchmarks.store import ResultStore
from benchmarks.suite import parse_suite
from benchmarks.tables import build_tables
from benchmarks.worker import FAULT_ENV
from tests.helpers import tiny_suite


def tiny(episodes: int, eval_states: int = 20) -> str:
    """The runner's test suite: ac-env and the demonstrator on the cart-pole, one seed."""
    return tiny_suite(
        eval_states=eval_states,
        methods=("ac-env",),
        demonstrator="lqr-paper",
        episodes=episodes,
        checkpoint_every_s=0.2,
    )


def _done_count(db: Path) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1) as conn:
            return conn.execute("SELECT COUNT(*) FROM cells WHERE status='done'").fetchone()[0]
    except sqlite3.Error:
        return 0


def _lock_free(lock: Path) -> bool:
    import fcntl

    with lock.open("a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        fcntl.flock(fh, fcntl.LOCK_UN)
        return True


def _bench_until_one_stored(tmp_path: Path, episodes: int):
    """Start `rpcl bench` on :func:`tiny` in its own session; return once the demonstrator
    cell is stored and the training cell has checkpointed: (process, command, env, out,
    run dir, log)."""
    preset = tmp_path / "tiny.toml"
    preset.write_text(tiny(episodes))
    out = tmp_path / "out"
    db = out / "results.sqlite"
    cmd = [sys.executable, "-m", "rpcl.cli", "bench", "--preset", str(preset), "--out", str(out)]
    cmd += ["--workers", "2"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    log = (tmp_path / "first.log").open("w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=log, start_new_session=True)
    deadline = time.time() + 120
    while True:
        if proc.poll() is not None or time.time() > deadline:
            log.close()
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(
                f"the suite did not get there in time: {(tmp_path / 'first.log').read_text()}"
            )
        run_dirs = list((out / "runs").glob("cartpole__ac-env__*"))
        if run_dirs and (run_dirs[0] / "checkpoint.pt").exists() and _done_count(db) >= 1:
            return proc, cmd, env, out, run_dirs[0], log
        time.sleep(0.05)


def _wait_lock_free(run_dir: Path) -> None:
    """The orphaned worker notices its parent is gone and exits, releasing its run dir."""
    deadline = time.time() + 15
    while not _lock_free(run_dir / ".lock"):
        assert time.time() < deadline, "an orphaned worker kept running"
        time.sleep(0.1)


@pytest.mark.slow  # two suite processes
def test_sigkill_then_restart_skips_finished_and_resumes(tmp_path):
    episodes = 200
    proc, cmd, env, out, run_dir, log = _bench_until_one_stored(tmp_path, episodes)
    try:
        os.kill(proc.pid, signal.SIGKILL)  # the suite process only; its workers are orphaned
        proc.wait(10)
    finally:
        log.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    with ResultStore(out) as store:
        before = {r.key: r.finished_at for r in store.records(with_scores=False)}
    assert len(before) == 1, "the training cell finished before the kill: raise episodes"
    _wait_lock_free(run_dir)
    killed_at = sum(1 for _ in (run_dir / "curve.csv").open()) - 1
    assert killed_at < episodes

    second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert "1 already stored" in second.stderr
    with ResultStore(out) as store:
        records = store.records(with_scores=False)
        sessions = store.sessions()
    assert len(records) == 2 and all(r.status == "done" for r in records)
    for r in records:  # the cell finished before the kill was not re-run
        if r.key in before:
            assert r.finished_at == before[r.key]
    assert [s["cells_run"] for s in sessions] == [1, 1]  # the first stored one before the kill
    assert sessions[0]["status"] == "killed"  # recognised as killed by the restart
    assert sessions[0]["finished_at"] > sessions[0]["started_at"]  # its time counts
    assert "was killed mid-run after 1 stored cell" in second.stderr
    train = next(r for r in records if r.kind == "train")
    assert train.train["episodes"] == episodes
    with (out / train.run_dir / "curve.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["episode"]) for r in rows] == list(range(1, episodes + 1))
    # Resumed from the checkpoint, not restarted: the curve's clock starts again mid-way.
    times = [float(r["wall_time_s"]) for r in rows]
    restarts = [i for i, (a, b) in enumerate(itertools.pairwise(times)) if b < a]
    assert len(restarts) == 1 and 0 < restarts[0] + 1 <= killed_at
    assert (out / "report.md").exists()


@pytest.mark.slow  # two suite processes
def test_sigterm_ends_the_session_as_interrupted_exit_143_then_resumes(tmp_path):
    """`kill PID` (a batch scheduler's stop) ends the suite as Ctrl-C does, with 143."""
    proc, cmd, env, out, run_dir, log = _bench_until_one_stored(tmp_path, episodes=200)
    try:
        os.kill(proc.pid, signal.SIGTERM)  # the suite process only, as `kill PID`
        rc = proc.wait(30)
    finally:
        log.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    first = (tmp_path / "first.log").read_text()
    assert rc == 128 + signal.SIGTERM, first
    assert "rpcl bench: interrupted (SIGTERM); run the same command again to resume" in first
    with ResultStore(out) as store:
        assert len(store.records(with_scores=False)) == 1
        assert [s["status"] for s in store.sessions()] == ["interrupted"]
    _wait_lock_free(run_dir)
    second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert "1 already stored" in second.stderr
    with ResultStore(out) as store:
        assert [r.status for r in store.records(with_scores=False)] == ["done", "done"]
        assert [s["status"] for s in store.sessions()] == ["interrupted", "complete"]


def test_crash_and_exception_are_recorded_and_others_finish(tmp_path, monkeypatch):
    suite = parse_suite(
        """
        name = "faults"
        eval_states = 5
        [[robot]]
        task = "cartpole"
        demonstrators = ["lqr", "lqr-paper"]
        [[robot]]
        task = "mountaincar"
        demonstrators = ["energy"]
        """
    )
    monkeypatch.setenv(
        FAULT_ENV, "crash:cartpole__demonstrator-lqr__*;raise:cartpole__demonstrator-lqr-paper__*"
    )
    stats = run_suite(suite, tmp_path, workers=2, report=False, progress=False)
    assert (stats.done, stats.failed) == (1, 2)
    with ResultStore(tmp_path) as store:
        by_method = {r.method: r for r in store.records()}
    assert by_method["demonstrator:energy"].status == "done"
    # each worker records its own CPU time, a cell's cost on a dedicated core
    assert 0 < by_method["demonstrator:energy"].worker["cpu_time_s"] < 600
    assert by_method["demonstrator:lqr-paper"].worker["cpu_time_s"] >= 0
    crashed = by_method["demonstrator:lqr"]
    assert crashed.status == "failed" and "died" in crashed.error
    raised = by_method["demonstrator:lqr-paper"]
    assert raised.status == "failed"
    assert "Traceback" in raised.error and "fault injected" in raised.error


def _table_rows(out: Path) -> list[dict]:
    res = collect(out, reps=100)
    rows = [row for t in build_tables(res) for row in t.csv_rows()]
    return sorted(rows, key=lambda r: (r["table"], r["row"], r["column"]))


@pytest.mark.slow  # starts a Ray cluster
def test_ray_backend_gives_the_same_table_as_local(tmp_path):
    ray = pytest.importorskip("ray")
    suite = parse_suite(tiny(3, eval_states=10))
    run_suite(suite, tmp_path / "local", workers=1, report=False, progress=False)
    try:
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    except Exception as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"ray does not start here: {exc}")
    try:
        stats = run_suite(
            suite, tmp_path / "ray", backend="ray", workers=1, report=False, progress=False
        )
    finally:
        ray.shutdown()
    assert stats.done == 2 and stats.failed == 0
    local, remote = _table_rows(tmp_path / "local"), _table_rows(tmp_path / "ray")
    assert local and local == remote
