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
good policy on the way. The choice is :func:`choose_on_validation` below, the same one a
suite with ``early_stop = true`` runs in each learner cell after training
(:func:`evaluate_early_stop`: its result is stored as the cell's ``early-stop`` evaluation
and reported beside the final policy's).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from benchmarks.scoring import stored_evaluation, validation_score
from benchmarks.snapshots import snapshot_files
from benchmarks.store import EARLY_STOP, Evaluation
from benchmarks.suite import Cell
from robots import RobotError, load_task
from rpcl.files import write_atomic

EARLY_STOP_RULE = "max validation success, then mean score (task direction), then earlier"


def candidates(run_dir: Path) -> list[tuple[int | None, Path]]:
    """The run's snapshots in episode order, then its final checkpoint (episode None)."""
    from rpcl.checkpoint import CHECKPOINT_NAME

    found: list[tuple[int | None, Path]] = list(snapshot_files(run_dir))
    final = run_dir / CHECKPOINT_NAME
    if not found and not final.exists():
        raise RobotError(f"{run_dir}: no snapshots and no {CHECKPOINT_NAME}: not a run directory")
    return [*found, *([(None, final)] if final.exists() else [])]


def choose_on_validation(
    task: Any, run_dir: Path, known: dict[Path, dict[str, Any]] | None = None
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Early stopping on validation states: score every candidate of ``run_dir``
    (:func:`candidates`) with :func:`validation_score` and pick one by
    :data:`EARLY_STOP_RULE`. ``known`` maps a candidate's path to its
    :func:`validation_score` already computed (a cell's final checkpoint), which is then
    not rolled out again.

    The rule: the highest validation success rate, then the better mean validation score
    in the task's direction, then the earlier candidate (the final checkpoint is the
    last). Only validation states are read here: the evaluation set never enters the
    choice (the experimenter's model selection, outside the learner).

    Returns
    -------
    scored, chosen
        Every candidate's ``{"episode", "path", "order", "n", "score_mean",
        "success_rate"}`` in candidate order (episode None: the final checkpoint), and
        the chosen one of them.
    """
    from rpcl.checkpoint import load_policy

    sign = 1.0 if task.higher_is_better else -1.0
    scored = []
    known = {Path(p).resolve(): v for p, v in (known or {}).items()}
    for order, (episode, path) in enumerate(candidates(run_dir)):
        v = known.get(path.resolve()) or validation_score(task, load_policy(path, task))
        scored.append({"episode": episode, "path": str(path), "order": order, **v})
    best = max(scored, key=lambda c: (c["success_rate"], sign * c["score_mean"], -c["order"]))
    return scored, best


def evaluate_early_stop(
    task: Any,
    run_dir: Path,
    cell: Cell,
    final: Evaluation,
    known: dict[Path, dict[str, Any]] | None = None,
) -> Evaluation:
    """The early-stopped policy of a run: chosen on validation states
    (:func:`choose_on_validation`), then evaluated on the same first ``eval_states``
    evaluation states as the final policy (``which = "early-stop"``; the final policy's
    evaluation is reused when the final checkpoint is chosen). ``known``: validation
    scores already computed, as :func:`choose_on_validation` takes them.

    Its summary holds the choice: the rule, the chosen episode (None: the final
    checkpoint) and file, and every candidate's validation score (files relative to the
    run directory).
    """
    from rpcl.checkpoint import load_policy
    from rpcl.evaluation import evaluate

    scored, best = choose_on_validation(task, run_dir, known)

    def rel(path: str) -> str:
        p = Path(path)
        return str(p.relative_to(run_dir)) if p.is_relative_to(run_dir) else str(p)

    if best["episode"] is None:
        ev = Evaluation(
            EARLY_STOP,
            final.initial_states,
            final.scores,
            final.lengths,
            final.success,
            {**final.summary, "policy": f"{cell.method}:{EARLY_STOP}"},
        )
    else:
        policy = load_policy(Path(best["path"]), task)
        name = f"{cell.method}:{EARLY_STOP}"
        result = evaluate(task, policy, cell.eval_states, policy_name=name)
        if result.initial_states != final.initial_states:
            raise RuntimeError(f"{best['path']} was evaluated on other states than final")
        ev = stored_evaluation(EARLY_STOP, result)
    ev.summary["early_stop"] = {
        "rule": EARLY_STOP_RULE,
        "chosen_episode": best["episode"],
        "chosen_file": rel(best["path"]),
        "final_episode": cell.episodes,
        "validation": [
            {
                "episode": c["episode"],
                "file": rel(c["path"]),
                "n": c["n"],
                "score_mean": c["score_mean"],
                "success_rate": c["success_rate"],
            }
            for c in scored
        ],
    }
    return ev


def best_on_validation(task: Any, run_dir: Path, eval_states: int = 1000) -> dict[str, Any]:
    """Choose the candidate of ``run_dir`` best on validation states, then evaluate it.

    The choice is :func:`choose_on_validation` (the one a suite's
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
        write_atomic(Path(args.json), json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
