"""Checkpoints of a training run, and the learned policy they hold for evaluation."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from robots import RobotError, Task
from rpcl.config import make_config
from rpcl.networks import NumpyActor, Policy

if TYPE_CHECKING:
    from rpcl.baselines.maxent import TabularPolicy

CHECKPOINT_NAME = "checkpoint.pt"


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Write atomically: a crash mid-write never leaves a broken checkpoint behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def save_snapshot(path: str | Path, learner: Any) -> None:
    """Save only what evaluation needs (policy, config, and the reward net if any)."""
    if hasattr(learner, "evaluation_state"):  # a learner whose policy is no Policy (maxent)
        save_checkpoint(path, {"learner": learner.evaluation_state()})
        return
    state = {
        "task": learner.task.task_id,
        "config": learner.config.as_dict(),
        "episode": learner.episode,
        "policy": learner.policy.state_dict(),
    }
    if hasattr(learner, "reward"):
        state["reward"] = learner.reward.state_dict()
    save_checkpoint(path, {"learner": state})


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.is_file():
        raise RobotError(f"no checkpoint at {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:
        raise RobotError(f"cannot read checkpoint {path}: {exc}") from exc


class LearnedPolicy:
    """A trained policy as a batched evaluation policy: greedy actions (argmax / mean)."""

    def __init__(self, policy: Policy, greedy: bool = True, seed: int = 0) -> None:
        self.actor = NumpyActor(policy)
        self.greedy = greedy
        self.rng = np.random.default_rng(seed)

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        pass

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        raw = (
            self.actor.greedy(observation)
            if self.greedy
            else self.actor.sample(observation, self.rng)
        )
        return self.actor.to_env(raw)


def load_policy(path: str | Path, task: Task, greedy: bool = True) -> LearnedPolicy | TabularPolicy:
    """The policy of checkpoint ``path`` (file or run directory), checked against ``task``.

    A ``"kind": "maxent"`` checkpoint holds a tabular policy
    (:class:`rpcl.baselines.maxent.TabularPolicy`) instead of a :class:`Policy` network.
    """
    state = load_checkpoint(path)
    learner = state.get("learner", state)
    if learner.get("task") != task.task_id:
        raise RobotError(
            f"checkpoint {path} was trained on {learner.get('task')!r}, not {task.task_id!r}"
        )
    if learner.get("kind") == "maxent":
        from rpcl.baselines.maxent import TabularPolicy

        return TabularPolicy.from_checkpoint(learner, greedy=greedy)
    config = make_config(learner["config"])
    policy = Policy(task.observation_dim, config.policy_hidden, task.action_spec)
    policy.load_state_dict(learner["policy"])
    return LearnedPolicy(policy, greedy=greedy)
