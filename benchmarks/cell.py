"""One cell, inside its worker process: train and evaluate it, and return its complete result.

:func:`run_cell` is what every backend runs (:mod:`benchmarks.backends`): it sets one
thread for torch and BLAS (so the same seeds give the same numbers on every backend), holds
an exclusive lock on the cell's run directory, sends the process's output to its
``worker.log``, and returns plain data (it crosses process boundaries). An exception is
returned as ``status = "failed"`` with its traceback; a training that diverged (a
non-finite loss or parameter, :class:`rpcl.actor_critic.NonFiniteError`) is marked so in
the result's ``failure`` (``{"kind": "diverged", "reason": ...}``) at the point where it is
caught, and the store keeps that mark."""

from __future__ import annotations

import contextlib
import csv
import fnmatch
import os
import platform
import resource
import socket
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from benchmarks.store import EARLY_STOP, Evaluation, Snapshot, divergence
from benchmarks.suite import Cell, source_hash
from rpcl.actor_critic import NonFiniteError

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
    cpu_started = cpu_seconds()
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
        worker["cpu_time_s"] = round(cpu_seconds() - cpu_started, 2)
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
    except Exception as exc:
        worker["cpu_time_s"] = round(cpu_seconds() - cpu_started, 2)
        return {
            "status": "failed",
            "failure": failure_of(exc),
            "evaluations": [],
            "train": None,
            "worker": worker,
            "error": traceback.format_exc(),
            "wall_time_s": time.time() - started,
        }


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and its waited-for children so far: a cell's
    cost on a dedicated core, which its wall time overstates on a shared machine."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def failure_of(exc: BaseException) -> dict[str, str]:
    """What kind of failure ``exc`` is, for the store: ``{"kind": "diverged", "reason": ...}``
    when training diverged, else ``{"kind": "crashed"}``.

    ``rpcl.train.train_run`` raises a :class:`robots.RobotError` ``from`` the learner's
    :class:`rpcl.actor_critic.NonFiniteError` when a loss or a parameter becomes non-finite;
    the reason is that error's own message (``"training diverged at episode N: <what>;
    <where the last good checkpoint is>"``) without the checkpoint clause, the same text
    :func:`benchmarks.store.divergence` finds in a traceback of an older store.
    """
    if isinstance(exc.__cause__, NonFiniteError):
        return {"kind": "diverged", "reason": divergence(str(exc)) or "non-finite values"}
    return {"kind": "crashed"}


def _execute(cell: Cell, run_dir: Path) -> tuple[list[Evaluation], dict[str, Any] | None]:
    from robots import load_task
    from rpcl.evaluation import evaluate

    task = load_task(cell.robot)
    if cell.kind == "demonstrator":
        from controllers import load_demonstrator

        policy = load_demonstrator(cell.demonstrator, task)
        result = evaluate(task, policy, cell.eval_states, policy_name=cell.method)
        return [_evaluation("final", result)], None

    from rpcl.checkpoint import CHECKPOINT_NAME, load_policy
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
    # "final": the checkpoint at the end of training, the one checkpoint a run keeps
    # (its snapshots are evaluated below, as snapshots).
    final_path = run_dir / CHECKPOINT_NAME
    result = evaluate(
        task, load_policy(final_path, task), cell.eval_states, policy_name=f"{cell.method}:final"
    )
    evaluations = [_evaluation("final", result)]
    summary = {k: v for k, v in summary.items() if k != "config"}
    summary.update(curve_summary(run_dir / "curve.csv"))
    summary["validation"] = validation_score(task, load_policy(final_path, task))
    t0 = time.perf_counter()
    snapshots = evaluate_snapshots(task, run_dir, cell, evaluations[0])
    summary["snapshots_evaluated"] = len(snapshots)
    summary["snapshot_eval_s"] = round(time.perf_counter() - t0, 2)
    summary["_snapshots"] = snapshots  # taken out by run_cell
    if cell.early_stop:
        t0 = time.perf_counter()
        known = {final_path: summary["validation"]}  # the final policy, scored above
        try:
            evaluations.append(evaluate_early_stop(task, run_dir, cell, evaluations[0], known))
        except Exception:  # the final result stands; the report names the missing choice
            summary["early_stop_error"] = traceback.format_exc(limit=-2)
            print(f"early stopping failed:\n{summary['early_stop_error']}", file=sys.stderr)
        summary["early_stop_s"] = round(time.perf_counter() - t0, 2)
    return evaluations, summary


VALIDATION_STATES = 200


def validation_score(task: Any, policy: Any, n: int = VALIDATION_STATES) -> dict[str, Any]:
    """A policy on ``n`` validation states (``Task.validation_states``: the training
    distribution on a stream of their own). Configurations are chosen by the final
    policy's (``python -m benchmarks.select``) and early-stopped policies by every
    candidate's (:func:`choose_on_validation`), never by the evaluation set."""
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


def snapshot_files(run_dir: Path) -> list[tuple[int, Path]]:
    """A run's policy snapshots ``(episode, path)`` in episode order (empty without any)."""
    folder = run_dir / SNAPSHOT_DIR
    return sorted(
        (ep, p) for p in folder.glob("episode-*.pt") if (ep := snapshot_episode(p)) is not None
    )


EARLY_STOP_RULE = "max validation success, then mean score (task direction), then earlier"


def candidates(run_dir: Path) -> list[tuple[int | None, Path]]:
    """The run's snapshots in episode order, then its final checkpoint (episode None)."""
    from robots import RobotError
    from rpcl.checkpoint import CHECKPOINT_NAME

    found: list[tuple[int | None, Path]] = list(snapshot_files(run_dir))
    final = run_dir / CHECKPOINT_NAME
    if not found and not final.exists():
        raise RobotError(f"{run_dir}: no snapshots and no {CHECKPOINT_NAME}: not a run directory")
    return [*found, *([(None, final)] if final.exists() else [])]


def choose_on_validation(
    task: Any, run_dir: Path, known: dict[Path, dict[str, Any]] | None = None
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Early stopping on validation states: score every candidate of ``run_dir``
    (:func:`candidates`) with :func:`validation_score` and pick one by
    :data:`EARLY_STOP_RULE`. ``known`` maps a candidate's path to its
    :func:`validation_score` already computed (a cell's final checkpoint), which is then
    not rolled out again.

    The rule: the highest validation success rate, then the better mean validation score
    in the task's direction, then the earlier candidate (the final checkpoint is the
    last). Only validation states are read here: the evaluation set never enters the
    choice (the experimenter's model selection, outside the learner).

    Returns
    -------
    scored, chosen
        Every candidate's ``{"episode", "path", "order", "n", "score_mean",
        "success_rate"}`` in candidate order (episode None: the final checkpoint), and
        the chosen one of them.
    """
    from rpcl.checkpoint import load_policy

    sign = 1.0 if task.higher_is_better else -1.0
    scored = []
    known = {Path(p).resolve(): v for p, v in (known or {}).items()}
    for order, (episode, path) in enumerate(candidates(run_dir)):
        v = known.get(path.resolve()) or validation_score(task, load_policy(path, task))
        scored.append({"episode": episode, "path": str(path), "order": order, **v})
    best = max(scored, key=lambda c: (c["success_rate"], sign * c["score_mean"], -c["order"]))
    return scored, best


def evaluate_early_stop(
    task: Any,
    run_dir: Path,
    cell: Cell,
    final: Evaluation,
    known: dict[Path, dict[str, Any]] | None = None,
) -> Evaluation:
    """The early-stopped policy of a run: chosen on validation states
    (:func:`choose_on_validation`), then evaluated on the same first ``eval_states``
    evaluation states as the final policy (``which = "early-stop"``; the final policy's
    evaluation is reused when the final checkpoint is chosen). ``known``: validation
    scores already computed, as :func:`choose_on_validation` takes them.

    Its summary holds the choice: the rule, the chosen episode (None: the final
    checkpoint) and file, and every candidate's validation score (files relative to the
    run directory).
    """
    from rpcl.checkpoint import load_policy
    from rpcl.evaluation import evaluate

    scored, best = choose_on_validation(task, run_dir, known)

    def rel(path: str) -> str:
        p = Path(path)
        return str(p.relative_to(run_dir)) if p.is_relative_to(run_dir) else str(p)

    if best["episode"] is None:
        ev = Evaluation(
            EARLY_STOP,
            final.initial_states,
            final.scores,
            final.lengths,
            final.success,
            {**final.summary, "policy": f"{cell.method}:{EARLY_STOP}"},
        )
    else:
        policy = load_policy(Path(best["path"]), task)
        name = f"{cell.method}:{EARLY_STOP}"
        result = evaluate(task, policy, cell.eval_states, policy_name=name)
        if result.initial_states != final.initial_states:
            raise RuntimeError(f"{best['path']} was evaluated on other states than final")
        ev = _evaluation(EARLY_STOP, result)
    ev.summary["early_stop"] = {
        "rule": EARLY_STOP_RULE,
        "chosen_episode": best["episode"],
        "chosen_file": rel(best["path"]),
        "final_episode": cell.episodes,
        "validation": [
            {
                "episode": c["episode"],
                "file": rel(c["path"]),
                "n": c["n"],
                "score_mean": c["score_mean"],
                "success_rate": c["success_rate"],
            }
            for c in scored
        ],
    }
    return ev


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
    from rpcl.checkpoint import CHECKPOINT_NAME, load_checkpoint, load_policy
    from rpcl.evaluation import evaluate

    paths = snapshot_files(run_dir)
    if not paths:
        return []
    final_state = load_checkpoint(run_dir / CHECKPOINT_NAME)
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


def run_cell_on_ray(payload: dict[str, Any]) -> dict[str, Any]:
    """Ray task body: the same :func:`run_cell`."""
    os.environ["OMP_NUM_THREADS"] = "1"
    return run_cell(payload)
