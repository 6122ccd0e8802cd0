"""Measure the walker gait demonstrator on the fixed evaluation states (batched simulator).

Usage: ``python -m benchmarks.measure_walker_gait [--states N] [--steps T] [--json FILE]``

Runs ``N`` evaluation states (default 1000) for the task's full episode (1000 steps, 25 s)
in one replicated MuJoCo model and reports the success rate (no fall), the average forward
speed, the effort and the task score.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from controllers.walker_gait import WalkerGait
from robots.walker.task import Walker
from rpcl.evaluation import rollout


def evaluate(n_states: int = 1000, steps: int | None = None) -> dict:
    """Roll the gait out from the first ``n_states`` evaluation states; summary figures.

    Runs through the project's evaluation harness (``rpcl.evaluation.rollout``), so the
    figures are those ``rpcl eval walker --policy gait`` reports, plus the walking speed and
    the effort cost (distance minus score) that the walker's requirement is stated in.
    """
    task = Walker()
    states = task.evaluation_states(n_states)
    result = rollout(task, WalkerGait(task), states, policy_name="gait", max_steps=steps)
    duration = result.lengths * task.control_period
    distance = result.final_states[:, 1] - states[:, 1]
    speed = distance / np.maximum(duration, task.control_period)
    ok = result.success
    fast = ok & (speed >= 0.5)
    return {
        "robot": task.name,
        "policy": "gait",
        "n_episodes": n_states,
        "initial_states": result.initial_states,
        "success_rate": float(ok.mean()),
        "success_and_speed_at_least_0.5_rate": float(fast.mean()),
        "speed_mean_success": float(speed[ok].mean()) if ok.any() else float("nan"),
        "speed_min_success": float(speed[ok].min()) if ok.any() else float("nan"),
        "effort_cost_mean_success": float((distance - result.scores)[ok].mean())
        if ok.any()
        else float("nan"),
        "fall_steps": sorted(int(n) for n in result.lengths[~ok]),
        "score_mean": float(result.scores.mean()),
        "score_std": float(result.scores.std()),
        "scores": [float(s) for s in result.scores],
        "wall_seconds": round(result.wall_time, 1),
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
