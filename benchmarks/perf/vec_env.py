"""The batched vector environment's speed (:class:`rpcl.vec_env.TaskVecEnv`) against
gymnasium's ``SyncVectorEnv`` of B single environments, and against its limit.

``python -m benchmarks.perf.vec_env [--tasks walker,crazyflie] [--copies 16] [--steps 2000]``
prints, per task, environment steps per second (B × vector steps / wall time, uniform random
actions from one seeded generator, episodes reset copy by copy) of:

* ``TaskVecEnv``: the task's B-copy simulator, one batched step for all copies;
* ``SyncVectorEnv``: gymnasium's vector of B :class:`rpcl.envs.RobotEnv` (one copy each);
* the limit: raw ``mj_step`` of the same B-copy model, ``frame_skip`` physics steps per
  control step, nothing else (no policy, no reward, no observation, no resets);

then the ratios TaskVecEnv / SyncVectorEnv (the target is ≥ 3) and TaskVecEnv / raw.
All three run back to back in one process on the same machine, each after one untimed step
(numba compiles the drone's kernels on first use, ~1-3 s, which is not a step's cost).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import mujoco
import numpy as np

from robots import load_task
from rpcl.envs import RobotEnv
from rpcl.vec_env import TaskVecEnv


def _actions(task, B: int, steps: int) -> np.ndarray:
    spec = task.action_spec
    rng = np.random.default_rng(0)
    if spec.discrete:
        return rng.integers(0, spec.n, size=(steps, B))
    return rng.uniform(spec.low, spec.high, size=(steps, B, *spec.shape)).astype(np.float32)


def measure(task_id: str, B: int = 16, steps: int = 2000) -> dict[str, float]:
    """Environment steps per second of the three (see the module docstring)."""
    task = load_task(task_id)
    actions = _actions(task, B, steps)
    rng = task.training_rng(0)
    vec = TaskVecEnv(task, B, lambda: task.sample_initial_states(rng, 1)[0])
    vec.reset()
    vec.step_async(actions[0])
    vec.step_wait()  # compiles, untimed
    start = time.perf_counter()
    for a in actions:
        vec.step_async(a)
        vec.step_wait()
    ours = B * steps / (time.perf_counter() - start)

    sync = gym.vector.SyncVectorEnv([lambda: RobotEnv(load_task(task_id)) for _ in range(B)])
    sync.reset(seed=0)
    sync.step(actions[0])  # compiles, untimed
    start = time.perf_counter()
    for a in actions:
        sync.step(a)
    theirs = B * steps / (time.perf_counter() - start)

    sim = task.make_simulator(B)
    sim.set_state(task.sample_initial_states(np.random.default_rng(0), B))
    mujoco.mj_step(sim.model, sim.data, task.frame_skip)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(sim.model, sim.data, task.frame_skip)
    raw = B * steps / (time.perf_counter() - start)
    return {
        "task": task_id,
        "copies": B,
        "vector_steps": steps,
        "task_vec_env_steps_per_s": ours,
        "sync_vector_env_steps_per_s": theirs,
        "raw_mj_step_steps_per_s": raw,
        "speedup_vs_sync": ours / theirs,
        "fraction_of_raw": ours / raw,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="walker,crazyflie")
    parser.add_argument("--copies", type=int, default=16)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args(argv)
    print("| task | B | TaskVecEnv steps/s | SyncVectorEnv steps/s | raw mj_step steps/s "
          "| TaskVecEnv / Sync | TaskVecEnv / raw |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for task_id in args.tasks.split(","):
        r = measure(task_id, args.copies, args.steps)
        print(
            f"| {task_id} | {r['copies']} | {r['task_vec_env_steps_per_s']:,.0f} "
            f"| {r['sync_vector_env_steps_per_s']:,.0f} | {r['raw_mj_step_steps_per_s']:,.0f} "
            f"| {r['speedup_vs_sync']:.2f}x | {r['fraction_of_raw']:.2f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
