"""The frozen-reward control starts from RPCL's own initial reward φ₀ on every seed.

That is what makes a seed pair readable: where frozen-reward fails and RPCL succeeds from
the same φ₀, learning φ (Algorithm 1, lines 29-30) is what changed the outcome.
"""

from __future__ import annotations

import pytest
import torch

from rpcl.learner import RPCL
from rpcl.train import build_config, load_task, make_demonstrations


def reward_parameters(method: str, overrides: dict, seed: int) -> torch.Tensor:
    task = load_task("mountaincar-absorbing")
    config = build_config(task, method, dict(overrides, episodes=10))
    learner = RPCL(task, config, make_demonstrations(task, "energy", config, seed), seed)
    return torch.cat([p.detach().flatten() for p in learner.reward.parameters()])


@pytest.mark.parametrize("seed", [0, 3])
def test_frozen_reward_is_rpcl_initial_reward(seed):
    recommended = {"reward_optimizer": "adam", "reward_lr": 0.01}
    rpcl = reward_parameters("rpcl", recommended, seed)
    frozen = reward_parameters("frozen-reward", {}, seed)
    assert torch.equal(rpcl, frozen)
    other_seed = reward_parameters("frozen-reward", {}, seed + 1)
    assert not torch.equal(frozen, other_seed)
