"""Measure the walker gait demonstrator on the fixed evaluation states (batched simulator).

Usage: ``python -m benchmarks.walker_gait [--states N] [--steps T] [--json FILE]``

Runs ``N`` evaluation states (default 1000) for the task's full episode (1000 steps, 25 s)
in one replicated MuJoCo model and reports the success rate (no fall), the average forward
speed, the effort and the task score.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from controllers.walker_gait import WalkerGait
from robots.walker.task import Walker


def evaluate(n_states: int = 1000, steps: int | None = None) -> dict:
    """Roll the gait out from the first ``n_states`` evaluation states; summary figures."""
    task = Walker()
    steps = steps or task.time_limit
    states = task.evaluation_states(n_states)
    sim = task.make_simulator(n_states)
    sim.set_state(states)
    gait = WalkerGait(task)
    gait.reset(task.observe(states), states)
    alive = np.ones(n_states, dtype=bool)
    alive_steps = np.zeros(n_states)
    score, effort = np.zeros(n_states), np.zeros(n_states)
    start = time.perf_counter()
    for _ in range(steps):
        state = sim.get_state()
        action = np.where(alive[:, None], gait.act(task.observe(state), state), 0.0)
        result = task.step(sim, action)
        score += np.where(alive, result.score, 0.0)
        effort += np.where(alive, np.sum(action**2, axis=1), 0.0)
        alive_steps += alive
        alive &= ~result.failed
    distance = sim.get_state()[:, 1] - states[:, 1]
    duration = steps * task.control_period
    speed = distance / duration
    ok = alive
    return {
        "robot": task.name,
        "policy": gait.name,
        "n_episodes": n_states,
        "steps": steps,
        "initial_states": task.evaluation_hash(n_states),
        "success_rate": float(ok.mean()),
        "speed_mean_success": float(speed[ok].mean()) if ok.any() else float("nan"),
        "speed_min_success": float(speed[ok].min()) if ok.any() else float("nan"),
        "success_and_fast_rate": float((ok & (speed >= 0.5)).mean()),
        "effort_mean": float((effort / np.maximum(alive_steps, 1)).mean()),
        "score_mean": float(score.mean()),
        "score_std": float(score.std()),
        "scores": [float(s) for s in score],
        "wall_seconds": round(time.perf_counter() - start, 1),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    result = evaluate(args.states, args.steps)
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "scores"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
