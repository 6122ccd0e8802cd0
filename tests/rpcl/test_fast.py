"""The compiled one-copy roll-outs (rpcl.fast) give run_episode's trajectories bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robots import load_task
from robots.base import ActionSpec
from rpcl.actor_critic import ActorCritic
from rpcl.config import default_config
from rpcl.fast import CompiledEpisodes, forward_kernel
from rpcl.learner import RPCL
from rpcl.networks import NumpyActor, Policy
from rpcl.rollout import Trajectory, run_episode

pytestmark = pytest.mark.skipif(
    not CompiledEpisodes.available(load_task("cartpole"), load_task("cartpole").make_simulator(1)),
    reason="no numba or no NumPy OpenBLAS: roll-outs stay in Python",
)


def _same(a, b) -> None:
    assert a.obs.dtype == b.obs.dtype and np.array_equal(a.obs, b.obs)
    assert a.actions.dtype == b.actions.dtype and np.array_equal(a.actions, b.actions)
    assert np.array_equal(a.env_rewards, b.env_rewards)
    assert (a.failed, a.reached, a.truncated) == (b.failed, b.reached, b.truncated)
    assert a.score == b.score and type(a.score) is type(b.score)


@pytest.mark.parametrize(
    ("inputs", "hidden", "actions"),
    [(4, (32,), 2), (2, (128,), 3), (17, (256,), 5), (4, (64, 32), 2)],
)
def test_forward_kernel_is_numpy_actor_forward_bit_for_bit(inputs, hidden, actions) -> None:
    torch.manual_seed(inputs)
    policy = Policy(inputs, hidden, ActionSpec("discrete", n=actions))
    policy.net[0].set(np.linspace(-1, 1, inputs), np.linspace(0.5, 2, inputs))
    actor = NumpyActor(policy)
    task = load_task("cartpole")
    center, inv, W, b, h, x, _ = CompiledEpisodes(task, task.make_simulator(1))._arrays(actor)
    forward = forward_kernel()
    rows = np.random.default_rng(0).normal(scale=3.0, size=(2000, inputs))
    for row in rows:
        forward(row, center, inv, W, b, h, x)
        assert np.array_equal(h[-1], actor.forward(row[None])[0])


@pytest.mark.parametrize("tol", [None, 1.0])  # 1.0: every action decided by NumPy's exp
@pytest.mark.parametrize("task_id", ["cartpole", "mountaincar"])
def test_compiled_episode_is_run_episode(task_id, tol) -> None:
    task = load_task(task_id)
    task.time_limit = 400
    sim = task.make_simulator(1)
    compiled = CompiledEpisodes(task, sim)
    if tol is not None:
        compiled.tol = tol
    torch.manual_seed(1)
    policy = Policy(task.observation_dim, (32,), task.action_spec)
    policy.net[0].set(*task.observation_normalizer())
    actor = NumpyActor(policy)
    s0 = task.sample_initial_states(np.random.default_rng(5), 6)
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    steps = 0
    for row in s0:
        want = run_episode(task, task.make_simulator(1), lambda o: actor.sample(o, rng_a), row)
        got = Trajectory(**compiled.run(actor, rng_b, row))
        _same(got, want)
        steps += got.length
    assert rng_a.random() == rng_b.random()  # the same draws, in the same order
    assert compiled.rechecked == (steps if tol == 1.0 else 0)


def test_training_takes_the_compiled_path_with_the_same_numbers(monkeypatch) -> None:
    task = load_task("cartpole")
    task.time_limit = 200
    config = default_config("cartpole", episodes=6, reward_source="constant")

    def run(compiled: bool):
        monkeypatch.setattr(ActorCritic, "compiled_rollouts", compiled)
        learner = RPCL(task, config, None, seed=2)
        learner.train()
        return learner

    fast, slow = run(True), run(False)
    assert isinstance(fast._compiled, CompiledEpisodes) and slow._compiled is None
    for a, b in zip(fast.policy.parameters(), slow.policy.parameters(), strict=True):
        assert torch.equal(a, b)
    assert fast.env_steps == slow.env_steps > 6
    assert fast.rng.random() == slow.rng.random()


def test_tasks_without_a_kernel_and_wider_actions_stay_in_python() -> None:
    for task_id in ("walker", "crazyflie", "crazyflie-continuous"):
        task = load_task(task_id)
        assert not CompiledEpisodes.available(task, task.make_simulator(1))
    for task_id in ("cartpole-continuous", "mountaincar-continuous"):
        cont = load_task(task_id)
        assert CompiledEpisodes.available(cont, cont.make_simulator(1))  # one dimension
    wide = NumpyActor(Policy(2, (8,), ActionSpec("continuous", low=(-1.0,) * 2, high=(1.0,) * 2)))
    assert not CompiledEpisodes.supports(wide)
    assert ActorCritic.compiled_rollouts  # on by default


@pytest.mark.parametrize("task_id", ["mountaincar-continuous", "cartpole-continuous"])
def test_compiled_gaussian_episode_is_run_episode(task_id) -> None:
    """A one-dimensional Gaussian policy: the same draws, clipped actions and trajectory."""
    task = load_task(task_id)
    task.time_limit = 500
    compiled = CompiledEpisodes(task, task.make_simulator(1))
    torch.manual_seed(1)
    policy = Policy(task.observation_dim, (32,), task.action_spec)
    policy.net[0].set(*task.observation_normalizer())
    with torch.no_grad():
        policy.net[-1].bias[1] = 1.0  # log σ ~ 1: many samples beyond the bounds, clipped
    actor = NumpyActor(policy)
    assert compiled.supports(actor)
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    clipped = 0
    for row in task.sample_initial_states(np.random.default_rng(5), 4):
        act = lambda o: actor.to_env(actor.sample(o, rng_a))  # noqa: E731
        want = run_episode(task, task.make_simulator(1), act, row)
        got = Trajectory(**compiled.run(actor, rng_b, row))
        _same(got, want)
        assert got.actions.shape == (got.length, 1)
        clipped += int(np.isin(np.abs(got.actions), np.abs(task.action_spec.high)).sum())
    assert rng_a.random() == rng_b.random()
    assert clipped > 0
