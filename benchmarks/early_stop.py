"""Early stopping chosen on validation states: a run's best stored snapshot.

``python -m benchmarks.early_stop ROBOT RUN_DIR [RUN_DIR ...] [--json FILE]`` scores every
policy snapshot of each run (``snapshots/episode-NNNNNN.pt``, written by ``rpcl train``)
and its final checkpoint on the task's validation states (``Task.validation_states``: the
training distribution on a stream of its own), picks the best by a stated rule — the
highest validation success rate, then the better mean score in the task's direction, then
the earlier episode — and only then evaluates that one policy on the fixed evaluation
states. The evaluation set never enters the choice.

This is the experimenter's model selection, outside the learner (which never sees the
environment's score): it answers whether a run that learned and later forgot (the
actor-critic on MountainCar-continuous collapses onto the −0.1·a² action cost) held a
good policy on the way.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from benchmarks.cell import snapshot_files, validation_score
from robots import RobotError, load_task


def candidates(run_dir: Path) -> list[tuple[int | None, Path]]:
    """The run's snapshots in episode order, then its final checkpoint (episode None)."""
    from rpcl.checkpoint import CHECKPOINT_NAME

    found = snapshot_files(run_dir)
    final = run_dir / CHECKPOINT_NAME
    if not found and not final.exists():
        raise RobotError(f"{run_dir}: no snapshots and no {CHECKPOINT_NAME}: not a run directory")
    return [*found, *([(None, final)] if final.exists() else [])]


def best_on_validation(task: Any, run_dir: Path, eval_states: int = 1000) -> dict[str, Any]:
    """Score each candidate of ``run_dir`` on validation states, evaluate the best.

    Returns the validation score of every candidate, the chosen one, and the chosen
    policy's result on the first ``eval_states`` evaluation states.
    """
    from rpcl.checkpoint import load_policy
    from rpcl.evaluation import rollout

    sign = 1.0 if task.higher_is_better else -1.0
    scored = []
    for order, (episode, path) in enumerate(candidates(run_dir)):
        v = validation_score(task, load_policy(path, task))
        scored.append({"episode": episode, "path": str(path), "order": order, **v})
    best = max(scored, key=lambda c: (c["success_rate"], sign * c["score_mean"], -c["order"]))
    result = rollout(
        task,
        load_policy(Path(best["path"]), task),
        task.evaluation_states(eval_states),
        policy_name="early-stop",
    )
    return {
        "run": str(run_dir),
        "rule": "max validation success, then mean score (task direction), then earlier",
        "validation": scored,
        "chosen": {"episode": best["episode"], "path": best["path"]},
        "evaluation": {
            "n": eval_states,
            "score_mean": float(result.scores.mean()),
            "score_std": float(result.scores.std()),
            "success_rate": float(result.success.mean()),
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.early_stop",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("robot", help="the task the runs trained on, e.g. mountaincar-continuous")
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directories")
    parser.add_argument("--json", metavar="FILE", help="write every result to FILE")
    args = parser.parse_args(argv)
    prog = parser.prog
    try:
        task = load_task(args.robot)
        results = [best_on_validation(task, Path(run)) for run in args.runs]
    except RobotError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    for r in results:
        chosen = r["chosen"]["episode"]
        ev = r["evaluation"]
        print(
            f"{r['run']}: chosen {'final' if chosen is None else f'episode {chosen}'} "
            f"on validation; evaluation ({ev['n']} states) {ev['score_mean']:.1f} ± "
            f"{ev['score_std']:.1f}, success {ev['success_rate']:.1%}"
        )
    if args.json:  # written whole or not at all
        out = Path(args.json)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(json.dumps(results, indent=2) + "\n")
        os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
