"""The mathematics of RPCL against hand computation and torch autograd."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rpcl.config import ConfigError, default_config, parse_overrides
from rpcl.utility import (
    FibonacciSchedule,
    discounted_return,
    eq8_weights,
    fibonacci,
    reward_update_episodes,
    stereo_utility,
)


def test_discounted_return_and_stereo_utility_by_hand():
    r = torch.tensor([1.0, 2.0, 3.0])
    # G(τ, 0.5) = 1 + 0.5·2 + 0.25·3 = 2.75 ; G(τ, 1) = 6
    G = discounted_return(r, [0.5, 1.0])
    assert torch.allclose(G, torch.tensor([2.75, 6.0]))
    # eq. 3: U = (2.75 + 6) / 2
    assert float(stereo_utility(r, [0.5, 1.0])) == pytest.approx(4.375)
    assert float(stereo_utility(r, [0.9])) == pytest.approx(1 + 0.9 * 2 + 0.81 * 3)


def test_fibonacci_schedule_update_episodes():
    assert fibonacci(20) == [0, 1, 1, 2, 3, 5, 8, 13]
    # if episode >= F[index]: index += 1 — one check per episode (Algorithm 1, 21-22)
    assert reward_update_episodes(40) == [1, 2, 3, 4, 5, 6, 8, 13, 21, 34]
    updates = reward_update_episodes(5000)
    # at most K x |{F_i < E}| reward steps with K = 1 (Section 3.3)
    assert len(updates) == len(fibonacci(5000)) == 20
    s = FibonacciSchedule()
    assert [s.due(e) for e in (1, 2, 3)] == [True, True, True]


def _eq6_loss(net, inventory, plus, demo, gamma, gammas, rho):
    """Eq. 6 written with G and U: −(1−ρ)·mean_k G(τ_k, γ) + ρ·(U(τ⁺) − U(τ*))."""
    first = torch.stack([discounted_return(net(x), [gamma])[0] for x in inventory]).mean()
    D = stereo_utility(net(plus), gammas) - stereo_utility(net(demo), gammas)
    return -(1 - rho) * first + rho * D


def test_eq8_gradient_equals_autograd_of_eq6():
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 1))
    g = lambda x: net(x).squeeze(-1)  # noqa: E731
    inventory = [torch.randn(7, 4), torch.randn(3, 4)]
    plus, demo = torch.randn(5, 4), torch.randn(9, 4)
    gamma, gammas, rho = 0.99, (0.9, 0.995), 0.7

    net.zero_grad()
    _eq6_loss(g, inventory, plus, demo, gamma, gammas, rho).backward()
    autograd = [p.grad.clone() for p in net.parameters()]

    inv_w, plus_w, demo_w = eq8_weights([7, 3], 5, 9, gamma, gammas, rho)
    x = torch.cat([*inventory, plus, demo])
    w = torch.as_tensor(np.concatenate([*inv_w, plus_w, demo_w]), dtype=torch.float32)
    net.zero_grad()
    (w * g(x)).sum().backward()
    for a, b in zip(autograd, [p.grad for p in net.parameters()], strict=True):
        assert torch.allclose(a, b, atol=1e-6)


def test_config_defaults_and_validation():
    c = default_config("cartpole")
    assert (c.rho, c.eta, c.gamma, c.gammas, c.min_episodes) == (
        0.99,
        0.99,
        0.995,
        (0.9, 0.995),
        200,
    )
    assert (c.reward_steps, c.episodes, c.reward_lr, c.policy_lr) == (1, 5000, 0.1, 0.01)
    assert (c.n_samples, c.capacity, c.policy_hidden, c.reward_hidden) == (1, 1000, (32,), (32,))
    w = default_config("walker")
    assert w.reward_steps == 200 and w.gammas == (0.9, 0.99, 0.995) and w.reward_hidden == (64, 32)
    for bad, name in [
        ({"rho": 1.0}, "rho"),
        ({"gammas": (0.9, 1.5)}, "gammas"),
        ({"n_samples": 5, "capacity": 4}, "n_samples"),
        ({"policy_lr": 0.0}, "policy_lr"),
        ({"reward_scale": "huge"}, "reward_scale"),
    ]:
        with pytest.raises(ConfigError, match=name):
            default_config("cartpole", **bad)
    with pytest.raises(ConfigError, match="unknown hyper-parameter"):
        default_config("cartpole", learning_rate=1)
    assert parse_overrides(["gammas=0.9,0.99", "rho=0.5", "advantage_norm=false"]) == {
        "gammas": (0.9, 0.99),
        "rho": 0.5,
        "advantage_norm": False,
    }
    with pytest.raises(ConfigError, match="rho"):
        parse_overrides(["rho=abc"])
