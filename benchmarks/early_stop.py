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
good policy on the way. The choice is :func:`benchmarks.cell.choose_on_validation`, the
same one a suite with ``early_stop = true`` runs in each learner cell after training (its
result is stored as the cell's ``early-stop`` evaluation and reported beside the final
policy's).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from benchmarks.cell import EARLY_STOP_RULE, candidates, choose_on_validation
from robots import RobotError, load_task

__all__ = ["best_on_validation", "candidates", "choose_on_validation", "main"]


def best_on_validation(task: Any, run_dir: Path, eval_states: int = 1000) -> dict[str, Any]:
    """Choose the candidate of ``run_dir`` best on validation states, then evaluate it.

    The choice is :func:`benchmarks.cell.choose_on_validation` (the one a suite's
    ``early_stop = true`` runs in every learner cell); only the chosen policy is then run
    on the first ``eval_states`` evaluation states. Returns the validation score of every
    candidate, the chosen one, and the chosen policy's evaluation result.
    """
    from rpcl.checkpoint import load_policy
    from rpcl.evaluation import evaluate

    scored, best = choose_on_validation(task, run_dir)
    result = evaluate(
        task, load_policy(Path(best["path"]), task), eval_states, policy_name="early-stop"
    )
    return {
        "run": str(run_dir),
        "rule": EARLY_STOP_RULE,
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
