"""Run a suite's cells, each in its own process, and store each result as it completes.

Backends
--------
``local`` (default)
    A :class:`concurrent.futures.ProcessPoolExecutor` with the *spawn* context and ``W``
    workers; every cell gets a fresh process (``max_tasks_per_child=1``).
``ray``
    ``ray.init()`` on this machine (``num_cpus=W``), or the cluster at ``--address`` /
    ``RAY_ADDRESS``; one task per cell. Run directories must then be on a file system
    every node sees.

Both call the same :func:`run_cell`, which sets one thread for torch and BLAS, so the same
seeds give the same numbers whichever backend runs them.

Failures
--------
An exception in a cell is caught in the worker and stored with its traceback. A worker
process that dies (a segfault, the out-of-memory killer) breaks the local pool; the cells
that were in flight are then re-run one at a time, so the one that kills its process is
identified and stored as failed with the tail of its log, and the others complete.

Interruption and resume
-----------------------
Only complete results are written (:mod:`benchmarks.store`). A training cell trains in
``<out>/runs/<cell id>-<hash>``; ``train_run`` resumes from the ``checkpoint.pt`` it saves
every ``checkpoint_every_s`` seconds, so a killed suite loses at most that much training per
running cell. Workers watch their parent and exit when it dies, and hold an exclusive lock
on their run directory, so an orphan never trains into the same folder as its restart.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import fnmatch
import importlib.util
import multiprocessing as mp
import os
import platform
import socket
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.store import (
    STORE_NAME,
    Evaluation,
    Key,
    ResultStore,
    Snapshot,
    divergence,
    lock_results_dir,
)
from benchmarks.suite import Cell, source_hash
from robots import RobotError

FAULT_ENV = "RPCL_BENCH_FAULT"  # fault injection for tests: "crash:<glob>" or "raise:<glob>"
WORKER_LOG = "worker.log"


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


@dataclass
class RunStats:
    """What a run did."""

    total: int = 0
    skipped: int = 0
    done: int = 0
    failed: int = 0
    diverged: int = 0  # of the failed: training diverged (a result, see store.divergence)
    wall_time_s: float = 0.0
    interrupted: bool = False
    failures: list[tuple[str, str]] = field(default_factory=list)


# -- inside the worker ----------------------------------------------------------------------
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
def _run_dir_lock(run_dir: Path) -> Iterator[None]:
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
def _redirect_output(path: Path) -> Iterator[None]:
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


def _fault(cell_id: str) -> None:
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


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def _evaluation(which: str, result: Any) -> Evaluation:
    s = result.summary()
    return Evaluation(
        which=which,
        initial_states=result.initial_states,
        scores=result.scores,
        lengths=result.lengths,
        success=result.success,
        summary={
            "policy": result.policy,
            "score_mean": s["score_mean"],
            "score_std": s["score_std"],
            "score_median": s["score_median"],
            "success_rate": s["success_rate"],
            "higher_is_better": s["higher_is_better"],
            "wall_time_s": s["wall_time_s"],
            "env_steps": s["env_steps"],
        },
    )


def curve_summary(path: Path, window: int = 20) -> dict[str, Any]:
    """Best and last smoothed training ``env_score`` of a ``curve.csv`` (information only)."""
    if not path.exists():
        return {}
    with path.open() as fh:
        scores = [float(r["env_score"]) for r in csv.DictReader(fh) if r.get("env_score")]
    if not scores:
        return {}
    import numpy as np

    x = np.asarray(scores)
    w = min(window, len(x))
    smooth = np.convolve(x, np.ones(w) / w, mode="valid")
    return {
        "curve_episodes": len(x),
        "curve_window": w,
        "curve_last_smoothed": float(smooth[-1]),
        "curve_best_smoothed_max": float(smooth.max()),
        "curve_best_smoothed_min": float(smooth.min()),
        "curve_argmax_episode": int(np.argmax(smooth) + w),
        "curve_argmin_episode": int(np.argmin(smooth) + w),
    }


def run_cell(payload: dict[str, Any]) -> dict[str, Any]:
    """Run one cell (in a worker process) and return its complete result.

    Exceptions are caught and returned as ``status="failed"`` with the traceback. The
    result dict holds plain data only (it crosses process boundaries).
    """
    cell = Cell.from_dict(payload["cell"])
    run_dir = Path(payload["run_dir"])
    started = time.time()
    worker = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "python": platform.python_version(),
        "source_hash": source_hash(),
    }
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        with _run_dir_lock(run_dir), _redirect_output(run_dir / WORKER_LOG):
            import torch

            torch.set_num_threads(1)
            _fault(cell.cell_id)
            evaluations, train = _execute(cell, run_dir)
        snapshots = (train or {}).pop("_snapshots", [])
        return {
            "status": "done",
            "evaluations": [e.to_json() for e in evaluations],
            "snapshots": [s.to_json() for s in snapshots],
            "train": train,
            "worker": worker,
            "error": None,
            "wall_time_s": time.time() - started,
        }
    except Exception:
        return {
            "status": "failed",
            "evaluations": [],
            "train": None,
            "worker": worker,
            "error": traceback.format_exc(),
            "wall_time_s": time.time() - started,
        }


def _execute(cell: Cell, run_dir: Path) -> tuple[list[Evaluation], dict[str, Any] | None]:
    from robots import load_task
    from rpcl.evaluation import evaluate

    task = load_task(cell.robot)
    if cell.kind == "demonstrator":
        from controllers import load_demonstrator

        policy = load_demonstrator(cell.demonstrator, task)
        result = evaluate(task, policy, cell.eval_states, policy_name=cell.method)
        return [_evaluation("final", result)], None

    from rpcl.checkpoint import load_policy
    from rpcl.train import train_run

    overrides = _tuples(dict(cell.overrides))
    overrides.pop("episodes", None)
    summary = train_run(
        cell.robot,
        method=cell.method,
        demonstrator=cell.demonstrator,
        seed=cell.seed,
        episodes=cell.episodes,
        overrides=overrides,
        out=run_dir,
        checkpoint_every_s=cell.checkpoint_every_s,
        progress=False,
    )
    evaluations = []
    # "final": the checkpoint at the end of training. Any other checkpoint a trainer keeps
    # (e.g. a best.pt) is evaluated on the same states under its own name.
    checkpoints = {"final": run_dir / "checkpoint.pt"}
    for path in sorted(run_dir.glob("*.pt")):
        if path.name not in ("checkpoint.pt",) and not path.name.endswith(".tmp"):
            checkpoints[path.stem] = path
    for which, path in checkpoints.items():
        policy = load_policy(path, task)
        result = evaluate(task, policy, cell.eval_states, policy_name=f"{cell.method}:{which}")
        evaluations.append(_evaluation(which, result))
    summary = {k: v for k, v in summary.items() if k != "config"}
    summary.update(curve_summary(run_dir / "curve.csv"))
    summary["validation"] = validation_score(task, load_policy(checkpoints["final"], task))
    t0 = time.perf_counter()
    snapshots = evaluate_snapshots(task, run_dir, cell, evaluations[0])
    summary["snapshots_evaluated"] = len(snapshots)
    summary["snapshot_eval_s"] = round(time.perf_counter() - t0, 2)
    summary["_snapshots"] = snapshots  # taken out by run_cell
    return evaluations, summary


VALIDATION_STATES = 200


def validation_score(task: Any, policy: Any, n: int = VALIDATION_STATES) -> dict[str, Any]:
    """The final policy on ``n`` validation states (``Task.validation_states``: the training
    distribution on a stream of their own). Configurations are chosen by this, never by
    the evaluation set (``python -m benchmarks.select``)."""
    from rpcl.evaluation import rollout

    result = rollout(task, policy, task.validation_states(n), policy_name="validation")
    return {
        "n": n,
        "score_mean": float(result.scores.mean()),
        "success_rate": float(result.success.mean()),
    }


SNAPSHOT_DIR = "snapshots"


def snapshot_episode(path: Path) -> int | None:
    """The training episode of ``snapshots/episode-NNNNNN.pt`` (None for other names)."""
    stem = path.stem
    if not stem.startswith("episode-"):
        return None
    try:
        return int(stem[len("episode-") :])
    except ValueError:
        return None


def _same_policy(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two checkpoints' ``learner`` states hold the same policy weights."""
    import torch

    pa, pb = a.get("policy"), b.get("policy")
    if not isinstance(pa, dict) or not isinstance(pb, dict) or pa.keys() != pb.keys():
        return False
    for k in pa:
        x, y = pa[k], pb[k]
        if not (isinstance(x, torch.Tensor) and isinstance(y, torch.Tensor)):
            return False
        if x.shape != y.shape or not torch.equal(x, y):
            return False
    return True


def evaluate_snapshots(task: Any, run_dir: Path, cell: Cell, final: Evaluation) -> list[Snapshot]:
    """Evaluate every policy snapshot of a run on the cell's fixed evaluation states.

    ``rpcl.train.train_run`` saves the policy at 10 evenly spaced episodes in
    ``snapshots/episode-NNNNNN.pt``. Each is evaluated on the same first ``eval_states``
    states of the task's fixed set as the final policy (a diagnostic of stability across
    training: nothing here feeds back into training or picks a policy). A snapshot whose
    policy weights equal the final checkpoint's (the last one, usually) reuses the final
    evaluation instead of running it again.
    """
    from rpcl.checkpoint import load_checkpoint, load_policy
    from rpcl.evaluation import evaluate

    folder = run_dir / SNAPSHOT_DIR
    if not folder.is_dir():
        return []
    paths = sorted(
        (ep, p) for p in folder.glob("episode-*.pt") if (ep := snapshot_episode(p)) is not None
    )
    if not paths:
        return []
    final_state = load_checkpoint(run_dir / "checkpoint.pt")
    final_learner = final_state.get("learner", final_state)
    out = []
    for episode, path in paths:
        start = time.perf_counter()
        state = load_checkpoint(path)
        learner = state.get("learner", state)
        if _same_policy(learner, final_learner):
            scores, success, reused = final.scores, final.success, True
            env_steps = final.summary.get("env_steps")
        else:
            policy = load_policy(path, task)
            name = f"{cell.method}:snapshot-{episode}"
            result = evaluate(task, policy, cell.eval_states, policy_name=name)
            if result.initial_states != final.initial_states:
                raise RuntimeError(f"snapshot {path} was evaluated on other states than final")
            scores, success, reused = result.scores, result.success, False
            env_steps = int(result.lengths.sum())
        out.append(
            Snapshot(
                episode=episode,
                initial_states=final.initial_states,
                scores=scores,
                success=success,
                summary={
                    "file": f"{SNAPSHOT_DIR}/{path.name}",
                    "same_as_final": reused,
                    "env_steps": env_steps,
                    "wall_time_s": round(time.perf_counter() - start, 3),
                },
            )
        )
    return out


def _ray_run_cell(payload: dict[str, Any]) -> dict[str, Any]:
    """Ray task body: the same :func:`run_cell`."""
    os.environ["OMP_NUM_THREADS"] = "1"
    return run_cell(payload)


# -- in the suite process -------------------------------------------------------------------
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
                            on_result(job, _failed(_crash_reason(job, exc)))
                        else:
                            job.suspect = True
                            queue.appendleft(job)
                        continue
                    except Exception:
                        result = _failed(traceback.format_exc())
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
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_run_cell)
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
                        result = _failed(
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


def _failed(reason: str) -> dict[str, Any]:
    return {
        "status": "failed",
        "evaluations": [],
        "train": None,
        "worker": None,
        "error": reason,
        "wall_time_s": None,
    }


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
        run_dir=run_dir,
        wall_time_s=result.get("wall_time_s"),
        session=session,
        snapshots=snapshots,
    )


# -- progress -------------------------------------------------------------------------------
def _fmt_time(seconds: float | None) -> str:
    if seconds is None or seconds != seconds:
        return "?"
    seconds = int(max(0, seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _episodes_done(run_dir: Path) -> int:
    path = run_dir / "curve.csv"
    try:
        with path.open("rb") as fh:
            return max(0, sum(1 for _ in fh) - 1)
    except OSError:
        return 0


class Progress:
    """Live view of a suite: cells done / running / failed, elapsed and remaining time.

    A ``rich`` live table on stderr when it is a terminal; plain lines otherwise (one per
    started and finished cell, and a summary every ``every_s`` seconds).
    """

    DEMO_COST_S = 5.0

    def __init__(
        self,
        jobs: list[Job],
        workers: int,
        skipped: int = 0,
        every_s: float = 60.0,
        hints: dict[str, float] | None = None,
    ):
        self.jobs = jobs
        self.hints = dict(hints or {})  # robot -> seconds per episode (the suite's episode_s)
        self.workers = max(1, workers)
        self.skipped = skipped
        self.every_s = every_s
        self.start = time.time()
        self.running: dict[Key, tuple[Job, float, int]] = {}  # job, started, episodes at start
        self.started_keys: set[Key] = set()
        self.done = 0
        self.failed = 0
        self.rates: dict[str, list[float]] = {}  # robot -> seconds per episode
        self._last_line = 0.0
        self._live = None
        self.tty = sys.stderr.isatty()
        if self.tty:
            try:
                from rich.console import Console
                from rich.live import Live

                self._live = Live(
                    self._render(), console=Console(stderr=True), refresh_per_second=2
                )
                self._live.start()
            except Exception:  # rich missing or unusable: plain lines
                self._live = None
                self.tty = False

    # -- events --------------------------------------------------------------------------
    def started(self, job: Job) -> None:
        self.running[job.key] = (job, time.time(), _episodes_done(job.run_dir))
        self.started_keys.add(job.key)
        if not self.tty:
            self._print(f"start  {job.cell.label}" + ("  (re-run alone)" if job.suspect else ""))
        self.tick()

    def finished(self, job: Job, result: dict[str, Any]) -> None:
        _, t0, ep0 = self.running.pop(job.key, (job, time.time(), 0))
        ok = result.get("status") == "done"
        self.done += ok
        self.failed += not ok
        if ok and job.cell.kind == "train" and job.cell.episodes:
            ran = max(1, job.cell.episodes - ep0)
            self.rates.setdefault(job.cell.robot, []).append((time.time() - t0) / ran)
        if not self.tty:
            what = "done  " if ok else "FAILED"
            extra = ""
            if ok:
                ev = (result.get("evaluations") or [{}])[0]
                mean = (ev.get("summary") or {}).get("score_mean")
                extra = f"  score {mean:.1f}" if mean is not None else ""
            else:
                err = (result.get("error") or "").strip().splitlines()
                extra = f"  {err[-1] if err else ''}"
            self._print(f"{what} {job.cell.label}  {_fmt_time(time.time() - t0)}{extra}")
        self.tick()

    def tick(self) -> None:
        if self._live is not None:
            self._live.update(self._render())
        elif time.time() - self._last_line > self.every_s:
            self._print(self.summary_line())

    def close(self) -> None:
        if self._live is not None:
            self._live.update(self._render())
            self._live.stop()
            self._live = None
        print(self.summary_line(), file=sys.stderr, flush=True)

    # -- estimates -----------------------------------------------------------------------
    def _rate(self, robot: str) -> float | None:
        if self.rates.get(robot):
            return sum(self.rates[robot]) / len(self.rates[robot])
        observed = []
        for job, t0, ep0 in self.running.values():
            if job.cell.robot == robot:
                n = _episodes_done(job.run_dir) - ep0
                if n >= 5:
                    observed.append((time.time() - t0) / n)
        if observed:
            return sum(observed) / len(observed)
        if robot in self.hints:  # the suite's estimate for this robot
            return self.hints[robot]
        # No cell of this robot yet: any robot's rate (finished cells, then running ones).
        every = [r for rs in self.rates.values() for r in rs]
        if not every:
            for job, t0, ep0 in self.running.values():
                n = _episodes_done(job.run_dir) - ep0
                if job.cell.kind == "train" and n >= 5:
                    every.append((time.time() - t0) / n)
        return sum(every) / len(every) if every else None

    def remaining_s(self) -> float | None:
        """Estimated wall time left: remaining episodes x seconds per episode / workers."""
        pending = [j for j in self.jobs if j.key not in self.started_keys]
        work = 0.0
        for job in pending:
            if job.cell.kind != "train":
                work += self.DEMO_COST_S
                continue
            rate = self._rate(job.cell.robot)
            if rate is None:
                return None
            work += rate * max(0, (job.cell.episodes or 0) - _episodes_done(job.run_dir))
        for job, t0, _ in self.running.values():
            if job.cell.kind != "train":
                work += max(0.0, self.DEMO_COST_S - (time.time() - t0))
                continue
            rate = self._rate(job.cell.robot)
            if rate is None:
                return None
            work += rate * max(0, (job.cell.episodes or 0) - _episodes_done(job.run_dir))
        return work / self.workers

    def summary_line(self) -> str:
        total = len(self.jobs)
        return (
            f"[rpcl bench] {self.done + self.failed}/{total} cells finished "
            f"({self.done} done, {self.failed} failed, {len(self.running)} running"
            + (f", {self.skipped} already stored" if self.skipped else "")
            + f"); elapsed {_fmt_time(time.time() - self.start)}, "
            f"remaining ~{_fmt_time(self.remaining_s())}"
        )

    def _print(self, line: str) -> None:
        self._last_line = time.time()
        stamp = time.strftime("%H:%M:%S")
        print(f"{stamp} {line}", file=sys.stderr, flush=True)

    def _render(self) -> Any:
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text

        table = Table(expand=False)
        table.add_column("running cell")
        table.add_column("episodes", justify="right")
        table.add_column("elapsed", justify="right")
        for job, t0, _ in self.running.values():
            eps = job.cell.episodes
            done = _episodes_done(job.run_dir) if eps else 0
            table.add_row(
                job.cell.label, f"{done}/{eps}" if eps else "eval", _fmt_time(time.time() - t0)
            )
        return (
            Group(Text(self.summary_line()), table) if self.running else Text(self.summary_line())
        )


# -- a whole suite --------------------------------------------------------------------------
DEFAULT_EPISODE_S = 0.2  # seconds per training episode when a suite gives no hint


def expected_cost_s(suite: Any, cell: Cell) -> float:
    """Rough seconds of a training cell: E x the robot block's ``episode_s`` hint."""
    from benchmarks.suite import robot_entry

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
    from benchmarks.suite import expand

    out = Path(out)
    # Everything that can refuse the run does so before --out is touched: the suite (every
    # name resolved, every configuration valid), the store's integrity, the lock.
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
    store = ResultStore(out)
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
            stats.diverged += divergence(result.get("error")) is not None
            stats.failures.append((job.cell.label, result.get("error") or ""))
        store.heartbeat(session, stats.done, stats.failed)
        if view:
            view.finished(job, result)

    status = "complete"
    try:
        if todo:
            Runner(backend, workers, address).run(
                todo, on_start, on_result, tick=view.tick if view else lambda: None
            )
    except KeyboardInterrupt:
        stats.interrupted = True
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
    for label, error in stats.failures:
        last = error.strip().splitlines()[-1] if error.strip() else "?"
        reason = divergence(error)
        if reason:
            print(f"[rpcl bench] DIVERGED {label}: {reason}", file=sys.stderr)
        else:
            print(f"[rpcl bench] FAILED {label}: {last}", file=sys.stderr)
    if report:
        from benchmarks.report import write_report

        path = write_report(out, suite=suite)
        print(f"[rpcl bench] report: {path}", file=sys.stderr)
    store.close()
    return stats
