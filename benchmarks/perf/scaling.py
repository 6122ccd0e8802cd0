"""Suite scaling through the runner's backends, and the memory figures (child processes)."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.backends import Runner
from benchmarks.perf.common import ROOT
from benchmarks.runner import make_jobs
from benchmarks.suite import expand, parse_suite, source_hash

# -- suite scaling --------------------------------------------------------------------------
SCALING_SUITE = """
name = "perf-scaling"
description = "equal cells for the runner's scaling figures (benchmarks.perf)"
seeds = {seeds}
eval_states = {eval_states}
checkpoint_every_s = 3600

[[group]]
methods = ["ac-env"]

[[robot]]
task = "cartpole"
episodes = {episodes}
"""


def _run_backend(jobs: list, backend: str, workers: int) -> dict[str, Any]:
    import multiprocessing

    results: list[dict[str, Any]] = []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    Runner(backend, workers).run(jobs, lambda job: None, lambda job, r: results.append(r))
    wall = time.perf_counter() - start
    for proc in multiprocessing.active_children():  # the pool does not wait: reap workers
        proc.join(60)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU time of the reaped worker processes (local pool). Ray's workers are children of
    # its raylet and are not reaped by this process: not counted.
    child_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    failed = [r.get("error") for r in results if r.get("status") != "done"]
    cell_s = [float(r.get("wall_time_s") or 0.0) for r in results]
    work_s = []  # training + final evaluation inside each cell (their own timers)
    for r in results:
        train = (r.get("train") or {}).get("wall_time_s") or 0.0
        evals = sum((e.get("summary") or {}).get("wall_time_s") or 0.0
                    for e in r.get("evaluations") or [])  # fmt: skip
        work_s.append(float(train) + float(evals))
    n = max(1, len(results))
    return {
        "backend": backend,
        "workers": workers,
        "cells": len(results),
        "failed": len(failed),
        "errors": [e.strip().splitlines()[-1] if e else "?" for e in failed],
        "wall_s": wall,
        "sum_cell_s": sum(cell_s),
        "sum_work_s": sum(work_s),
        # The plain formula (wall − Σ cell time) / cells; with W workers the wall holds
        # W cells at once, so the worker-seconds lost per cell are (W·wall − Σ) / cells.
        "overhead_per_cell_s": (workers * wall - sum(cell_s)) / n,
        "overhead_per_cell_literal_s": (wall - sum(cell_s)) / n,
        # Inside run_cell but outside training and the final evaluation: imports, train_run's
        # set-up, checkpoint loading, and the runner's evaluation of the policy snapshots.
        "in_cell_other_per_cell_s": (sum(cell_s) - sum(work_s)) / n,
        "parallel_efficiency": sum(cell_s) / (workers * wall) if wall > 0 else float("nan"),
        # Cores the workers actually got: their CPU time over the wall time (ideal: W).
        "worker_cpu_s": child_cpu if backend == "local" else None,
        "cores_used": child_cpu / wall if backend == "local" and wall > 0 else None,
    }


def suite_scaling(
    cells: int = 4,
    episodes: int = 100,
    eval_states: int = 100,
    configs: Sequence[tuple[str, int]] = (("local", 1), ("local", 2), ("ray", 2)),
) -> dict[str, Any]:
    """Run ``cells`` equal cells (cart-pole, ac-env, one seed each) through each backend.

    Uses the runner's public pieces (:func:`benchmarks.suite.expand`,
    :func:`benchmarks.runner.make_jobs`, :class:`benchmarks.backends.Runner`); every backend
    gets a fresh output folder, so nothing resumes from another. A cell's compute time is
    the wall time ``run_cell`` reports from inside the worker (imports, training,
    evaluation); the backend overhead is what the worker-seconds hold beyond it (process
    start, pickling, scheduling). Ray is started by the runner with
    ``ray.init(num_cpus=W, include_dashboard=False)``.
    """
    text = SCALING_SUITE.format(
        seeds=list(range(cells)), eval_states=eval_states, episodes=episodes
    )
    expansion = expand(parse_suite(text, source="<perf scaling>"))
    src = source_hash()
    out: dict[str, Any] = {"cells": len(expansion.cells), "episodes": episodes,
                           "eval_states": eval_states, "runs": {}, "skipped": []}  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="rpcl-perf-suite-") as tmp:
        for backend, workers in configs:
            name = f"{backend}-{workers}"
            if backend == "ray":
                try:
                    import ray  # noqa: F401
                except ImportError:
                    out["skipped"].append("ray: not installed")
                    continue
            jobs = make_jobs(expansion.cells, Path(tmp) / name, src)
            try:
                out["runs"][name] = _run_backend(jobs, backend, workers)
            except Exception as exc:  # e.g. Ray cannot start in this container
                out["skipped"].append(f"{name}: {type(exc).__name__}: {exc}")
    runs = out["runs"]
    if "local-1" in runs:
        base = runs["local-1"]["wall_s"]
        for r in runs.values():
            r["speedup_vs_local_1"] = base / r["wall_s"] if r["wall_s"] > 0 else float("nan")
            # The speed-up the cores the workers got allow (other jobs share the machine).
            if r.get("cores_used") and runs["local-1"].get("cores_used"):
                r["speedup_limit_from_cores"] = r["cores_used"] / runs["local-1"]["cores_used"]
    return out


# -- memory ---------------------------------------------------------------------------------
_CHILD_TRAIN = """
import json, resource, sys, tempfile, warnings
warnings.simplefilter("ignore")
from benchmarks.perf.common import vm_status
import controllers, rpcl.train, torch
base = vm_status("VmRSS")
with tempfile.TemporaryDirectory() as tmp:
    rpcl.train.train_run("cartpole", method="rpcl", demonstrator="lqr-paper",
                         episodes={episodes}, out=tmp, progress=False)
print(json.dumps({{"after_imports_kb": base, "vm_hwm_kb": vm_status("VmHWM"),
                  "ru_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""

_CHILD_WORKER = """
import json, os, threading, time, warnings
warnings.simplefilter("ignore")
from pathlib import Path
from benchmarks.perf.common import vm_status
from benchmarks.perf.scaling import SCALING_SUITE
from benchmarks.backends import Runner
from benchmarks.runner import make_jobs
from benchmarks.suite import expand, parse_suite, source_hash
cells = expand(parse_suite(SCALING_SUITE.format(seeds=[0], eval_states={eval_states},
                                                episodes={episodes}))).cells
# A spawned worker starts as a fork of this process: its ru_maxrss counts this process's
# pages at fork time. VmHWM is per address space (reset by exec): poll it for every child.
peaks, done = {{}}, threading.Event()
def watch():
    me = str(os.getpid())
    while not done.is_set():
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                status = Path(f"/proc/{{pid}}/status").read_text()
            except OSError:
                continue
            if f"\\nPPid:\\t{{me}}\\n" in status:
                hwm = vm_status("VmHWM", pid) or 0
                peaks[pid] = max(peaks.get(pid, 0), hwm)
        time.sleep(0.05)
threading.Thread(target=watch, daemon=True).start()
res = []
with __import__("tempfile").TemporaryDirectory() as tmp:
    Runner("local", 1).run(make_jobs(cells, Path(tmp), source_hash()),
                           lambda j: None, lambda j, r: res.append(r))
done.set()
print(json.dumps({{"status": [r["status"] for r in res], "parent_hwm_kb": vm_status("VmHWM"),
                  "worker_hwm_kb": max(peaks.values(), default=None),
                  "poll_interval_s": 0.05}}))
"""


def _child(code: str) -> dict[str, Any]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"memory child failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def inventory_check(n: int = 1000, length: int = 1000, samples: int = 10_000) -> dict[str, Any]:
    """Fill an :class:`rpcl.learner.Inventory` of capacity ``n`` with cart-pole-sized
    trajectories, sample from it ``samples`` times, and check that nothing is copied.

    Identity: every sampled object ``is`` a stored one. Memory (tracemalloc, Python and
    NumPy allocations): the peak extra memory while sampling, against the size of one
    stored trajectory (a ratio below 1 means not even one trajectory was copied), and what
    is still allocated afterwards.
    """
    from rpcl.config import default_config
    from rpcl.learner import Inventory
    from rpcl.rollout import Trajectory

    rng = np.random.default_rng(0)
    inventory = Inventory(n)
    for _ in range(n + n // 10):  # past capacity: the ring overwrites the oldest
        inventory.add(
            Trajectory(
                obs=rng.standard_normal((length + 1, 4)).astype(np.float32),
                actions=rng.integers(0, 2, length),
                env_rewards=np.ones(length, dtype=np.float32),
            )
        )
    one = inventory.items[0]
    traj_bytes = one.obs.nbytes + one.actions.nbytes + one.env_rewards.nbytes
    stored = {id(t) for t in inventory.items}
    per_draw = default_config("cartpole").n_samples
    identical = True
    tracemalloc.start()
    before, _ = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    for i in range(samples):
        draw = inventory.sample(per_draw if i % 2 else 32, rng)
        identical &= all(id(t) in stored for t in draw)
    del draw
    after, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "capacity": n,
        "stored": len(inventory),
        "trajectory_bytes": traj_bytes,
        "inventory_bytes": traj_bytes * len(inventory),
        "samples": samples,
        "sample_sizes": [per_draw, 32],
        "identity": bool(identical),
        "peak_extra_bytes": peak - before,
        "retained_extra_bytes": after - before,
        "peak_extra_in_trajectories": (peak - before) / traj_bytes,
    }


def memory_figures(train_episodes: int = 300, worker_episodes: int = 50,
                   inventory_n: int = 1000, samples: int = 10_000) -> dict[str, Any]:  # fmt: skip
    """Peak resident memory of a training run and of a suite worker (child processes),
    and the inventory check."""
    train = _child(_CHILD_TRAIN.format(episodes=train_episodes))
    worker = _child(_CHILD_WORKER.format(episodes=worker_episodes, eval_states=100))
    return {
        "train": {"episodes": train_episodes, **train},
        "worker": {"episodes": worker_episodes, **worker},
        "inventory": inventory_check(inventory_n, samples=samples),
    }
