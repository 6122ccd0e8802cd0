"""The worker process's plumbing, around a cell (:func:`benchmarks.cell.run_cell`): one thread,
death with the parent, an exclusive lock on the run directory, the process's output sent to
the cell's ``worker.log``, its CPU time, and the fault injection the tests use."""

from __future__ import annotations

import contextlib
import fnmatch
import os
import resource
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

FAULT_ENV = "RPCL_BENCH_FAULT"  # fault injection for tests: "crash:<glob>" or "raise:<glob>"
WORKER_LOG = "worker.log"


def _watch_parent(parent: int, interval: float = 0.5) -> None:
    """Exit this worker as soon as its parent (the suite) is gone."""

    def watch() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent:
                os._exit(3)

    threading.Thread(target=watch, name="rpcl-bench-parent-watch", daemon=True).start()


def worker_init(parent: int | None = None) -> None:
    """Initializer of local pool workers: one thread, and die with the parent."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if parent is not None:
        _watch_parent(parent)


@contextlib.contextmanager
def run_dir_lock(run_dir: Path) -> Iterator[None]:
    """Exclusive ``flock`` on the run directory (waits for an orphan still holding it)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    fh = (run_dir / ".lock").open("a")
    try:
        try:
            import fcntl

            fcntl.flock(fh, fcntl.LOCK_EX)
        except ImportError:  # not POSIX: no lock
            pass
        yield
    finally:
        fh.close()


@contextlib.contextmanager
def redirect_output(path: Path) -> Iterator[None]:
    """Send this process's stdout/stderr (fd 1 and 2) to ``path`` while a cell runs."""
    import faulthandler

    sys.stdout.flush()
    sys.stderr.flush()
    log = path.open("a")
    saved = [os.dup(1), os.dup(2)]
    os.dup2(log.fileno(), 1)
    os.dup2(log.fileno(), 2)
    faulthandler.enable(file=log)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        faulthandler.disable()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        log.close()


def inject_fault(cell_id: str) -> None:
    spec = os.environ.get(FAULT_ENV, "")
    for item in filter(None, spec.split(";")):
        action, _, pattern = item.partition(":")
        if fnmatch.fnmatch(cell_id, pattern):
            if action == "crash":
                os._exit(86)
            if action == "raise":
                raise RuntimeError(f"fault injected by {FAULT_ENV} for {cell_id}")
            if action == "sleep":
                time.sleep(3600)


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and its waited-for children so far: a cell's
    cost on a dedicated core, which its wall time overstates on a shared machine."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime
