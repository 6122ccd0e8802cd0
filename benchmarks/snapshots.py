"""A run's policy snapshots (``snapshots/episode-NNNNNN.pt``, written by ``rpcl train``) and
their evaluation on the cell's evaluation states: a diagnostic of stability across training
that never feeds back into training or picks a policy."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from benchmarks.store import Evaluation, Snapshot
from benchmarks.suite import Cell

SNAPSHOT_DIR = "snapshots"


def snapshot_episode(path: Path) -> int | None:
    """The training episode of ``snapshots/episode-NNNNNN.pt`` (None for other names)."""
    stem = path.stem
    if not stem.startswith("episode-"):
        return None
    try:
        return int(stem[len("episode-") :])
    except ValueError:
        return None


def snapshot_files(run_dir: Path) -> list[tuple[int, Path]]:
    """A run's policy snapshots ``(episode, path)`` in episode order (empty without any)."""
    folder = run_dir / SNAPSHOT_DIR
    return sorted(
        (ep, p) for p in folder.glob("episode-*.pt") if (ep := snapshot_episode(p)) is not None
    )


def _same_policy(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two checkpoints' ``learner`` states hold the same policy weights."""
    import torch

    pa, pb = a.get("policy"), b.get("policy")
    if not isinstance(pa, dict) or not isinstance(pb, dict) or pa.keys() != pb.keys():
        return False
    for k in pa:
        x, y = pa[k], pb[k]
        if not (isinstance(x, torch.Tensor) and isinstance(y, torch.Tensor)):
            return False
        if x.shape != y.shape or not torch.equal(x, y):
            return False
    return True


def evaluate_snapshots(task: Any, run_dir: Path, cell: Cell, final: Evaluation) -> list[Snapshot]:
    """Evaluate every policy snapshot of a run on the cell's fixed evaluation states.

    ``rpcl.train.train_run`` saves the policy at 10 evenly spaced episodes in
    ``snapshots/episode-NNNNNN.pt``. Each is evaluated on the same first ``eval_states``
    states of the task's fixed set as the final policy (a diagnostic of stability across
    training: nothing here feeds back into training or picks a policy). A snapshot whose
    policy weights equal the final checkpoint's (the last one, usually) reuses the final
    evaluation instead of running it again.
    """
    from rpcl.checkpoint import CHECKPOINT_NAME, load_checkpoint, load_policy
    from rpcl.evaluation import evaluate

    paths = snapshot_files(run_dir)
    if not paths:
        return []
    final_state = load_checkpoint(run_dir / CHECKPOINT_NAME)
    final_learner = final_state.get("learner", final_state)
    out = []
    for episode, path in paths:
        start = time.perf_counter()
        state = load_checkpoint(path)
        learner = state.get("learner", state)
        if _same_policy(learner, final_learner):
            scores, success, reused = final.scores, final.success, True
            env_steps = final.summary.get("env_steps")
        else:
            policy = load_policy(path, task)
            name = f"{cell.method}:snapshot-{episode}"
            result = evaluate(task, policy, cell.eval_states, policy_name=name)
            if result.initial_states != final.initial_states:
                raise RuntimeError(f"snapshot {path} was evaluated on other states than final")
            scores, success, reused = result.scores, result.success, False
            env_steps = int(result.lengths.sum())
        out.append(
            Snapshot(
                episode=episode,
                initial_states=final.initial_states,
                scores=scores,
                success=success,
                summary={
                    "file": f"{SNAPSHOT_DIR}/{path.name}",
                    "same_as_final": reused,
                    "env_steps": env_steps,
                    "wall_time_s": round(time.perf_counter() - start, 3),
                },
            )
        )
    return out
