"""Train one (task, method, policy learner, seed) run and report it on validation and
evaluation states: the measurements of docs/protocol.md, "Policy learners".

``python -m benchmarks.measure_policy_learners TASK METHOD LEARNER SEED [--episodes E]
[--demonstrator NAME] [--set key=value ...] [--out DIR] [--versus NAME]`` prints one JSON
line: the run's
episodes and environment steps (``env_steps``: the simulated ones; ``sb3_num_timesteps``: the
steps an SB3 learner learned from, which on an ``-absorbing`` task include the held steps),
then for the greedy final policy on the 200 validation
states (``Task.validation_states``, for any choice of settings) and on the 1000 evaluation
states (for the tables): the success rate, the mean score, and for the walker the fraction
of states from which it went at least :data:`WALK_M` forward without falling; with
``--versus``, its paired win rate against that demonstrator on the evaluation states. The
evaluation's per-state record, as ``rpcl eval --json`` writes it, is kept in the run
directory as ``evaluation.json`` (for ``benchmarks.compare_runs``).
(Wiring, like ``rpcl.train``: it may import ``controllers``.)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from robots import load_task
from rpcl.checkpoint import CHECKPOINT_NAME, load_policy
from rpcl.config import parse_overrides
from rpcl.evaluation import evaluate, rollout

WALK_M = 5.0  # the goal: ≥ 5 m forward without falling
EVALUATION_RECORD = "evaluation.json"


def walked(task: Any, states: np.ndarray, final_states: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Per episode: went :data:`WALK_M` forward from ``states`` and stayed ``up`` (the walker's
    success: no fall). ``final_states`` may carry a leading seed axis."""
    return (final_states[..., task.x] - states[:, task.x] >= WALK_M) & up


def result_summary(task: Any, states: np.ndarray, result: Any) -> dict[str, Any]:
    """Success rate, mean score and steps of a roll-out from ``states``; for the walker also
    the fraction of states it went :data:`WALK_M` forward from without falling."""
    out = {
        "success": float(np.mean(result.success)),
        "score_mean": float(np.mean(result.scores)),
        "steps_mean": float(np.mean(result.lengths)),
    }
    if task.name == "walker":
        out["walked_5m"] = float(np.mean(walked(task, states, result.final_states, ~result.failed)))
    return out


def paired_win(
    task_id: str, run: Path, demonstrator: str, scores: np.ndarray | None = None
) -> dict[str, float]:
    """The run's greedy policy against ``demonstrator`` on the 1000 evaluation states,
    paired by state: the fractions of states where it scores better, equal, worse.
    ``scores``: the run's own, where they are at hand (else it is rolled out again)."""
    from controllers import load_demonstrator

    task = load_task(task_id)
    states = task.evaluation_states()
    ours = rollout(task, load_policy(run, task), states).scores if scores is None else scores
    theirs = rollout(task, load_demonstrator(demonstrator, task), states).scores
    better = ours > theirs if task.higher_is_better else ours < theirs
    return {
        "versus": demonstrator,
        "win": float(np.mean(better)),
        "tie": float(np.mean(ours == theirs)),
        "demonstrator_score_mean": float(np.mean(theirs)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("method")
    parser.add_argument("learner")
    parser.add_argument("seed", type=int)
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--demonstrator", default=None)
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--out", default=None)
    parser.add_argument("--versus", default=None, help="a demonstrator to pair against")
    args = parser.parse_args(argv)
    from rpcl.train import train_run

    overrides = parse_overrides([f"policy_learner={args.learner}", *args.set])
    out = Path(args.out or f"runs/pl/{args.task}-{args.method}-{args.learner}-s{args.seed}")
    start = time.perf_counter()
    summary = train_run(
        args.task,
        method=args.method,
        demonstrator=args.demonstrator,
        seed=args.seed,
        episodes=args.episodes,
        overrides=overrides,
        out=out,
        progress=False,
    )
    task = load_task(args.task)
    policy = load_policy(out, task)
    validation = task.validation_states()
    evaluation = evaluate(task, policy, policy_name=str(out / CHECKPOINT_NAME))
    evaluation.write_json(out / EVALUATION_RECORD)
    row = {
        "task": args.task,
        "method": args.method,
        "policy_learner": args.learner,
        "seed": args.seed,
        "set": args.set,
        "episodes": summary["episodes"],
        "env_steps": summary["env_steps"],
        "sb3_num_timesteps": summary.get("sb3_num_timesteps"),
        "demonstrations": summary["demonstrations"],
        "train_s": round(time.perf_counter() - start, 1),
        "validation": result_summary(task, validation, rollout(task, policy, validation)),
        "evaluation": result_summary(task, task.evaluation_states(), evaluation),
    }
    if args.versus:
        row["paired"] = paired_win(args.task, out, args.versus, evaluation.scores)
    if "reward_diagnostics" in summary:
        diagnostics = summary["reward_diagnostics"]
        for key in ("reward_degenerate", "reward_mean_policy", "reward_mean_demonstrations"):
            row[key] = diagnostics.get(key)
    print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
