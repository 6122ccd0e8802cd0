"""Throughput of the paired evaluation against raw batched ``mj_step`` on the same model.

::

    python -m benchmarks.eval_throughput [--robot cartpole] [--episodes 1000] [--policy lqr]

Times :func:`rpcl.evaluation.evaluate` of a demonstrator on the fixed evaluation set
(``episodes`` states x up to ``time_limit`` control steps), then steps the *same* replicated
``MjModel`` (one model holding ``episodes`` copies) with ``frame_skip`` physics substeps
for the same number of control steps, without a policy, observations or bookkeeping. The
ratio ``evaluation steps/s ÷ raw steps/s`` is the fraction of the simulator's speed the
harness keeps. Both run in one process, interleaved ``--repeats`` times, and the best time
of each is used (on a shared machine the best run is the least disturbed one); every run's
time is reported too. Not a test: numbers depend on the machine.

For a robot without a MuJoCo model (MountainCar wraps gymnasium), "raw" is the task's own
``step`` with a fixed action: the harness overhead is then measured against the simulator
it actually wraps.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from controllers import demonstrators_for, load_demonstrator
from robots import EVALUATION_SIZE, Task, load_task
from robots.mujoco_task import MujocoSimulator, MujocoTask
from rpcl.evaluation import evaluate


def raw_throughput(task: Task, batch_size: int, control_steps: int) -> dict[str, float]:
    """Step ``batch_size`` copies for ``control_steps`` control periods with no policy.

    Parameters
    ----------
    task
        The task; for a :class:`MujocoTask`, its replicated model is stepped with
        ``mj_step(model, data, frame_skip)`` and a zero control.
    batch_size
        Copies in the batch (the evaluation's number of episodes).
    control_steps
        Control periods to simulate.

    Returns
    -------
    dict
        ``wall_time_s``, ``control_steps`` (summed over copies) and ``steps_per_s``.
    """
    states = task.evaluation_states(batch_size)
    sim = task.make_simulator(batch_size)  # the same cached replicated model evaluate uses
    sim.set_state(states)
    if isinstance(task, MujocoTask) and isinstance(sim, MujocoSimulator):
        model, data, nsub = sim.model, sim.data, task.frame_skip
        data.ctrl[:] = 0.0
        start = time.perf_counter()
        for _ in range(control_steps):
            mujoco.mj_step(model, data, nsub)
        wall = time.perf_counter() - start
    else:
        action = task.null_action(batch_size)
        start = time.perf_counter()
        for _ in range(control_steps):
            task.step(sim, action)
        wall = time.perf_counter() - start
    total = batch_size * control_steps
    return {"wall_time_s": wall, "control_steps": total, "steps_per_s": total / wall}


def measure(
    robot: str = "cartpole",
    episodes: int = EVALUATION_SIZE,
    policy: str | None = None,
    repeats: int = 3,
) -> dict[str, Any]:
    """Time the paired evaluation and the raw simulator; return the figures.

    Parameters
    ----------
    robot
        Task id (``cartpole``, ``cartpole-continuous``, ...).
    episodes
        Initial states of the fixed set (and copies in the batch).
    policy
        Demonstrator name; default the robot's ``lqr`` where it has one, else its first.
    repeats
        Interleaved repetitions of both timings; the best of each is used.

    Returns
    -------
    dict
        Evaluation and raw wall times and step rates, and their ratio.
    """
    task = load_task(robot)
    if policy is None:
        names = demonstrators_for(task.name, task.variant)
        if not names:
            raise SystemExit(f"no demonstrator drives {robot}")
        policy = "lqr" if "lqr" in names else names[0]
    demonstrator = load_demonstrator(policy, task)
    task.make_simulator(episodes)  # compile the replicated model once, outside both timings
    evaluate(task, demonstrator, min(episodes, 8))  # warm-up (imports, caches)

    eval_times, raw_times = [], []
    for _ in range(max(1, repeats)):
        result = evaluate(task, demonstrator, episodes, policy_name=policy)
        eval_times.append(result.wall_time)
        per_copy = int(np.max(result.lengths))  # the batch steps until its last episode ends
        raw = raw_throughput(task, episodes, per_copy)
        raw_times.append(raw["wall_time_s"])
    eval_wall, raw_wall = min(eval_times), min(raw_times)
    eval_steps = int(np.sum(result.lengths))
    eval_rate = eval_steps / eval_wall
    raw_rate = raw["control_steps"] / raw_wall
    # The batch keeps stepping frozen rows of finished episodes: counting them too compares
    # like with like (both numbers then count copies x batch steps).
    batch_rate = episodes * per_copy / eval_wall
    return {
        "robot": task.task_id,
        "policy": policy,
        "episodes": episodes,
        "initial_states": result.initial_states,
        "score_mean": float(np.mean(result.scores)),
        "eval_wall_time_s": eval_wall,
        "eval_wall_times_s": eval_times,
        "eval_env_steps": eval_steps,
        "eval_steps_per_s": eval_rate,
        "eval_batch_steps_per_s": batch_rate,
        "raw_wall_time_s": raw_wall,
        "raw_wall_times_s": raw_times,
        "raw_control_steps": raw["control_steps"],
        "raw_steps_per_s": raw_rate,
        "ratio": eval_rate / raw_rate,
        "ratio_batch": batch_rate / raw_rate,
        "frame_skip": getattr(task, "frame_skip", None),
        "mujoco_version": mujoco.__version__,
        "numpy_version": np.__version__,
        "machine": platform.machine(),
        "python": platform.python_version(),
    }


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Command line: measure, print the figures (and JSON), return them."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.eval_throughput")
    parser.add_argument("--robot", default="cartpole")
    parser.add_argument("--episodes", type=int, default=EVALUATION_SIZE)
    parser.add_argument("--policy", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print only the JSON record")
    args = parser.parse_args(argv)
    figures = measure(args.robot, args.episodes, args.policy, args.repeats)
    if args.json:
        print(json.dumps(figures, indent=1))
        return figures
    f = figures
    print(f"robot / policy     {f['robot']} / {f['policy']}, {f['episodes']} initial states")
    print(
        f"evaluation         {f['eval_wall_time_s']:.3f} s, {f['eval_env_steps']} env steps, "
        f"{f['eval_steps_per_s']:,.0f} steps/s"
    )
    substeps = f"x{f['frame_skip']} mj_step substeps" if f["frame_skip"] else "task.step"
    print(
        f"raw                {f['raw_wall_time_s']:.3f} s, {f['raw_control_steps']} control "
        f"steps ({substeps}), {f['raw_steps_per_s']:,.0f} steps/s"
    )
    print(f"ratio              {f['ratio']:.3f}  (batch steps incl. finished rows: "
          f"{f['ratio_batch']:.3f})")  # fmt: skip
    print(json.dumps(figures))
    return figures


if __name__ == "__main__":
    main()
