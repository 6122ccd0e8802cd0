"""The result store under faults: damaged, foreign and empty files are refused and kept;
read-only commands change nothing; one ``rpcl bench`` per results directory; a killed
session is recognised on restart."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.report import main as report_main
from benchmarks.store import STORE_NAME, ResultStore, StoreError, lock_results_dir
from tests.helpers import REPO_ROOT, fake_store, tiny_suite, write_reference

TINY_SUITE = tiny_suite()


def _snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with the SHA-256 of its bytes (and its mtime)."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        + f"@{p.stat().st_mtime_ns}"
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _good_store(out: Path) -> Path:
    fake_store(out, [np.full(10, 1000.0), np.full(10, 1000.0)])
    return out / STORE_NAME


def _garbage_header(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[:16] = b"this is not sql!"
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2 + 100])


def _damage_pages(path: Path) -> None:
    data = bytearray(path.read_bytes())
    for i in range(4096, len(data), 4096):  # every page after the first: scribbled over
        data[i + 8 : i + 200] = os.urandom(192)
    path.write_bytes(bytes(data))


def _zero(path: Path) -> None:
    path.write_bytes(b"")


def _foreign(path: Path) -> None:
    path.unlink()
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE photos (name TEXT)")
        conn.execute("INSERT INTO photos VALUES ('cat.jpg')")


def _sql(statement: str):
    """A damage made with SQL: the file stays a sound SQLite database, a record does not
    have its shape (well-formed JSON of the wrong shape too)."""

    def damage(path: Path) -> None:
        conn = sqlite3.connect(path)
        with conn:
            conn.execute(
                "INSERT INTO sessions (started_at, status, suite, suite_text, command, backend, "
                "source_hash, machine_json) VALUES (1.0, 'complete', 't', '', 'c', 'local', "
                "'s', '{}')"
            )
            conn.execute(statement)
        conn.close()  # the write-ahead log checkpointed into the file and removed

    return damage


RECORD_DAMAGE = {
    "cell_json {": "update cells set cell_json='{'",
    "cell_json [1,2]": "update cells set cell_json='[1,2]'",
    "scores x": "update evaluations set scores='x'",
    "scores of text": """update evaluations set scores='["a","b"]'""",
    "scores too few": "update evaluations set scores='[1.0]'",
    "cell config 5": """update cells set cell_json='{"config": 5}'""",
    "cell gammas 5": """update cells set cell_json='{"config": {"gammas": 5}}'""",
    "cell demonstrator 5": """update cells set cell_json='{"demonstrator": 5}'""",
    "worker cpu_time_s x": """update cells set worker_json='{"cpu_time_s": "x"}'""",
    "seed abc": "update cells set seed='abc' where cell_id='rpcl0'",
    "machine_json {": "update sessions set machine_json='{'",
    "finished_at yesterday": "update cells set finished_at='yesterday'",
    "cell_id not UTF-8": "update cells set cell_id=CAST(X'FFFE' AS TEXT)",
    "deep JSON": "update cells set cell_json='" + "[" * 100_000 + "]" * 100_000 + "'",
    "meta suite [1]": "insert or replace into meta values ('suite', '[1]')",
    "meta notes 5": "insert or replace into meta values ('notes', '5')",
    "meta expected_keys 5": "insert or replace into meta values ('expected_keys', '5')",
    "meta expected_keys [[1]]": "insert or replace into meta values ('expected_keys', '[[1]]')",
}

DAMAGE = {
    **{case: (_sql(sql), "damaged") for case, sql in RECORD_DAMAGE.items()},
    "garbage header": (_garbage_header, "not an SQLite database"),
    "truncated": (_truncate, "damaged"),
    "damaged pages": (_damage_pages, "damaged"),
    "zero length": (_zero, "is empty (0 bytes)"),
    "foreign": (_foreign, "not an rpcl-bench result store"),
}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_a_bad_store_is_refused_by_every_command_and_never_changed(tmp_path, run_cli, capsys, case):
    damage, message = DAMAGE[case]
    out = tmp_path / "results"
    store = _good_store(out)
    damage(store)
    before = _snapshot(out)
    suite = tmp_path / "tiny.toml"
    suite.write_text(TINY_SUITE)
    ref = write_reference(tmp_path)

    for argv in (
        ["bench", "--preset", suite, "--out", out, "--workers", "1"],
        ["bench", "check", "--against", ref, "--out", out],
    ):
        rc, stdout, err = run_cli(*argv)
        assert rc == 2, (argv, stdout, err)
        assert message in err and str(store) in err and "mv " in err, err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    from benchmarks.select import main as select_main

    for reader in (
        lambda: report_main([str(out), "--no-figures"]),
        lambda: select_main([str(out)]),
    ):
        capsys.readouterr()
        assert reader() == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    assert _snapshot(out) == before  # nothing overwritten, nothing added


def test_read_only_commands_never_change_the_store(tmp_path, run_cli):
    out = tmp_path / "results"
    _good_store(out)
    with ResultStore(out) as s:  # as a finished bench leaves it (schema, WAL, sessions)
        s.end_session(s.begin_session(**_session()), "complete", 0, 0)
    store_before = _snapshot(out)
    rc, stdout, err = run_cli(
        "bench", "check", "--against", write_reference(tmp_path), "--out", out
    )
    assert rc == 0, stdout + err
    assert _snapshot(out) == store_before  # not a byte, not a file more
    assert report_main([str(out), "--no-figures"]) == 0
    from benchmarks.select import validation_rows

    validation_rows(out)
    after = _snapshot(out)
    assert after[STORE_NAME] == store_before[STORE_NAME]
    assert not any(name.startswith(STORE_NAME + "-") for name in after)  # no -wal / -shm
    with pytest.raises(StoreError, match="no result store"):
        ResultStore(tmp_path / "nothing", readonly=True)
    assert not (tmp_path / "nothing").exists()
    with ResultStore(out, readonly=True) as s, pytest.raises(StoreError, match="read-only"):
        s.set_meta("x", 1)


def _session() -> dict:
    return {
        "suite": "t",
        "suite_text": "",
        "command": "rpcl bench",
        "backend": "local",
        "workers": 1,
        "source_hash": "s",
        "machine": {},
        "cells_total": 1,
    }


def test_a_second_bench_on_the_same_out_refuses_naming_the_holder(tmp_path, run_cli):
    out = tmp_path / "results"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from benchmarks.store import lock_results_dir\n"
            "with lock_results_dir(sys.argv[1]):\n"
            "    print('locked', flush=True); time.sleep(60)",
            str(out),
        ],
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        suite = tmp_path / "tiny.toml"
        suite.write_text(TINY_SUITE)
        rc, _, err = run_cli("bench", "--preset", suite, "--out", out, "--workers", "1")
        assert rc == 2 and f"in use by another rpcl bench (PID {holder.pid})" in err
        assert sorted(p.name for p in out.iterdir()) == [".rpcl-bench.pid"]  # the holder's
    finally:
        holder.kill()
        holder.wait()
    with lock_results_dir(out):  # the lock went with the killed process
        pass


def test_a_killed_session_is_recognised_on_restart(tmp_path, run_cli):
    out = tmp_path / "results"
    with ResultStore(out) as s:  # a session that stored one result, then was killed
        sid = s.begin_session(**_session())
        started = s.sessions()[0]["started_at"]
        time.sleep(0.05)
        s.heartbeat(sid, 1, 0)
    suite = tmp_path / "tiny.toml"
    suite.write_text(TINY_SUITE)
    rc, _, err = run_cli("bench", "--preset", suite, "--out", out, "--workers", "1")
    assert rc == 0, err
    assert f"session {sid} (started" in err and "was killed mid-run after 1 stored cell" in err
    with ResultStore(out, readonly=True) as s:
        first, second = s.sessions()
    assert first["status"] == "killed" and first["finished_at"] > started
    assert second["status"] == "complete"
    assert not (out / ".rpcl-bench.pid").exists()


@pytest.fixture(scope="module")
def good_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("good")
    with ResultStore(_good_store(out)) as s:
        s.end_session(s.begin_session(**_session()), "complete", 0, 0)
    return out / STORE_NAME


@settings(max_examples=300)
@given(
    cut=st.integers(0, 40_000),
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(1, 255)), max_size=6),
)
def test_fuzz_damaged_store_bytes(tmp_path, good_store, cut, flips):
    good = good_store.read_bytes()
    data = bytearray(good[: max(0, len(good) - cut)])
    for pos, xor in flips:
        if data:
            data[pos % len(data)] ^= xor
    path = tmp_path / "fuzz" / STORE_NAME
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(bytes(data))
    try:
        with ResultStore(path, readonly=True) as s:
            s.records()
            s.sessions()
            s.get_meta("schema_version")
            s.done_keys()
    except StoreError:
        pass
    assert path.read_bytes() == bytes(data)  # a reader never changes it


def test_a_reader_sees_the_results_of_a_bench_still_running(tmp_path):
    out = tmp_path / "results"
    writer = ResultStore(out)  # as a running rpcl bench holds it: the write-ahead log open
    try:
        writer.set_meta("notes", ["first"])
        assert (out / (STORE_NAME + "-wal")).exists()
        with ResultStore(out, readonly=True) as reader:
            assert reader.get_meta("notes") == ["first"]
        writer.set_meta("notes", ["second"])  # the reader never held it up
    finally:
        writer.close()
    with ResultStore(out, readonly=True) as reader:
        assert reader.get_meta("notes") == ["second"]


# -- a full disk: a new store is created atomically, a failed write is exit 1 ---------------
def test_a_store_whose_creation_fails_leaves_nothing_and_is_created_next_time(
    tmp_path, run_cli, monkeypatch
):
    import benchmarks.store.database as database

    real = database._write_schema

    def full(conn, columns):  # the disk fills after the first tables are written
        conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(database, "_write_schema", full)
    out = tmp_path / "results"
    suite = tmp_path / "tiny.toml"
    suite.write_text(TINY_SUITE)
    rc, _, err = run_cli("bench", "--preset", suite, "--out", out, "--workers", "1")
    assert rc == 1, err  # not the input's fault (README, "Exit status")
    assert f"cannot create result store {out / STORE_NAME}: database or disk is full" in err
    assert len(err.strip().splitlines()) == 1
    assert list(out.iterdir()) == []  # no half-created store, no .new beside it
    monkeypatch.setattr(database, "_write_schema", real)
    with ResultStore(out) as s:  # the space freed: a new store, never "a foreign one"
        assert s.records() == []


def test_a_failed_write_rolls_back_and_is_exit_1(tmp_path):
    from benchmarks.store import StoreWriteError

    out = tmp_path / "results"
    _good_store(out)
    with ResultStore(out) as s:
        before = [r.key for r in s.records()]
        s._conn.conn.execute("PRAGMA max_page_count = 1")  # a disk with no page left
        with pytest.raises(StoreWriteError, match="database or disk is full"):
            s.write_cell(key=("cartpole", "rpcl", "default", 9, "h"), cell_id="x",
                         kind="train", status="failed", cell={"x": "y" * 100_000},
                         error="e")  # fmt: skip
        assert isinstance(StoreWriteError("x"), OSError)  # the CLI's exit 1
        assert [r.key for r in s.records()] == before
    with ResultStore(out, readonly=True) as s:  # still a store, with what it held
        assert [r.key for r in s.records()] == before


def _tmpfs(path: Path) -> bool:
    """Mount a 2 MB tmpfs at ``path`` (root only); False where that is not possible."""
    path.mkdir()
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(path)],
                          capture_output=True).returncode == 0  # fmt: skip


def test_a_full_tmpfs_is_exit_1_and_the_store_is_never_refused_after(tmp_path, run_cli):
    disk = tmp_path / "disk"
    if not _tmpfs(disk):
        pytest.skip("needs root to mount a tmpfs (the simulated tests above need nothing)")
    try:
        suite = tmp_path / "tiny.toml"
        suite.write_text(TINY_SUITE)
        free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
        (disk / "fill").write_bytes(b"\0" * (free - 40_000))  # ~40 KB left
        out = disk / "results"
        rc, _, err = run_cli("bench", "--preset", suite, "--out", out, "--workers", "1")
        assert rc == 1 and "database or disk is full" in err, err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert not [p for p in disk.rglob("*") if p.name.endswith((".tmp", ".new"))]
        (disk / "fill").unlink()
        rc, _, err = run_cli("bench", "--preset", suite, "--out", out, "--workers", "1")
        assert rc == 0, err
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def test_a_report_that_cannot_be_written_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    import errno

    out = tmp_path / "results"
    _good_store(out)
    real = Path.write_text

    def full(self, *args, **kwargs):
        if self.name.startswith("report.md"):
            real(self, "partial")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    capsys.readouterr()
    assert report_main([str(out), "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert f"cannot write {out / 'report.md'}: No space left on device" in err
    assert len(err.strip().splitlines()) == 1
    assert not list(out.rglob("*.tmp")) and not (out / "report.md").exists()


def test_a_reference_that_cannot_be_written_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    import errno

    from benchmarks.reference import main as reference_main

    out = tmp_path / "results"
    _good_store(out)
    real = Path.write_text

    def full(self, *args, **kwargs):
        real(self, "partial")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_text", full)
    capsys.readouterr()
    assert reference_main([str(out), "--out", str(tmp_path / "ref.toml")]) == 1
    err = capsys.readouterr().err
    assert f"cannot write {tmp_path / 'ref.toml'}: No space left on device" in err
    assert len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no .tmp, no ref.toml


# Well-formed JSON (and plain values) of any shape in a column: the report and the check
# either work or refuse the store in one line; never a traceback.
_RECORD_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**30), 10**30) | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(
        st.sampled_from(["config", "demonstrator", "gammas", "higher_is_better", "kind",
                         "reason", "validation", "cpu_time_s", "episodes", "early_stop",
                         "score_mean", "aliases", "seed", "x"]), inner, max_size=3),
    max_leaves=6,
)  # fmt: skip
_COLUMNS = [("cells", "cell_json"), ("cells", "train_json"), ("cells", "worker_json"),
            ("cells", "failure_json"), ("evaluations", "summary_json"),
            ("cells", "status"), ("cells", "error"), ("cells", "wall_time_s"),
            ("cells", "session"), ("evaluations", "which")]  # fmt: skip


@settings(max_examples=80, deadline=timedelta(seconds=10))
@given(column=st.sampled_from(_COLUMNS), value=_RECORD_JSON, as_text=st.booleans())
def test_fuzz_record_shapes(tmp_path, good_store, column, value, as_text):
    from benchmarks.check import check

    out = tmp_path / "fuzz-shapes"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir()
    shutil.copy(good_store, out / STORE_NAME)
    table, col = column
    written = json.dumps(value) if as_text or isinstance(value, list | dict) else value
    conn = sqlite3.connect(out / STORE_NAME)
    try:
        conn.execute("PRAGMA ignore_check_constraints = ON")
        with conn:
            conn.execute(f"UPDATE {table} SET {col} = ? WHERE rowid = 1", (written,))
    except (sqlite3.Error, OverflowError):  # NOT NULL, or an integer beyond SQLite's
        return
    finally:
        conn.close()
    try:
        from benchmarks.report import write_report

        write_report(out, figures=False)
        check(out, write_reference(tmp_path))
    except StoreError as exc:
        assert "\n" not in str(exc) and str(out / STORE_NAME) in str(exc)
