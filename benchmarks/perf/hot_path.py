"""The per-step cost of acting, stepping and observing, and the controllers' timings."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from benchmarks.perf.common import registered_robots, timed


# -- hot path -------------------------------------------------------------------------------
def hot_path_figures(steps: int = 20_000, repeats: int = 3) -> dict[str, Any]:
    """Per-step cost of the training roll-out's parts, in units of one raw control period.

    On the cart-pole (B = 1), back to back: raw ``mj_step(frame_skip)``; the learner's
    sampling actor (``NumpyActor.sample`` + ``to_env``); ``CartPole.step``;
    ``observe(get_state())``; whole ``run_episode`` roll-outs; and the same roll-outs
    compiled (:mod:`rpcl.fast`, what training runs where it is available). Best of
    ``repeats``.
    """
    import mujoco

    from robots import load_task
    from rpcl.actor_critic import ActorCritic
    from rpcl.config import default_config
    from rpcl.rollout import run_episode

    task = load_task("cartpole")
    learner = ActorCritic(task, default_config("cartpole", reward_source="env"), seed=0)
    sim = learner.sim
    act = learner._sampling_act(learner.actor)
    s0 = task.sample_initial_states(task.training_rng(0), 1)
    obs = task.observe(s0)
    action = np.array([1])

    def raw() -> int:
        sim.set_state(s0)
        for i in range(steps):
            if i % 200 == 0:
                sim.qpos[:] = s0[:, :2]
            mujoco.mj_step(sim.model, sim.data, task.frame_skip)
        return steps

    def acting() -> int:
        for _ in range(steps):
            act(obs)
        return steps

    def task_step() -> int:
        sim.set_state(s0)
        for i in range(steps):
            if i % 200 == 0:
                sim.qpos[:] = s0[:, :2]
            task.step(sim, action)
        return steps

    def observing() -> int:
        for _ in range(steps):
            task.observe(sim.get_state())
        return steps

    def episodes() -> int:
        done = 0
        rng = task.training_rng(1)
        while done < steps:
            done += run_episode(task, sim, act, task.sample_initial_states(rng, 1)[0]).length
        return done

    parts = {"raw": raw, "acting": acting, "task_step": task_step, "observe": observing,
             "run_episode": episodes}  # fmt: skip
    compiled = learner._compiled_episodes()
    if compiled is not None and compiled.supports(learner.actor):

        def compiled_episodes() -> int:
            done = 0
            rng = task.training_rng(1)
            while done < steps:
                s0 = task.sample_initial_states(rng, 1)[0]
                done += len(compiled.run(learner.actor, learner.rng, s0)["actions"])
            return done

        compiled_episodes()  # numba compiles outside the timing
        parts["compiled_episode"] = compiled_episodes
    best: dict[str, float] = {}
    best_cpu: dict[str, float] = {}
    for _ in range(max(1, repeats)):
        for name, fn in parts.items():
            t, c = time.perf_counter(), time.process_time()
            n = fn()
            us = 1e6 * (time.perf_counter() - t) / n
            cpu_us = 1e6 * (time.process_time() - c) / n
            best[name] = min(best.get(name, float("inf")), us)
            best_cpu[name] = min(best_cpu.get(name, float("inf")), cpu_us)
    raw_us, raw_cpu = best["raw"], max(best_cpu["raw"], 1e-9)
    return {
        "steps": steps,
        "us_per_step": best,
        "in_raw_steps": {k: v / raw_us for k, v in best.items()},
        "cpu_us_per_step": best_cpu,
        "cpu_in_raw_steps": {k: v / raw_cpu for k, v in best_cpu.items()},
        "run_episode_ratio_to_raw": raw_us / best["run_episode"],
    }


# -- control --------------------------------------------------------------------------------
def walker_act_timing(steps: int = 1000) -> dict[str, Any]:
    """``act()`` of the walker gait on one walker (B = 1), every control step of an episode."""
    from controllers import load_demonstrator
    from robots import load_task

    task = load_task("walker")
    gait = load_demonstrator("gait", task)
    sim = task.make_simulator(1)
    sim.set_state(task.evaluation_states(1))
    s = sim.get_state()
    gait.reset(task.observe(s), s)
    times = []
    for _ in range(min(steps, task.time_limit)):
        o = task.observe(s)
        t = time.perf_counter()
        a = gait.act(o, s)
        times.append(time.perf_counter() - t)
        result = task.step(sim, a)
        s = sim.get_state()
        if result.failed[0] or result.reached[0]:
            break
    arr = np.asarray(times)
    period = task.control_period
    return {
        "steps": len(arr),
        "control_period_ms": 1e3 * period,
        "median_ms": 1e3 * float(np.median(arr)),
        "p99_ms": 1e3 * float(np.percentile(arr, 99)),
        "worst_ms": 1e3 * float(arr.max()),
        "median_ratio": float(np.median(arr) / period),
        "worst_ratio": float(arr.max() / period),
    }


def control_figures(mpc_states: int = 5, walker_steps: int = 1000) -> dict[str, Any]:
    """Drone MPC solve times (``benchmarks.mpc_timing``) and walker gait ``act()`` times."""
    registered = registered_robots()
    out: dict[str, Any] = {"skipped": []}
    if "crazyflie" in registered:
        from benchmarks.mpc_timing import mpc_timing

        with timed() as clock:
            out["mpc"] = mpc_timing(mpc_states)
        out["mpc"]["cpu_share"] = clock["cpu_share"]
    else:
        out["skipped"].append("drone MPC: robot 'crazyflie' not registered")
    if "walker" in registered:
        with timed() as clock:
            out["walker_gait"] = walker_act_timing(walker_steps)
        out["walker_gait"]["cpu_share"] = clock["cpu_share"]
    else:
        out["skipped"].append("walker gait: robot 'walker' not registered")
    return out
