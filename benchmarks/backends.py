"""Backends that run jobs (cells with their keys and run directories) in worker processes.

``local`` (default)
    A :class:`concurrent.futures.ProcessPoolExecutor` with the *spawn* context and ``W``
    workers; every cell gets a fresh process (``max_tasks_per_child=1``). A worker process
    that dies (a segfault, the out-of-memory killer) breaks the pool; the cells that were in
    flight are then re-run one at a time, so the one that kills its process is identified
    and returned as failed with the tail of its log, and the others complete.
``ray``
    ``ray.init()`` on this machine (``num_cpus=W``), or the cluster at ``--address`` /
    ``RAY_ADDRESS``; one task per cell. Run directories must then be on a file system
    every node sees.

Both call the same :func:`benchmarks.cell.run_cell`."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import os
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.cell import run_cell, run_cell_on_ray
from benchmarks.store import (
    Key,
)
from benchmarks.suite import Cell
from benchmarks.worker import WORKER_LOG, worker_init


@dataclass
class Job:
    """A cell with its key and run directory, as handed to a worker."""

    cell: Cell
    key: Key
    run_dir: Path
    source_hash: str = ""  # the package source the key was computed with
    suspect: bool = False  # was in flight when a worker process died

    def payload(self) -> dict[str, Any]:
        return {"cell": self.cell.to_dict(), "run_dir": str(self.run_dir), "key": list(self.key)}


def _crash_reason(job: Job, exc: BaseException) -> str:
    log = job.run_dir / WORKER_LOG
    tail = ""
    if log.exists():
        lines = log.read_text(errors="replace").splitlines()[-30:]
        tail = "\n".join(lines)
    return (
        f"the worker process running this cell died ({type(exc).__name__}: {exc}); it was "
        "re-run alone and died again, so this cell is the cause (a segfault, os._exit, or "
        "the out-of-memory killer).\n--- tail of " + str(log) + " ---\n" + tail
    )


class Runner:
    """Run jobs on a backend; call ``on_result(job, result)`` as each completes.

    Parameters
    ----------
    backend
        ``"local"`` or ``"ray"``.
    workers
        Concurrent cells.
    address
        Ray cluster address (default: ``RAY_ADDRESS`` or a local Ray).
    """

    def __init__(self, backend: str = "local", workers: int = 1, address: str | None = None):
        if backend not in ("local", "ray"):
            raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
        self.backend = backend
        self.workers = max(1, int(workers))
        self.address = address

    def run(
        self,
        jobs: list[Job],
        on_start: Callable[[Job], None],
        on_result: Callable[[Job, dict[str, Any]], None],
        tick: Callable[[], None] = lambda: None,
    ) -> None:
        if self.backend == "ray":
            self._run_ray(jobs, on_start, on_result, tick)
        else:
            self._run_local(jobs, on_start, on_result, tick)

    # -- local process pool ---------------------------------------------------------------
    def _pool(self, workers: int) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=mp.get_context("spawn"),
            initializer=worker_init,
            initargs=(os.getpid(),),
            max_tasks_per_child=1,
        )

    def _run_local(self, jobs, on_start, on_result, tick) -> None:
        queue: deque[Job] = deque(jobs)
        in_flight: dict[cf.Future, Job] = {}
        pool = self._pool(self.workers)
        try:
            while queue or in_flight:
                # A suspect (in flight when a worker died) runs alone, to find the culprit.
                while queue and len(in_flight) < self.workers:
                    if queue[0].suspect and in_flight:
                        break
                    job = queue.popleft()
                    on_start(job)
                    in_flight[pool.submit(run_cell, job.payload())] = job
                    if job.suspect:
                        break
                done, _ = cf.wait(list(in_flight), timeout=1.0, return_when=cf.FIRST_COMPLETED)
                tick()
                broken = False
                for fut in done:
                    job = in_flight.pop(fut)
                    try:
                        result = fut.result()
                    except cf.process.BrokenProcessPool as exc:
                        broken = True
                        if job.suspect:
                            on_result(job, failed_result(_crash_reason(job, exc)))
                        else:
                            job.suspect = True
                            queue.appendleft(job)
                        continue
                    except Exception:
                        result = failed_result(traceback.format_exc())
                    on_result(job, result)
                if broken:
                    for job in list(in_flight.values()):
                        job.suspect = True
                        queue.appendleft(job)
                    in_flight.clear()
                    pool.shutdown(wait=True, cancel_futures=True)
                    pool = self._pool(self.workers)
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    # -- ray ------------------------------------------------------------------------------
    def _run_ray(self, jobs, on_start, on_result, tick) -> None:
        import ray

        address = self.address or os.environ.get("RAY_ADDRESS")
        started_here = False
        if not ray.is_initialized():
            env = {"env_vars": {"OMP_NUM_THREADS": "1"}}
            if address:
                ray.init(address=address, runtime_env=env, log_to_driver=False)
            else:
                ray.init(
                    num_cpus=self.workers,
                    include_dashboard=False,
                    runtime_env=env,
                    log_to_driver=False,
                )
            started_here = True
        remote = ray.remote(num_cpus=1, max_retries=0)(run_cell_on_ray)
        queue: deque[Job] = deque(jobs)
        in_flight: dict[Any, Job] = {}
        try:
            while queue or in_flight:
                while queue and len(in_flight) < self.workers:
                    job = queue.popleft()
                    on_start(job)
                    in_flight[remote.remote(job.payload())] = job
                ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
                tick()
                for ref in ready:
                    job = in_flight.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # WorkerCrashedError, RayTaskError, ...
                        result = failed_result(
                            f"ray task failed ({type(exc).__name__}): {exc}\n"
                            + traceback.format_exc()
                        )
                    on_result(job, result)
        finally:
            for ref in in_flight:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            if started_here:
                ray.shutdown()


def failed_result(reason: str) -> dict[str, Any]:
    """The result of a cell whose worker could not return one (it died, or the backend
    failed): failed, not diverged, with ``reason`` as its error."""
    return {
        "status": "failed",
        "failure": {"kind": "crashed"},
        "evaluations": [],
        "train": None,
        "worker": None,
        "error": reason,
        "wall_time_s": None,
    }
