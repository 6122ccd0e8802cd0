"""Training throughput on the drone and the walker at the paper's budgets, and the
MountainCar evaluation against gymnasium's environments."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from benchmarks.perf.common import PAPER_RUNS, raw_single_throughput, registered_robots, timed


# -- training throughput ---------------------------------------------------------------------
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
    rates are reported beside wall-timed ones (on a shared machine CPU time is the better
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
            with timed() as clock:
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
        with timed() as clock:
            result = evaluate(task, policy, states)
        steps = int(result.lengths.sum())
        make = task.make_simulator
        task.make_simulator = task.gymnasium_simulator  # type: ignore[method-assign]
        try:
            with timed() as gym_clock:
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
    """Training throughput on the drone and the walker against raw one-copy physics, the
    paper's budgets in wall time, and MountainCar's evaluation.

    ``runs`` maps a robot to ``(demonstrator, episodes, overrides)``; by default the
    paper's budgets (:data:`PAPER_RUNS`). A run at the paper's ``E`` and ``K`` is the
    budget's time; any other run gives the throughput only.
    """
    if runs is None:
        runs = {r: (d, e, o) for r, (d, e, o, _) in PAPER_RUNS.items()}
    registered = registered_robots()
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
