"""Performance figures of the harness, each against a limit measured in the same run.

::

    python -m benchmarks.perf [--out DIR] [--quick] [--only eval,training,...]
    rpcl bench --preset perf [--out DIR]

On a shared machine absolute timings move with the load, so every figure is reported with
a *limit* measured back to back in the same process (or the same run), and their ratio:

* **evaluation** — :func:`benchmarks.eval_throughput.measure` (the paired evaluation of a
  demonstrator on the fixed set of 1000 initial states x up to 1000 steps, policy
  included) against raw batched ``mj_step`` on the same replicated model;
* **training** — a cart-pole RPCL run (``train_run('cartpole', method='rpcl',
  demonstrator='lqr-paper')``): environment steps per second against raw single-copy
  ``mj_step`` (``frame_skip`` substeps per control step), and where the time goes (a
  cProfile of a second, identical run, summarised by function group);
* **throughput** — issue 14's targets: RPCL training on the crazyflie (``pi``, the paper's
  279 episodes) and the walker (``gait``, 2000 episodes at K = 200; 30 at K = 20 in quick
  mode), every control step (the learner's and the demonstrator's) per CPU second against
  raw one-copy ``mj_step``, the paper budgets' time, and a 1000-state MountainCar
  evaluation of a learned policy against gymnasium's own environments;
* **hot path** — the per-step cost of acting, ``Task.step`` and observing, each as a
  multiple of one raw ``mj_step`` control period;
* **control** — drone MPC solve times (:func:`benchmarks.mpc_timing.mpc_timing`) and the
  walker gait's ``act()`` time, against their control periods;
* **suite scaling** — equal cells through the runner's local pool (1 and 2 workers) and
  Ray, with speed-up and per-cell backend overhead;
* **memory** — peak resident memory of a training run and of a suite worker (child
  processes), and the inventory's no-copy sampling.

Figures are written to ``perf.json`` and ``perf.md`` in ``--out`` and printed as a table
(figure, value, limit/reference, ratio, target, met?). Not a test: numbers depend on the
machine; ``tests/test_perf_smoke.py`` only checks that the functions run.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import json
import os
import platform
import pstats
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SECTIONS = ("eval", "training", "throughput", "hot_path", "control", "suite", "memory")

# Targets of the "Performance" issue.
EVAL_WALL_TARGET_S = 1.5  # cart-pole: 1000 initial states x up to 1000 steps, LQR included
TRAIN_EPISODES_TARGET = 5000
TRAIN_WALL_TARGET_S = 60.0  # 5000 cart-pole RPCL episodes on one core
MPC_SOLVE_TARGET_MS = 2.0
# Targets of issue 14 ("Training throughput"): every training control step (the learner's
# and the demonstrator's) against raw one-copy physics, and the paper's budgets in time.
THROUGHPUT_TARGET = 0.25  # of raw one-copy mj_step throughput, crazyflie and walker
PAPER_RUNS = {  # robot: (demonstrator, the paper's E, overrides, wall target in s)
    "crazyflie": ("pi", 279, {}, 60.0),
    "walker": ("gait", 2000, {"reward_steps": 200}, 1200.0),
}
MOUNTAINCAR_EVAL_TARGET_S = 0.5  # 1000 evaluation states, a learned policy included

# (task id, demonstrator) of each paired-evaluation figure.
EVAL_ROBOTS = (("cartpole", "lqr"), ("crazyflie", "pi"), ("walker", "gait"))


# -- small helpers ----------------------------------------------------------------------------
@contextlib.contextmanager
def _clock() -> Iterator[dict[str, float]]:
    """Wall and CPU time of a block; ``cpu_share`` < 1 means the process waited for a core."""
    out: dict[str, float] = {}
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        yield out
    finally:
        out["wall_s"] = time.perf_counter() - w0
        out["cpu_s"] = time.process_time() - c0
        out["cpu_share"] = out["cpu_s"] / out["wall_s"] if out["wall_s"] > 0 else float("nan")


def _registered() -> set[str]:
    from robots import robot_classes

    return set(robot_classes())


def _row(
    figure: str,
    value: float | None,
    unit: str,
    limit: str,
    ratio: float | None,
    target: str,
    met: bool | None,
    note: str = "",
) -> dict[str, Any]:
    return {
        "figure": figure,
        "value": value,
        "unit": unit,
        "limit": limit,
        "ratio": ratio,
        "target": target,
        "met": met,
        "note": note,
    }


def _vm_status(field: str, pid: str = "self") -> int | None:
    """A ``/proc/<pid>/status`` field in kB (``VmHWM``, ``VmRSS``); None where absent."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


# -- raw simulator limits -----------------------------------------------------------------
def raw_single_throughput(task: Any, control_steps: int, reset_every: int = 200) -> dict[str, Any]:
    """One copy, ``mj_step(model, data, frame_skip)`` per control step, zero control.

    The state is set back to a training initial state every ``reset_every`` steps (as
    episodes would), so the copy stays in the regime training sees. The reset is a plain
    write of ``qpos``/``qvel`` (no ``mj_forward``) and is inside the timing: it costs about
    one array assignment per ``reset_every`` steps.
    """
    import mujoco

    sim = task.make_simulator(1)
    s0 = task.sample_initial_states(task.training_rng(0), 1)
    sim.set_state(s0)
    model, data, nsub = sim.model, sim.data, task.frame_skip
    nq = sim.nq
    qpos0, qvel0 = s0[0, :nq].copy(), s0[0, nq:].copy()
    data.ctrl[:] = 0.0
    start, cpu = time.perf_counter(), time.process_time()
    for i in range(control_steps):
        if i % reset_every == 0:
            data.qpos[:] = qpos0
            data.qvel[:] = qvel0
        mujoco.mj_step(model, data, nsub)
    wall = time.perf_counter() - start
    cpu = max(time.process_time() - cpu, 1e-9)
    return {
        "control_steps": control_steps,
        "frame_skip": nsub,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "steps_per_s": control_steps / wall,
        "cpu_steps_per_s": control_steps / cpu,
        "us_per_step": 1e6 * wall / control_steps,
    }


# -- evaluation ---------------------------------------------------------------------------
def eval_figures(
    episodes: int | dict[str, int] = 1000,
    repeats: int | dict[str, int] = 3,
    robots: Sequence = EVAL_ROBOTS,
) -> dict[str, Any]:
    """Paired-evaluation throughput of each registered robot against raw batched mj_step.

    Calls :func:`benchmarks.eval_throughput.measure` (``repeats`` interleaved runs of the
    evaluation and of the raw simulator on the same replicated model; the best of each).
    ``episodes`` and ``repeats`` may be one number or a number per task id (default 1000
    and 1). The raw limit holds the control at zero: the drones then stand on the floor
    (four foot contacts each) while the evaluated ones fly, so for the drone the "limit"
    is a different regime and the ratio can exceed 1.
    """
    from benchmarks.eval_throughput import measure

    registered = _registered()
    out: dict[str, Any] = {"robots": {}, "skipped": []}
    for robot, demonstrator in robots:
        if robot.split("-")[0] not in registered:
            out["skipped"].append(f"{robot}: robot not registered (robots.robot_classes())")
            continue
        n = episodes.get(robot, 1000) if isinstance(episodes, dict) else episodes
        reps = repeats.get(robot, 1) if isinstance(repeats, dict) else repeats
        with _clock() as clock:
            fig = measure(robot, n, demonstrator, reps)
        fig["cpu_share"] = clock["cpu_share"]
        fig["eval_over_raw_wall"] = fig["eval_wall_time_s"] / fig["raw_wall_time_s"]
        out["robots"][robot] = fig
    return out


# -- training -----------------------------------------------------------------------------
# Function groups of the training profile. Each group is a set of *root* functions whose
# inclusive (cumulative) time is summed; roots of one group never call each other or a
# root of another group, so nothing is counted twice. Bookkeeping is the rest.
_PHYSICS = {("~", "<built-in method mujoco._functions.mj_step>"),
            ("~", "<built-in method mujoco._functions.mj_forward>")}  # fmt: skip


def _profile_groups(stats: pstats.Stats) -> dict[str, Any]:
    """Split a training profile into physics, acting, learning and bookkeeping.

    * physics: ``mujoco.mj_step`` and ``mujoco.mj_forward`` (C functions: their time is
      their own);
    * acting: inclusive time of ``NumpyActor.sample``/``greedy``/``to_env`` (the learner's
      policy forward and sampling), of the demonstrator's ``act`` (any ``act`` defined under
      ``controllers/``), and the own time of the ``act`` lambdas of ``rpcl/actor_critic.py``;
    * learning: inclusive time of ``ActorCritic.policy_step`` (rewards of the roll-out,
      returns, actor and critic losses, backward, optimiser steps, the NumPy actor refresh)
      and of ``RPCL._phi_step`` (the reward network's eq. 8 step);
    * bookkeeping: everything else (the episode loop, ``Task.step`` minus ``mj_step``,
      observations, state copies, trajectory assembly, demonstration roll-out overhead,
      initial-state draws, CSV log, checkpoints and snapshots, the rest of ``train_run``).
    """
    raw = stats.stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in raw.values())  # own times add up to the profiled time

    def where(func: tuple[str, int, str]) -> tuple[str, str]:
        filename, _, name = func
        return filename.replace(os.sep, "/"), name

    physics = acting = learning = env = 0.0
    for func, (_cc, _nc, tt, ct, _callers) in raw.items():
        filename, name = where(func)
        if (filename, name) in _PHYSICS:
            physics += tt
        elif filename.endswith("rpcl/networks.py") and name in ("sample", "greedy", "to_env"):
            acting += ct
        elif "/controllers/" in filename and name == "act":
            acting += ct
        elif filename.endswith("rpcl/actor_critic.py") and name == "<lambda>":
            acting += tt
        elif filename.endswith("rpcl/actor_critic.py") and name == "policy_step":
            learning += ct
        elif filename.endswith("rpcl/learner.py") and name == "_phi_step":
            learning += ct
        elif filename.startswith(str(ROOT / "robots")) and name in (
            "step", "observe", "step_one", "observe_one"
        ):  # fmt: skip
            env += ct
        elif filename.endswith("robots/mujoco_task.py") and name in ("get_state", "set_state"):
            env += ct
    bookkeeping = total - physics - acting - learning
    share = (lambda x: x / total) if total > 0 else (lambda x: float("nan"))
    return {
        "profiled_s": total,
        "physics_s": physics,
        "acting_s": acting,
        "learning_s": learning,
        "bookkeeping_s": bookkeeping,
        "physics_share": share(physics),
        "acting_share": share(acting),
        "learning_share": share(learning),
        "bookkeeping_share": share(bookkeeping),
        # Inside bookkeeping: the task wrapper around the simulator (step/observe/state copies
        # minus the physics inside them).
        "env_wrapper_share": share(max(0.0, env - physics)),
        "attribution": _profile_groups.__doc__.split("\n\n", 1)[1].strip(),
    }


def _top_functions(stats: pstats.Stats, n: int = 15) -> list[dict[str, Any]]:
    raw = stats.stats  # type: ignore[attr-defined]
    rows = sorted(raw.items(), key=lambda kv: kv[1][2], reverse=True)[:n]
    out = []
    for (filename, line, name), (_cc, nc, tt, ct, _) in rows:
        short = filename.replace(str(ROOT) + os.sep, "")
        if "site-packages" in short:
            short = short.split("site-packages" + os.sep, 1)[1]
        out.append({"function": f"{short}:{line}({name})", "calls": nc, "own_s": tt, "cum_s": ct})
    return out


def _train(episodes: int, out: Path, seed: int) -> dict[str, Any]:
    from rpcl.train import train_run

    return train_run(
        "cartpole",
        method="rpcl",
        demonstrator="lqr-paper",
        seed=seed,
        episodes=episodes,
        out=out,
        progress=False,
    )


def training_figures(
    episodes: int = TRAIN_EPISODES_TARGET,
    profile_episodes: int | None = None,
    raw_steps: int = 100_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Time a cart-pole RPCL run, profile an identical one, and compare with raw mj_step.

    The timed run is unprofiled; a second run of ``profile_episodes`` (default
    ``episodes``) under cProfile gives the shares. cProfile's cost per Python call inflates
    groups made of many small calls (acting, bookkeeping) against C time (physics): the
    shares are an upper bound for the Python parts. The raw single-copy rate is measured
    before and after the timed run, and the faster of the two is the limit.
    """
    import warnings

    import controllers  # noqa: F401  (imports outside the timings)
    import rpcl.train  # noqa: F401
    from robots import load_task

    task = load_task("cartpole")
    raw_before = raw_single_throughput(task, raw_steps)
    with tempfile.TemporaryDirectory(prefix="rpcl-perf-train-") as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _train(2, Path(tmp) / "warm", seed)  # warm-up: lazy imports, demonstrator set-up
            with _clock() as clock:
                summary = _train(episodes, Path(tmp) / "timed", seed)
            raw_after = raw_single_throughput(task, raw_steps)
            n_prof = episodes if profile_episodes is None else profile_episodes
            profiler = cProfile.Profile()
            profiler.enable()
            with _clock() as prof_clock:
                prof_summary = _train(n_prof, Path(tmp) / "profiled", seed)
            profiler.disable()
    stats = pstats.Stats(profiler)
    raw = max(raw_before, raw_after, key=lambda r: r["steps_per_s"])
    raw_cpu = max(raw_before["cpu_steps_per_s"], raw_after["cpu_steps_per_s"])
    wall, cpu = clock["wall_s"], clock["cpu_s"]
    steps = int(summary["env_steps"])
    rate = steps / wall
    ran = int(summary["episodes"])
    per_episode = wall / max(1, ran)
    per_step = wall / max(1, steps)
    figures: dict[str, Any] = {
        "episodes": ran,
        "env_steps": steps,
        "mean_episode_length": steps / max(1, ran),
        "demonstrations": summary.get("demonstrations"),
        "wall_time_s": wall,
        "cpu_time_s": clock["cpu_s"],
        "cpu_share": clock["cpu_share"],
        "steps_per_s": rate,
        "frame_skip": task.frame_skip,
        "raw_single_steps_per_s": raw["steps_per_s"],
        "raw_single_us_per_step": raw["us_per_step"],
        "raw_before_steps_per_s": raw_before["steps_per_s"],
        "raw_after_steps_per_s": raw_after["steps_per_s"],
        "ratio_to_raw": rate / raw["steps_per_s"],
        # CPU time is what the run itself consumed; on a shared machine it is the better
        # estimate of the wall time on a dedicated core.
        "cpu_steps_per_s": steps / cpu,
        "raw_single_cpu_steps_per_s": raw_cpu,
        "cpu_ratio_to_raw": (steps / cpu) / raw_cpu,
        "us_per_step": 1e6 * per_step,
        "target_episodes": TRAIN_EPISODES_TARGET,
        "target_wall_s": TRAIN_WALL_TARGET_S,
        "profile": {
            "episodes": int(prof_summary["episodes"]),
            "env_steps": int(prof_summary["env_steps"]),
            "wall_time_s": prof_clock["wall_s"],
            "slowdown_vs_unprofiled": prof_clock["wall_s"]
            / max(wall, 1e-9)
            * ran
            / max(1, int(prof_summary["episodes"])),
            **_profile_groups(stats),
            "top_functions": _top_functions(stats),
        },
    }
    if ran >= TRAIN_EPISODES_TARGET:
        figures["wall_for_target_s"] = wall * TRAIN_EPISODES_TARGET / ran
        figures["cpu_for_target_s"] = cpu * TRAIN_EPISODES_TARGET / ran
        figures["wall_for_target_kind"] = "measured"
    else:
        # Extrapolated, and labelled so: linear in episodes (a lower bound while episodes
        # still lengthen as the policy improves), and every further episode at the full
        # 1000 steps at the measured cost per step (an upper bound).
        figures["wall_for_target_s"] = per_episode * TRAIN_EPISODES_TARGET
        figures["cpu_for_target_s"] = cpu / max(1, ran) * TRAIN_EPISODES_TARGET
        figures["wall_for_target_kind"] = f"extrapolated linearly from {ran} episodes"
        more = (TRAIN_EPISODES_TARGET - ran) * task.time_limit
        figures["wall_for_target_upper_s"] = wall + more * per_step
        figures["cpu_for_target_upper_s"] = cpu + more * cpu / max(1, steps)
    return figures


# -- throughput (issue 14) -------------------------------------------------------------------
def _robot_run(
    robot: str,
    demonstrator: str,
    episodes: int,
    overrides: dict[str, Any],
    raw_steps: int,
    seed: int,
) -> dict[str, Any]:
    """One RPCL training run (``train_run``) timed against raw one-copy ``mj_step``.

    Throughput counts every control step the run simulated: the learner's own roll-outs
    (θ and θ⁺, ``env_steps``) and the demonstrator's (``demonstrator_env_steps``). The raw
    one-copy rate is measured before and after, and the faster is the limit; CPU-time
    rates are reported beside wall-clock ones (on a shared machine CPU time is the better
    estimate of a dedicated core).
    """
    import warnings

    from robots import load_task
    from rpcl.train import train_run

    task = load_task(robot)
    raw_before = raw_single_throughput(task, raw_steps)
    with tempfile.TemporaryDirectory(prefix=f"rpcl-perf-{robot}-") as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")

            def run(n: int, name: str) -> dict[str, Any]:
                return train_run(robot, method="rpcl", demonstrator=demonstrator, seed=seed,
                                 episodes=n, overrides=dict(overrides), out=Path(tmp) / name,
                                 progress=False)  # fmt: skip

            run(1, "warm")  # imports, the compiled kernels, the demonstrator's set-up
            with _clock() as clock:
                summary = run(episodes, "timed")
    raw_after = raw_single_throughput(task, raw_steps)
    learner = int(summary["env_steps"])
    demo = int(summary.get("demonstrator_env_steps") or 0)
    steps, wall, cpu = learner + demo, clock["wall_s"], clock["cpu_s"]
    raw_wall = max(raw_before["steps_per_s"], raw_after["steps_per_s"])
    raw_cpu = max(raw_before["cpu_steps_per_s"], raw_after["cpu_steps_per_s"])
    return {
        "robot": robot,
        "demonstrator": demonstrator,
        "episodes": int(summary["episodes"]),
        "overrides": dict(overrides),
        "reward_steps": int(overrides.get("reward_steps", 1)),
        "learner_steps": learner,
        "demonstrator_steps": demo,
        "demonstrations": summary.get("demonstrations"),
        "control_steps": steps,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "cpu_share": clock["cpu_share"],
        "steps_per_s": steps / wall,
        "cpu_steps_per_s": steps / max(cpu, 1e-9),
        "raw_single_steps_per_s": raw_wall,
        "raw_single_cpu_steps_per_s": raw_cpu,
        "ratio_to_raw": steps / wall / raw_wall,
        "cpu_ratio_to_raw": steps / max(cpu, 1e-9) / raw_cpu,
    }


def mountaincar_eval_figures(states: int = 1000, gym_states: int = 100) -> dict[str, Any]:
    """A 1000-state MountainCar evaluation, both variants, against gymnasium's own envs.

    The evaluated policy is an untrained RPCL network (the paper's 128 hidden units,
    greedy, through :class:`rpcl.checkpoint.LearnedPolicy`): it rarely reaches the goal,
    so most episodes run the full 1000 steps, the slow case. The limit is the previous
    simulator, one gymnasium environment per copy, stepped with the same policy on the
    first ``gym_states`` states and scaled to ``states`` (labelled so).
    """
    import torch

    from robots import load_task
    from rpcl.checkpoint import LearnedPolicy
    from rpcl.config import default_config
    from rpcl.evaluation import evaluate, rollout
    from rpcl.networks import Policy

    out: dict[str, Any] = {}
    for task_id in ("mountaincar", "mountaincar-continuous"):
        task = load_task(task_id)
        torch.manual_seed(0)
        config = default_config(task.name)
        net = Policy(task.observation_dim, config.policy_hidden, task.action_spec)
        center, scale = task.observation_normalizer()
        net.net[0].set(center, scale)
        policy = LearnedPolicy(net)
        evaluate(task, policy, 10)  # warm-up
        with _clock() as clock:
            result = evaluate(task, policy, states)
        steps = int(result.lengths.sum())
        make = task.make_simulator
        task.make_simulator = task.gymnasium_simulator  # type: ignore[method-assign]
        try:
            with _clock() as gym_clock:
                gym = rollout(task, policy, task.evaluation_states(gym_states))
        finally:
            task.make_simulator = make  # type: ignore[method-assign]
        scale_up = states / gym_states
        out[task_id] = {
            "states": states,
            "control_steps": steps,
            "mean_length": steps / states,
            "wall_time_s": clock["wall_s"],
            "cpu_time_s": clock["cpu_s"],
            "cpu_share": clock["cpu_share"],
            "gym_states": gym_states,
            "gym_wall_time_s": gym_clock["wall_s"],
            "gym_wall_for_states_s": gym_clock["wall_s"] * scale_up,
            "gym_mean_length": float(gym.lengths.mean()),
            "speedup_vs_gym": gym_clock["wall_s"] * scale_up / max(clock["wall_s"], 1e-9),
        }
    return out


def throughput_figures(
    runs: dict[str, tuple[str, int, dict[str, Any]]] | None = None,
    raw_steps: int = 20_000,
    mountaincar_states: int = 1000,
    seed: int = 0,
) -> dict[str, Any]:
    """Issue 14's figures: training throughput on the drone and the walker against raw
    one-copy physics, the paper's budgets in wall time, and MountainCar's evaluation.

    ``runs`` maps a robot to ``(demonstrator, episodes, overrides)``; by default the
    paper's budgets (:data:`PAPER_RUNS`). A run at the paper's ``E`` and ``K`` is the
    budget's time; any other run gives the throughput only.
    """
    if runs is None:
        runs = {r: (d, e, o) for r, (d, e, o, _) in PAPER_RUNS.items()}
    registered = _registered()
    out: dict[str, Any] = {"runs": {}, "skipped": []}
    for robot, (demonstrator, episodes, overrides) in runs.items():
        if robot not in registered:
            out["skipped"].append(f"{robot}: robot not registered")
            continue
        fig = _robot_run(robot, demonstrator, episodes, overrides, raw_steps, seed)
        paper = PAPER_RUNS.get(robot)
        fig["paper_budget"] = bool(
            paper
            and episodes == paper[1]
            and fig["reward_steps"] == paper[2].get("reward_steps", 1)
        )
        out["runs"][robot] = fig
    if "mountaincar" in registered:
        out["mountaincar_eval"] = mountaincar_eval_figures(
            mountaincar_states, min(100, mountaincar_states)
        )
    return out


# -- hot path -------------------------------------------------------------------------------
def hot_path_figures(steps: int = 20_000, repeats: int = 3) -> dict[str, Any]:
    """Per-step cost of the training roll-out's parts, in units of one raw control period.

    On the cart-pole (B = 1), back to back: raw ``mj_step(frame_skip)``; the learner's
    sampling actor (``NumpyActor.sample`` + ``to_env``); ``CartPole.step``;
    ``observe(get_state())``; and whole ``run_episode`` roll-outs. Best of ``repeats``.
    """
    import mujoco

    from robots import load_task
    from rpcl.actor_critic import ActorCritic, run_episode
    from rpcl.config import default_config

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
    registered = _registered()
    out: dict[str, Any] = {"skipped": []}
    if "crazyflie" in registered:
        from benchmarks.mpc_timing import mpc_timing

        with _clock() as clock:
            out["mpc"] = mpc_timing(mpc_states)
        out["mpc"]["cpu_share"] = clock["cpu_share"]
    else:
        out["skipped"].append("drone MPC: robot 'crazyflie' not registered")
    if "walker" in registered:
        with _clock() as clock:
            out["walker_gait"] = walker_act_timing(walker_steps)
        out["walker_gait"]["cpu_share"] = clock["cpu_share"]
    else:
        out["skipped"].append("walker gait: robot 'walker' not registered")
    return out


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

    from benchmarks.runner import Runner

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
        # The formula (wall − Σ cell time) / cells; with W workers the wall holds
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
    :func:`benchmarks.runner.make_jobs`, :class:`benchmarks.runner.Runner`); every backend
    gets a fresh output folder, so nothing resumes from another. A cell's compute time is
    the wall time ``run_cell`` reports from inside the worker (imports, training,
    evaluation); the backend overhead is what the worker-seconds hold beyond it (process
    start, pickling, scheduling). Ray is started by the runner with
    ``ray.init(num_cpus=W, include_dashboard=False)``.
    """
    from benchmarks.runner import make_jobs
    from benchmarks.suite import expand, parse_suite, source_hash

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
from benchmarks.perf import _vm_status
import controllers, rpcl.train, torch
base = _vm_status("VmRSS")
with tempfile.TemporaryDirectory() as tmp:
    rpcl.train.train_run("cartpole", method="rpcl", demonstrator="lqr-paper",
                         episodes={episodes}, out=tmp, progress=False)
print(json.dumps({{"after_imports_kb": base, "vm_hwm_kb": _vm_status("VmHWM"),
                  "ru_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""

_CHILD_WORKER = """
import json, os, threading, time, warnings
warnings.simplefilter("ignore")
from pathlib import Path
from benchmarks.perf import SCALING_SUITE, _vm_status
from benchmarks.runner import Runner, make_jobs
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
                hwm = _vm_status("VmHWM", pid) or 0
                peaks[pid] = max(peaks.get(pid, 0), hwm)
        time.sleep(0.05)
threading.Thread(target=watch, daemon=True).start()
res = []
with __import__("tempfile").TemporaryDirectory() as tmp:
    Runner("local", 1).run(make_jobs(cells, Path(tmp), source_hash()),
                           lambda j: None, lambda j, r: res.append(r))
done.set()
print(json.dumps({{"status": [r["status"] for r in res], "parent_hwm_kb": _vm_status("VmHWM"),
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
    from rpcl.actor_critic import Trajectory
    from rpcl.config import default_config
    from rpcl.learner import Inventory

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


# -- the table ------------------------------------------------------------------------------
def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, int | np.integer):
        return f"{int(x):,}"
    if isinstance(x, float | np.floating):
        if x != x:
            return "nan"
        if abs(x) >= 1000:
            return f"{x:,.0f}"
        return f"{x:.{digits}g}"
    return str(x)


def build_rows(fig: dict[str, Any]) -> list[dict[str, Any]]:
    """The table rows of a :func:`run_perf` result."""
    rows: list[dict[str, Any]] = []
    ev = fig.get("eval") or {}
    for robot, f in (ev.get("robots") or {}).items():
        steps = f"{f['episodes']} states x ≤{f['raw_control_steps'] // max(1, f['episodes'])}"
        wall_target = f"≤ {EVAL_WALL_TARGET_S} s" if robot == "cartpole" else "—"
        met = f["eval_wall_time_s"] <= EVAL_WALL_TARGET_S if robot == "cartpole" else None
        rows.append(_row(
            f"eval {robot}/{f['policy']}: wall ({steps})", f["eval_wall_time_s"], "s",
            f"raw batched mj_step {f['raw_wall_time_s']:.3f} s", f["eval_over_raw_wall"],
            wall_target, met,
            f"cpu share {f['cpu_share']:.2f} (est. on a free core "
            f"{f['eval_wall_time_s'] * min(1.0, f['cpu_share']):.2f} s)",
        ))  # fmt: skip
        rows.append(_row(
            f"eval {robot}/{f['policy']}: steps/s", f["eval_steps_per_s"], "steps/s",
            f"raw batched mj_step {f['raw_steps_per_s']:,.0f}/s", f["ratio"], "—", None,
            f"incl. frozen finished rows: ratio {f['ratio_batch']:.3f}",
        ))  # fmt: skip
    for note in ev.get("skipped") or []:
        rows.append(_row(f"eval {note.split(':')[0]}", None, "", "—", None, "—", None, note))
    tr = fig.get("training")
    if tr:
        raw = f"raw 1-copy mj_step x{tr['frame_skip']} {tr['raw_single_steps_per_s']:,.0f}/s"
        rows.append(_row(
            f"training rpcl cartpole: env steps/s ({tr['episodes']} ep)", tr["steps_per_s"],
            "steps/s", raw, tr["ratio_to_raw"], "—", None,
            f"mean episode {tr['mean_episode_length']:.0f} steps, cpu share "
            f"{tr['cpu_share']:.2f}",
        ))  # fmt: skip
        rows.append(_row(
            "training: env steps per CPU second", tr["cpu_steps_per_s"], "steps/s",
            f"raw 1-copy mj_step per CPU s {tr['raw_single_cpu_steps_per_s']:,.0f}/s",
            tr["cpu_ratio_to_raw"], "—", None, "CPU time: insensitive to waiting for a core",
        ))  # fmt: skip
        raw_floor = TRAIN_EPISODES_TARGET * tr["mean_episode_length"] / tr["raw_single_steps_per_s"]
        floor = f"physics alone {raw_floor:.1f} s ({TRAIN_EPISODES_TARGET} ep x mean length)"
        kind = tr["wall_for_target_kind"]
        for clock in ("wall", "cpu"):
            value = tr[f"{clock}_for_target_s"]
            upper = tr.get(f"{clock}_for_target_upper_s")
            note = f"{kind}; {value / TRAIN_WALL_TARGET_S:.1f}x the target"
            if upper:
                note += f"; upper bound (all further episodes 1000 steps) {upper:.0f} s"
            what = "wall" if clock == "wall" else "CPU time (dedicated-core estimate)"
            rows.append(_row(
                f"training: {what} for {TRAIN_EPISODES_TARGET} episodes", value, "s", floor,
                value / raw_floor if raw_floor > 0 else None, f"≤ {TRAIN_WALL_TARGET_S:.0f} s",
                value <= TRAIN_WALL_TARGET_S, note,
            ))  # fmt: skip
        p = tr["profile"]
        for group in ("physics", "acting", "learning", "bookkeeping"):
            rows.append(_row(
                f"training profile: {group} share", p[f"{group}_share"], "of time",
                f"cProfile of {p['episodes']} ep, {p['profiled_s']:.1f} s", None, "—", None,
                f"{p[f'{group}_s']:.1f} s"
                + (f"; task wrapper {p['env_wrapper_share']:.2f}" if group == "bookkeeping"
                   else ""),
            ))  # fmt: skip
    tp = fig.get("throughput") or {}
    for robot, r in (tp.get("runs") or {}).items():
        k = f", K = {r['reward_steps']}" if r["reward_steps"] > 1 else ""
        rows.append(_row(
            f"training rpcl {robot}: all control steps per CPU s ({r['episodes']} ep{k})",
            r["cpu_steps_per_s"], "steps/s",
            f"raw 1-copy mj_step per CPU s {r['raw_single_cpu_steps_per_s']:,.0f}/s",
            r["cpu_ratio_to_raw"], f"≥ {THROUGHPUT_TARGET:.0%} of raw",
            r["cpu_ratio_to_raw"] >= THROUGHPUT_TARGET,
            f"{r['learner_steps']:,} learner + {r['demonstrator_steps']:,} demonstrator "
            f"steps; wall {r['steps_per_s']:,.0f}/s = {r['ratio_to_raw']:.2f} of raw wall "
            f"{r['raw_single_steps_per_s']:,.0f}/s (cpu share {r['cpu_share']:.2f})",
        ))  # fmt: skip
        target = PAPER_RUNS.get(robot)
        if target:
            _, paper_e, paper_o, wall_target = target
            budget = f"E = {paper_e}" + (f", K = {paper_o['reward_steps']}" if paper_o else "")
            if r["paper_budget"]:
                physics = r["control_steps"] / r["raw_single_cpu_steps_per_s"]
                rows.append(_row(
                    f"training rpcl {robot}: CPU time at the paper's {budget}", r["cpu_time_s"],
                    "s", f"physics alone {physics:.0f} s (the run's steps at the raw rate)",
                    r["cpu_time_s"] / max(physics, 1e-9), f"≤ {wall_target:.0f} s",
                    r["cpu_time_s"] <= wall_target,
                    f"measured; wall {r['wall_time_s']:.0f} s at cpu share {r['cpu_share']:.2f}",
                ))  # fmt: skip
            else:
                rows.append(_row(
                    f"training rpcl {robot}: time at the paper's {budget}", None, "s", "—",
                    None, f"≤ {wall_target:.0f} s", None,
                    f"not measured: this run had E = {r['episodes']}, K = {r['reward_steps']}"
                    " (quick mode); the full perf preset runs the paper's budget",
                ))  # fmt: skip
    for task_id, m in (tp.get("mountaincar_eval") or {}).items():
        cpu = m["cpu_time_s"]
        rows.append(_row(
            f"eval {task_id}: {m['states']} states, untrained RPCL net (CPU time)", cpu, "s",
            f"gymnasium envs {m['gym_wall_for_states_s']:.1f} s wall (from {m['gym_states']} "
            "states)", m["wall_time_s"] / max(m["gym_wall_for_states_s"], 1e-9),
            f"≤ {MOUNTAINCAR_EVAL_TARGET_S} s", cpu <= MOUNTAINCAR_EVAL_TARGET_S,
            f"CPU time: the dedicated-core estimate; wall {m['wall_time_s']:.2f} s at cpu share "
            f"{m['cpu_share']:.2f}; {m['control_steps']:,} control steps (mean "
            f"{m['mean_length']:.0f}); {m['speedup_vs_gym']:.0f}x gymnasium (wall)",
        ))  # fmt: skip
    for note in tp.get("skipped") or []:
        rows.append(_row("throughput", None, "", "—", None, "—", None, note))
    hp = fig.get("hot_path")
    if hp:
        us = hp["us_per_step"]
        for part in ("acting", "task_step", "observe", "run_episode"):
            rows.append(_row(
                f"hot path: {part} per step", us[part], "µs",
                f"raw 1-copy mj_step {us['raw']:.2f} µs", hp["in_raw_steps"][part], "—", None,
                f"CPU time: {hp['cpu_us_per_step'][part]:.2f} µs = "
                f"{hp['cpu_in_raw_steps'][part]:.2f} raw steps",
            ))  # fmt: skip
    ctl = fig.get("control") or {}
    if ctl.get("mpc"):
        m = ctl["mpc"]
        for which in ("median", "worst"):
            rows.append(_row(
                f"drone MPC solve: {which} ({m['solves']} solves)", m[f"{which}_ms"], "ms",
                f"control period {m['control_period_ms']:.0f} ms", m[f"{which}_ratio"],
                f"≤ {MPC_SOLVE_TARGET_MS} ms", m[f"{which}_ms"] <= MPC_SOLVE_TARGET_MS,
                f"p99 {m['p99_ms']:.2f} ms; cpu share {m['cpu_share']:.2f}",
            ))  # fmt: skip
    if ctl.get("walker_gait"):
        w = ctl["walker_gait"]
        for which in ("median", "worst"):
            rows.append(_row(
                f"walker gait act(): {which} ({w['steps']} steps)", w[f"{which}_ms"], "ms",
                f"control period {w['control_period_ms']:.0f} ms", w[f"{which}_ratio"],
                "< control period", w[f"{which}_ratio"] < 1.0,
            ))  # fmt: skip
    for note in ctl.get("skipped") or []:
        rows.append(_row("control", None, "", "—", None, "—", None, note))
    su = fig.get("suite") or {}
    for name, r in (su.get("runs") or {}).items():
        limit = r.get("speedup_limit_from_cores")
        cores = (f"; cores used {r['cores_used']:.2f} of {r['workers']}"
                 if r.get("cores_used") else "")  # fmt: skip
        rows.append(_row(
            f"suite {name}: speed-up vs local-1 ({r['cells']} cells)",
            r.get("speedup_vs_local_1"), "x",
            f"cores the workers got allow {limit:.2f}x" if limit else "ideal: workers",
            r["speedup_vs_local_1"] / limit if limit else None,
            f"≈ {r['workers']} (near-linear)" if r["workers"] > 1 else "—",
            (r.get("speedup_vs_local_1", 0) >= 0.8 * r["workers"]) if r["workers"] > 1 else None,
            f"wall {r['wall_s']:.1f} s; parallel efficiency {r['parallel_efficiency']:.2f}"
            f"{cores}; {r['failed']} failed",
        ))  # fmt: skip
        rows.append(_row(
            f"suite {name}: backend overhead per cell", r["overhead_per_cell_s"], "s",
            f"mean cell time {r['sum_cell_s'] / max(1, r['cells']):.1f} s",
            r["overhead_per_cell_s"] / max(1e-9, r["sum_cell_s"] / max(1, r["cells"])), "—",
            None,
            f"in the cell outside training and final evaluation (imports, set-up, snapshot "
            f"evaluations) {r['in_cell_other_per_cell_s']:.1f} s/cell",
        ))  # fmt: skip
    for note in su.get("skipped") or []:
        rows.append(_row("suite", None, "", "—", None, "—", None, note))
    mem = fig.get("memory")
    if mem:
        t, w, inv = mem["train"], mem["worker"], mem["inventory"]
        rows.append(_row(
            f"memory: training peak RSS ({t['episodes']} ep)", t["vm_hwm_kb"] / 1024, "MiB",
            f"after imports {t['after_imports_kb'] / 1024:.0f} MiB",
            t["vm_hwm_kb"] / t["after_imports_kb"], "—", None,
            f"VmHWM; ru_maxrss {t['ru_maxrss_kb'] / 1024:.0f} MiB also counts the parent's "
            "pages at fork",
        ))  # fmt: skip
        rows.append(_row(
            f"memory: suite worker peak RSS ({w['episodes']} ep)", w["worker_hwm_kb"] / 1024,
            "MiB", f"suite process {w['parent_hwm_kb'] / 1024:.0f} MiB",
            w["worker_hwm_kb"] / w["parent_hwm_kb"], "—", None,
            f"VmHWM of the pool worker, polled every {w['poll_interval_s']} s",
        ))  # fmt: skip
        rows.append(_row(
            f"inventory N={inv['capacity']}: peak extra while sampling", inv["peak_extra_bytes"],
            "B", f"one trajectory {inv['trajectory_bytes']:,} B",
            inv["peak_extra_in_trajectories"], "< 1 (no copy)",
            inv["identity"] and inv["peak_extra_in_trajectories"] < 1.0,
            f"identity (is) over {inv['samples']} samples: {inv['identity']}; retained "
            f"{inv['retained_extra_bytes']} B",
        ))  # fmt: skip
    for section, err in (fig.get("errors") or {}).items():
        rows.append(_row(section, None, "", "—", None, "—", False, f"error: {err}"))
    return rows


def format_table(rows: list[dict[str, Any]], markdown: bool = False) -> str:
    head = ["figure", "value", "unit", "limit / reference", "ratio", "target", "met?", "note"]
    body = [
        [r["figure"], _fmt(r["value"]), r["unit"], r["limit"], _fmt(r["ratio"]), r["target"],
         "—" if r["met"] is None else _fmt(bool(r["met"])), r["note"]]
        for r in rows
    ]  # fmt: skip
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(c.replace("|", "\\|") for c in b) + " |" for b in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h)
              for i, h in enumerate(head)]  # fmt: skip
    widths[-1] = len(head[-1])  # the note is not padded
    fmt = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True))  # noqa: E731
    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *(fmt(b) for b in body)])


def _markdown(fig: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    tr = fig.get("training") or {}
    parts = [
        "# RPCL Bench performance",
        "",
        f"Machine: {fig['machine']['cpu_count']} CPUs, load average at start "
        f"{fig['machine']['load_average_start']}, {fig['machine']['platform']}. "
        f"Mode: {'quick' if fig['quick'] else 'full'}; {fig['wall_time_s']:.0f} s in all.",
        "",
        "Every figure is given with a limit measured in the same run and their ratio; "
        "absolute timings move with the load of the machine.",
        "",
        format_table(rows, markdown=True),
    ]
    missed = [r for r in rows if r["met"] is False]
    if missed:
        parts += ["", "## Targets missed", ""]
        for r in missed:
            parts.append(f"* {r['figure']}: {_fmt(r['value'])} {r['unit']} against {r['target']}"
                         f" ({r['note']})")  # fmt: skip
        if tr.get("profile"):
            p = tr["profile"]
            parts += ["", (
                f"Training: physics (mj_step) is {p['physics_share']:.0%} of the profiled time; "
                f"acting (NumPy policy forward and sampling, one row per call) "
                f"{p['acting_share']:.0%}, learning (torch updates, once per episode) "
                f"{p['learning_share']:.0%}, bookkeeping {p['bookkeeping_share']:.0%} (of which "
                f"the task wrapper around mj_step {p['env_wrapper_share']:.0%}). One control "
                f"step costs {tr['us_per_step']:.1f} µs wall against "
                f"{tr['raw_single_us_per_step']:.1f} µs for the raw mj_step: the per-step Python "
                "and NumPy calls of a one-copy roll-out, not the physics, set the rate."
            )]  # fmt: skip
    if tr.get("profile"):
        p = tr["profile"]
        parts += ["", "## Training profile", "", "How time is attributed:", "",
                  p["attribution"], "",
                  f"cProfile slowed the run {p['slowdown_vs_unprofiled']:.2f}x (per episode).",
                  "", "| function | calls | own s | cum s |", "|---|---|---|---|"]  # fmt: skip
        for f in p["top_functions"]:
            parts.append(f"| `{f['function']}` | {f['calls']} | {f['own_s']:.2f} | "
                         f"{f['cum_s']:.2f} |")  # fmt: skip
    return "\n".join(parts) + "\n"


def run_perf(
    out_dir: str | Path | None = None,
    quick: bool = False,
    sections: Sequence[str] = SECTIONS,
    sizes: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Measure every figure; write ``perf.json`` and ``perf.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir
        Where to write the files (nothing is written when None).
    quick
        Fewer training episodes (300, extrapolated and labelled so), shorter controller and
        scaling runs, one repeat less of the evaluation.
    sections
        Which of ``eval``, ``training``, ``hot_path``, ``control``, ``suite``, ``memory``.
    sizes
        Keyword arguments per section function, overriding the mode's (tests use tiny ones).

    Returns
    -------
    dict
        The figures by section, ``rows`` (the table), ``errors`` (a section that raised is
        recorded there and the others still run), machine information.
    """
    defaults: dict[str, dict[str, Any]] = {
        # 1000 x 1000 on the drone and the walker takes 10-40 min on a loaded 2-core machine
        # (one repeat): the quick mode uses their first 100 states (labelled in the table).
        "eval": {
            "episodes": {
                "cartpole": 1000,
                "crazyflie": 100 if quick else 1000,
                "walker": 100 if quick else 1000,
            },
            "repeats": {"cartpole": 2 if quick else 3, "crazyflie": 1, "walker": 1},
        },
        "training": (
            {"episodes": 300, "raw_steps": 50_000}
            if quick
            else {"episodes": TRAIN_EPISODES_TARGET, "profile_episodes": 1000}
        ),
        # The drone's paper budget (279 episodes, ~1 min) runs in both modes; the walker's
        # (2000 episodes, K = 200) only in the full mode, quick mode measures its throughput
        # on 30 episodes at K = 20.
        "throughput": {
            "runs": {
                "crazyflie": ("pi", 279, {}),
                "walker": ("gait", 30, {"reward_steps": 20})
                if quick
                else ("gait", 2000, {"reward_steps": 200}),
            },
        },
        "hot_path": {"steps": 10_000 if quick else 30_000},
        "control": {"mpc_states": 2 if quick else 5, "walker_steps": 300 if quick else 1000},
        "suite": {
            "cells": 4,
            "episodes": 200 if quick else 500,
            "eval_states": 100 if quick else 1000,
        },
        "memory": {"train_episodes": 100 if quick else 300},
    }
    for k, v in (sizes or {}).items():
        defaults[k] = {**defaults.get(k, {}), **v}
    functions: dict[str, Callable[..., dict[str, Any]]] = {
        "eval": eval_figures,
        "training": training_figures,
        "throughput": throughput_figures,
        "hot_path": hot_path_figures,
        "control": control_figures,
        "suite": suite_scaling,
        "memory": memory_figures,
    }
    unknown = sorted(set(sections) - set(functions))
    if unknown:
        raise ValueError(f"unknown perf section(s) {unknown}; choose from {list(functions)}")
    import mujoco
    import torch

    fig: dict[str, Any] = {
        "quick": quick,
        "machine": {
            "cpu_count": os.cpu_count(),
            "load_average_start": [round(x, 2) for x in os.getloadavg()],
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "torch": torch.__version__,
            "mujoco": mujoco.__version__,
        },
        "sizes": {k: defaults[k] for k in sections},
        "errors": {},
    }
    start = time.perf_counter()
    for name in sections:
        t = time.perf_counter()
        print(f"[perf] {name} ...", file=sys.stderr, flush=True)
        try:
            fig[name] = functions[name](**defaults[name])
        except Exception as exc:
            fig["errors"][name] = f"{type(exc).__name__}: {exc}"
        print(f"[perf] {name}: {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
    fig["wall_time_s"] = time.perf_counter() - start
    fig["machine"]["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    fig["machine"]["max_rss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    fig["rows"] = build_rows(fig)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "perf.json").write_text(json.dumps(fig, indent=1, default=_json_default))
        (out / "perf.md").write_text(_markdown(fig, fig["rows"]))
    return fig


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.perf", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--out", default=None, help="write perf.json and perf.md here")
    parser.add_argument("--quick", action="store_true", help="fewer episodes (extrapolated)")
    parser.add_argument("--only", default=None, help=f"comma-separated subset of {SECTIONS}")
    args = parser.parse_args(argv)
    sections = SECTIONS if not args.only else tuple(s.strip() for s in args.only.split(","))
    try:
        fig = run_perf(args.out, quick=args.quick, sections=sections)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_table(fig["rows"]))
    if args.out:
        print(f"\nwritten: {Path(args.out) / 'perf.json'}, {Path(args.out) / 'perf.md'}")
    return 1 if fig["errors"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
