"""Run a suite's cells, each in its own process, and store each result as it completes.

This module is the suite process's side: the jobs (cell, store key, run directory), the
session in the store, the order of the cells (training first, longest first), storing each
result in one transaction, the report at the end. What runs the jobs is
:mod:`benchmarks.backends` (a spawn process pool or Ray); what runs inside a worker is
:mod:`benchmarks.cell` (:func:`benchmarks.cell.run_cell`, on every backend); the live view is
:mod:`benchmarks.progress`.

Failures
--------
An exception in a cell is caught in the worker and stored with its traceback and its kind
(a training that diverged is a result, not re-run on resume; anything else is retried on the
next run). A worker process that dies is found by the local backend and stored as failed
with the tail of its log.

Interruption and resume
-----------------------
Only complete results are written (:mod:`benchmarks.store`). A training cell trains in
``<out>/runs/<cell id>-<hash>``; ``train_run`` resumes from the ``checkpoint.pt`` it saves
every ``checkpoint_every_s`` seconds, so a killed suite loses at most that much training per
running cell. Workers watch their parent and exit when it dies, and hold an exclusive lock
on their run directory, so an orphan never trains into the same folder as its restart.
"""

from __future__ import annotations

import importlib.util
import os
import platform
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.backends import Job, Runner
from benchmarks.progress import Progress
from benchmarks.report import write_report
from benchmarks.store import (
    STORE_NAME,
    Evaluation,
    Key,
    ResultStore,
    Snapshot,
    lock_results_dir,
)
from benchmarks.suite import Cell, expand, robot_entry, source_hash
from robots import RobotError


@dataclass
class RunStats:
    """What a run did."""

    total: int = 0
    skipped: int = 0
    done: int = 0
    failed: int = 0
    diverged: int = 0  # of the failed: training diverged (a result, see cell.failure_of)
    wall_time_s: float = 0.0
    interrupted: bool = False
    exit_code: int = 0  # when interrupted: 128 + the signal (130 Ctrl-C, 143 SIGTERM)
    failures: list[tuple[str, str, str | None]] = field(
        default_factory=list
    )  # label, error, why diverged


def machine_info() -> dict[str, Any]:
    """CPU count, platform and package versions (for the report)."""
    from importlib.metadata import PackageNotFoundError, version

    versions = {}
    for pkg in ("rpcl-bench", "numpy", "torch", "mujoco", "gymnasium", "ray", "matplotlib"):
        try:
            versions[pkg] = version(pkg)
        except PackageNotFoundError:
            versions[pkg] = None
    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "python": platform.python_version(),
        "host": socket.gethostname(),
        "versions": versions,
    }


def diverged_reason(result: dict[str, Any]) -> str | None:
    """Why a worker's failed result diverged in training (its ``failure``), or None."""
    failure = result.get("failure") or {}
    return failure.get("reason") if failure.get("kind") == "diverged" else None


def job_key(job: Job, result: dict[str, Any]) -> Key:
    """The store key of a job's result: hashed with the source its worker ran."""
    ran = (result.get("worker") or {}).get("source_hash")
    if not ran or ran == job.source_hash:
        return job.key
    return (*job.key[:4], job.cell.config_hash(ran))


def store_result(
    store: ResultStore, job: Job, result: dict[str, Any], session: int | None, out: Path
) -> None:
    """Write one job's complete result to the store (one transaction).

    The key's hash is that of the source the *worker* ran: if the package changed while
    the suite ran, the result is stored under the code that produced it (and a restart
    with the new code runs the cell again).
    """
    evaluations = [Evaluation.from_json(e) for e in result.get("evaluations") or []]
    snapshots = [Snapshot.from_json(s) for s in result.get("snapshots") or []]
    key = job_key(job, result)
    try:
        run_dir = str(job.run_dir.relative_to(out))
    except ValueError:
        run_dir = str(job.run_dir)
    store.write_cell(
        key=key,
        cell_id=job.cell.cell_id,
        kind=job.cell.kind,
        status=result["status"],
        cell=job.cell.to_dict(),
        evaluations=evaluations,
        train=result.get("train"),
        worker=result.get("worker"),
        error=result.get("error"),
        failure=result.get("failure"),
        run_dir=run_dir,
        wall_time_s=result.get("wall_time_s"),
        session=session,
        snapshots=snapshots,
    )


# -- a whole suite --------------------------------------------------------------------------
DEFAULT_EPISODE_S = 0.2  # seconds per training episode when a suite gives no hint


def expected_cost_s(suite: Any, cell: Cell) -> float:
    """Rough seconds of a training cell: E x the robot block's ``episode_s`` hint."""
    entry = robot_entry(suite, cell.robot) if hasattr(suite, "robots") else None
    per = (entry.episode_s if entry is not None else None) or DEFAULT_EPISODE_S
    return float(cell.episodes or 0) * per


def make_jobs(cells: list[Cell], out: Path, src_hash: str) -> list[Job]:
    """Jobs (cell, store key, run directory) for ``cells`` under ``out``."""
    jobs = []
    for cell in cells:
        h = cell.config_hash(src_hash)
        key = (cell.robot, cell.method, cell.variant, cell.seed, h)
        jobs.append(Job(cell, key, out / "runs" / f"{cell.cell_id}-{h[:8]}", src_hash))
    return jobs


def run_suite(
    suite: Any,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    command: str = "",
    report: bool = True,
    progress: bool = True,
) -> RunStats:
    """Run every cell of ``suite`` not yet stored in ``out``; store results; write the report.

    Parameters
    ----------
    suite
        A :class:`benchmarks.suite.Suite`.
    out
        The output folder (store ``results.sqlite``, ``runs/``, report files).
    backend, workers, address
        See :class:`Runner`. ``workers`` defaults to the suite's, else the CPU count.
    command
        The command line that started the run (recorded for the report).
    """
    out = Path(out)
    # Everything that can refuse the run does so before --out is touched: the suite (every
    # name resolved, every configuration valid), the store's integrity, the lock.
    for place in (out, *out.parents):  # the nearest existing one must be a directory
        if place.exists():
            if not place.is_dir():
                raise RobotError(
                    f"--out {out}: {place} is a file, not a directory; give a results directory"
                )
            break
    expansion = expand(suite)
    if backend not in ("local", "ray"):
        raise RobotError(f"unknown backend {backend!r}; choose local or ray")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise RobotError("--backend ray needs Ray: pip install 'rpcl-bench[ray]'")
    if (out / STORE_NAME).exists():
        ResultStore(out, readonly=True).close()  # a damaged or foreign store: refused as is
    with lock_results_dir(out):
        return _run_locked(
            suite, out, expansion, backend, workers, address, command, report, progress
        )


def _run_locked(
    suite: Any,
    out: Path,
    expansion: Any,
    backend: str,
    workers: int | None,
    address: str | None,
    command: str,
    report: bool,
    progress: bool,
) -> RunStats:
    """:func:`run_suite` once the results directory is locked."""
    for note in expansion.notes:
        print(f"[rpcl bench] note: {note}", file=sys.stderr)
    src = source_hash()
    jobs = make_jobs(expansion.cells, out, src)
    # Checked in full by run_suite a moment ago (read-only, before the lock was taken).
    store = ResultStore(out, check_records=False)
    # Done cells, and cells whose training diverged (deterministic: a re-run diverges again).
    done_keys = store.done_keys() | store.diverged_keys()
    todo = [j for j in jobs if j.key not in done_keys]
    # Training cells first, longest first (E x the robot's seconds-per-episode hint): the
    # short demonstrator cells fill the gaps at the end.
    todo.sort(key=lambda j: (j.cell.kind != "train", -expected_cost_s(suite, j.cell)))
    workers = int(workers or suite.workers or os.cpu_count() or 1)
    stats = RunStats(total=len(jobs), skipped=len(jobs) - len(todo))
    store.set_meta("suite", {"name": suite.name, "source": suite.source, "text": suite.text})
    store.set_meta("notes", expansion.notes)
    store.set_meta("expected_keys", [list(j.key) for j in jobs])
    for killed in store.mark_killed():
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(killed["started_at"]))
        print(
            f"[rpcl bench] note: session {killed['id']} (started {started}) was killed "
            f"mid-run after {killed['cells_run'] or 0} stored cell(s); its results are kept "
            "and its unfinished cells resume",
            file=sys.stderr,
        )
    session = store.begin_session(
        suite=suite.name,
        suite_text=suite.text,
        command=command,
        backend=backend,
        workers=workers,
        source_hash=src,
        machine=machine_info(),
        cells_total=len(jobs),
    )
    print(
        f"[rpcl bench] suite {suite.name!r}: {len(jobs)} cells, {stats.skipped} already stored, "
        f"{len(todo)} to run on {backend} with {workers} worker(s); results in {out}",
        file=sys.stderr,
    )
    hints = {e.task: e.episode_s for e in suite.robots if e.episode_s} if progress else {}
    view = Progress(todo, workers, skipped=stats.skipped, hints=hints) if progress else None
    start = time.time()

    def on_start(job: Job) -> None:
        if view:
            view.started(job)

    changed: list[str] = []

    def on_result(job: Job, result: dict[str, Any]) -> None:
        store_result(store, job, result, session, out)
        if job_key(job, result) != job.key:
            changed.append(job.cell.label)
        if result["status"] == "done":
            stats.done += 1
        else:
            stats.failed += 1
            reason = diverged_reason(result)
            stats.diverged += reason is not None
            stats.failures.append((job.cell.label, result.get("error") or "", reason))
        store.heartbeat(session, stats.done, stats.failed)
        if view:
            view.finished(job, result)

    status = "complete"
    try:
        if todo:
            Runner(backend, workers, address).run(
                todo, on_start, on_result, tick=view.tick if view else lambda: None
            )
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM as rpcl.signals.Interrupted
        stats.interrupted = True
        stats.exit_code = getattr(exc, "exit_code", 130)
        status = "interrupted"
    except BaseException:
        status = "error"  # the runner itself failed (not a cell): never "complete"
        raise
    finally:
        if view:
            view.close()
        stats.wall_time_s = time.time() - start
        if status == "complete" and stats.failed:
            status = "complete-with-failures"
        store.end_session(session, status, stats.done, stats.failed)
    if changed:
        note = (
            f"the package source changed while the suite ran: {len(changed)} cell(s) ran on "
            f"other code than {src} and are stored under their own hash (a restart re-runs "
            f"them with the current code): {', '.join(changed)}"
        )
        print(f"[rpcl bench] warning: {note}", file=sys.stderr)
        store.set_meta("notes", [*expansion.notes, note])
    for label, error, reason in stats.failures:
        last = error.strip().splitlines()[-1] if error.strip() else "?"
        if reason:
            print(f"[rpcl bench] DIVERGED {label}: {reason}", file=sys.stderr)
        else:
            print(f"[rpcl bench] FAILED {label}: {last}", file=sys.stderr)
    if report:
        path = write_report(out, suite=suite)
        print(f"[rpcl bench] report: {path}", file=sys.stderr)
    store.close()
    return stats
