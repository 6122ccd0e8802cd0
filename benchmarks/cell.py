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

import csv
import os
import platform
import socket
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from benchmarks.early_stop import evaluate_early_stop
from benchmarks.scoring import stored_evaluation, validation_score
from benchmarks.snapshots import evaluate_snapshots
from benchmarks.store import Evaluation, divergence
from benchmarks.suite import Cell, source_hash
from benchmarks.worker import WORKER_LOG, cpu_seconds, inject_fault, redirect_output, run_dir_lock
from rpcl.actor_critic import NonFiniteError


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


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
        with run_dir_lock(run_dir), redirect_output(run_dir / WORKER_LOG):
            import torch

            torch.set_num_threads(1)
            inject_fault(cell.cell_id)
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
        return [stored_evaluation("final", result)], None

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
    evaluations = [stored_evaluation("final", result)]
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


def run_cell_on_ray(payload: dict[str, Any]) -> dict[str, Any]:
    """Ray task body: the same :func:`run_cell`."""
    os.environ["OMP_NUM_THREADS"] = "1"
    return run_cell(payload)
