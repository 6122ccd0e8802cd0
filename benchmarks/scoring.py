"""A policy's scores as the store keeps them, and on the validation states.

:func:`stored_evaluation` turns an evaluation on the fixed evaluation states into the
store's :class:`benchmarks.store.Evaluation`; :func:`validation_score` scores a policy on
the task's validation states (``Task.validation_states``), the only states any choice
(a configuration, an early-stopped snapshot) is made on."""

from __future__ import annotations

from typing import Any

from benchmarks.store import Evaluation

VALIDATION_STATES = 200


def stored_evaluation(which: str, result: Any) -> Evaluation:
    s = result.summary()
    return Evaluation(
        which=which,
        initial_states=result.initial_states,
        scores=result.scores,
        lengths=result.lengths,
        success=result.success,
        summary={
            "policy": result.policy,
            "score_mean": s["score_mean"],
            "score_std": s["score_std"],
            "score_median": s["score_median"],
            "success_rate": s["success_rate"],
            "higher_is_better": s["higher_is_better"],
            "wall_time_s": s["wall_time_s"],
            "env_steps": s["env_steps"],
        },
    )


def validation_score(task: Any, policy: Any, n: int = VALIDATION_STATES) -> dict[str, Any]:
    """A policy on ``n`` validation states (``Task.validation_states``: the training
    distribution on a stream of their own). Configurations are chosen by the final
    policy's (``python -m benchmarks.select``) and early-stopped policies by every
    candidate's (:func:`choose_on_validation`), never by the evaluation set."""
    from rpcl.evaluation import rollout

    result = rollout(task, policy, task.validation_states(n), policy_name="validation")
    return {
        "n": n,
        "score_mean": float(result.scores.mean()),
        "success_rate": float(result.success.mean()),
    }
