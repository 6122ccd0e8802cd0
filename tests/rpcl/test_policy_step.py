"""The actor-critic's step per episode: the default is Algorithm 1's one actor and one critic
step on Monte-Carlo advantages (lines 17-18); ``policy_epochs``, ``ppo_clip``,
``critic_epochs``, ``policy_minibatches`` and ``gae_lambda`` reuse an episode's data more."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from rpcl.actor_critic import (
    ActorCritic,
    Trajectory,
    _discounted_cumsum,
    actor_objective,
    clipped_objective,
    gae_advantages,
)
from rpcl.config import ConfigError
from tests.helpers import PointTask, small_config


def episode(T: int = 5, truncated: bool = True, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    return Trajectory(
        obs=rng.uniform(-0.2, 0.2, size=(T + 1, 1)).astype(np.float32),
        actions=rng.integers(0, 2, size=T),
        env_rewards=rng.normal(size=T).astype(np.float32),
        truncated=truncated,
        failed=not truncated,
    )


def learner(**kw) -> ActorCritic:
    return ActorCritic(PointTask(), small_config(reward_source="env", **kw), seed=0)


def params(ac: ActorCritic) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for m in (ac.policy, ac.critic) for p in m.parameters()])


def reference_step(ac: ActorCritic, traj: Trajectory) -> None:
    """Algorithm 1's step as ``policy_step`` was written before the options (the default
    must stay this, bit for bit): returns minus V̂, one actor step, one critic step."""
    c = ac.config
    rewards = ac.step_rewards(traj)
    obs = torch.as_tensor(traj.obs[:-1])
    tail = 0.0
    if traj.truncated and c.bootstrap_truncation:
        with torch.no_grad():
            tail = float(ac.critic(torch.as_tensor(traj.obs[-1:]))[0])
    returns = _discounted_cumsum(rewards.numpy().astype(np.float64), c.gamma, tail)
    returns_t = torch.as_tensor(returns, dtype=torch.float32)
    values = ac.critic(obs)
    advantage = (returns_t - values).detach()
    if c.advantage_norm and traj.length > 1:
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
    dist = ac.policy.distribution(obs)
    log_prob = dist.log_prob(ac._action_tensor(traj.actions))
    actor_loss = actor_objective(log_prob, advantage, dist.entropy(), c.entropy_coef, c.policy_loss)
    critic_loss = nn.functional.mse_loss(values, returns_t)
    ac.policy_opt.zero_grad()
    actor_loss.backward()
    ac.policy_opt.step()
    ac.critic_opt.zero_grad()
    critic_loss.backward()
    ac.critic_opt.step()


@pytest.mark.parametrize("truncated", [True, False])
def test_default_step_is_algorithm_1s_bit_for_bit(truncated):
    new, old = learner(), learner()
    for seed in range(3):
        traj = episode(truncated=truncated, seed=seed)
        new.policy_step(traj)
        reference_step(old, traj)
        assert torch.equal(params(new), params(old))


def test_one_clipped_epoch_is_the_plain_step():
    plain, clipped = learner(), learner(ppo_clip=0.2)
    plain.policy_step(episode())
    clipped.policy_step(episode())
    assert torch.equal(params(plain), params(clipped))


def adam_steps(opt: torch.optim.Optimizer) -> int:
    return int(next(iter(opt.state.values()))["step"])


@pytest.mark.parametrize(
    ("options", "actor_steps", "critic_steps"),
    [
        ({"policy_epochs": 3, "ppo_clip": 0.2}, 3, 1),
        ({"policy_epochs": 3}, 3, 1),  # unclipped reuse
        ({"critic_epochs": 4}, 1, 4),
        ({"policy_epochs": 2, "critic_epochs": 3, "policy_minibatches": 2}, 4, 6),
        ({"policy_minibatches": 50}, 5, 5),  # at most one minibatch per step of the episode
    ],
)
def test_epochs_and_minibatches_count_the_gradient_steps(options, actor_steps, critic_steps):
    ac = learner(**options)
    before = params(ac)
    ac.policy_step(episode(T=5))
    assert adam_steps(ac.policy_opt) == actor_steps
    assert adam_steps(ac.critic_opt) == critic_steps
    assert not torch.equal(before, params(ac))


def test_critic_epochs_fit_the_returns_closer():
    losses = []
    for epochs in (1, 20):
        ac = learner(critic_epochs=epochs)
        traj = episode(T=5, truncated=False)
        ac.policy_step(traj)
        returns = _discounted_cumsum(traj.env_rewards.astype(np.float64), ac.config.gamma, 0.0)
        with torch.no_grad():
            v = ac.critic(torch.as_tensor(traj.obs[:-1])).numpy()
        losses.append(float(np.mean((v - returns) ** 2)))
    assert losses[1] < losses[0]


def test_clipped_objective_has_the_plain_gradient_at_the_old_policy():
    lp = torch.tensor([-1.0, -2.0, -0.5], requires_grad=True)
    adv, ent = torch.tensor([1.0, -1.0, 0.5]), torch.zeros(3)
    (g_plain,) = torch.autograd.grad(actor_objective(lp, adv, ent, 0.0, "mean"), lp)
    clipped = clipped_objective(lp, lp.detach(), adv, ent, 0.0, "mean", 0.2)
    (g_clip,) = torch.autograd.grad(clipped, lp)
    torch.testing.assert_close(g_plain, g_clip)


def test_clipped_objective_stops_a_ratio_past_the_clip_in_the_advantages_direction():
    old = torch.zeros(4)
    # ratios e^0.5 ≈ 1.65 and e^-0.5 ≈ 0.61, outside [0.8, 1.2]
    lp = torch.tensor([0.5, 0.5, -0.5, -0.5], requires_grad=True)
    adv = torch.tensor([1.0, -1.0, 1.0, -1.0])
    loss = clipped_objective(lp, old, adv, torch.zeros(4), 0.0, "sum", 0.2)
    (g,) = torch.autograd.grad(loss, lp)
    # r > 1 + ε with Â > 0, and r < 1 − ε with Â < 0: clipped, no gradient; the other two
    # (the step went the wrong way) keep the unclipped gradient −r Â.
    assert g[0] == 0 and g[3] == 0
    torch.testing.assert_close(g[1], torch.exp(torch.tensor(0.5)))
    torch.testing.assert_close(g[2], -torch.exp(torch.tensor(-0.5)))


def test_gae_at_lambda_one_is_the_return_minus_v_and_at_zero_the_td_error():
    r = torch.tensor([1.0, -0.5, 2.0, 0.3])
    v = torch.tensor([0.2, 0.1, -0.4, 0.7])
    tail, gamma = 0.9, 0.95
    mc = _discounted_cumsum(r.numpy().astype(np.float64), gamma, tail) - v.numpy()
    np.testing.assert_allclose(gae_advantages(r, v, tail, gamma, 1.0).numpy(), mc, atol=1e-6)
    td = r.numpy() + gamma * np.append(v.numpy()[1:], tail) - v.numpy()
    np.testing.assert_allclose(gae_advantages(r, v, tail, gamma, 0.0).numpy(), td, atol=1e-6)


def test_gae_changes_the_step():
    mc, gae = learner(), learner(gae_lambda=0.5)
    mc.policy_step(episode())
    gae.policy_step(episode())
    assert not torch.equal(params(mc), params(gae))


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("policy_epochs", 0),
        ("critic_epochs", 0),
        ("policy_minibatches", 0),
        ("ppo_clip", 0.0),
        ("ppo_clip", 1.0),
        ("gae_lambda", -0.1),
        ("gae_lambda", 1.5),
    ],
)
def test_out_of_range_options_are_refused_by_name(name, value):
    with pytest.raises(ConfigError, match=name):
        small_config(**{name: value})
