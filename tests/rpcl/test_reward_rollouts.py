"""The batched reward step (K roll-outs at once, for speed): the same numbers as the
sequential one where the random-number order allows, the same distribution where it does
not."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2_contingency

from controllers import load_demonstrator
from robots import load_task
from rpcl.config import ConfigError, default_config
from rpcl.learner import RPCL
from rpcl.networks import NumpyActor, Policy
from rpcl.rollout import run_episode, run_episodes
from rpcl.sources import OnlineDemonstrations
from tests.helpers import Alternate, PointTask, small_config


def _same_trajectory(a, b) -> None:
    assert a.obs.dtype == b.obs.dtype and np.array_equal(a.obs, b.obs)
    assert np.array_equal(a.actions, b.actions)
    assert np.array_equal(a.env_rewards, b.env_rewards)
    assert (a.failed, a.reached, a.truncated, a.score) == (
        b.failed,
        b.reached,
        b.truncated,
        b.score,
    )


@pytest.mark.parametrize("task_id", ["cartpole", "point"])
def test_run_episodes_gives_run_episode_trajectories(task_id):
    """Row by row, the batched roll-out is the one-copy roll-out (greedy actor), including
    episodes that end while others go on (frozen rows) and episodes cut by the time limit."""
    task = PointTask() if task_id == "point" else load_task(task_id)
    task.time_limit = 5 if task_id == "point" else 300
    s0 = task.sample_initial_states(np.random.default_rng(5), 16)
    if task_id == "point":  # always push right: fail at once, later, or survive (x0 = -0.3)
        s0[:4] = [[0.2], [-0.2], [0.0], [-0.3]]
        act = lambda o: np.ones(len(o), dtype=np.int64)  # noqa: E731
    else:
        actor = NumpyActor(Policy(task.observation_dim, (16,), task.action_spec))
        act = lambda o: actor.to_env(actor.greedy(o))  # noqa: E731
    batch = run_episodes(task, task.make_simulator(len(s0)), act, s0)
    single = task.make_simulator(1)
    for row, traj in zip(s0, batch, strict=True):
        _same_trajectory(traj, run_episode(task, single, act, row))
    lengths = {t.length for t in batch}
    assert len(lengths) > 1, "the test needs episodes of different lengths"
    if task_id == "point":
        assert any(t.truncated for t in batch) and any(t.failed for t in batch)


def _cartpole_learner(mode: str, episodes: int) -> RPCL:
    task = load_task("cartpole")
    task.time_limit = 200
    config = default_config(
        "cartpole",
        episodes=episodes,
        reward_steps=4,
        plus_rollout="greedy",
        reward_rollouts=mode,
    )
    source = OnlineDemonstrations(task, load_demonstrator("lqr", task), "lqr")
    learner = RPCL(task, config, source, seed=2)
    learner.train()
    return learner


def test_batched_and_sequential_reward_steps_agree_exactly():
    """Greedy θ⁺ and a deterministic demonstrator: no random number is drawn by a roll-out,
    so the batched reward step must take the sequential one's φ steps exactly."""
    seq, bat = _cartpole_learner("sequential", 9), _cartpole_learner("batched", 9)
    assert seq.reward_updates == bat.reward_updates >= 5
    assert seq.demonstrations_used == bat.demonstrations_used == 4 * seq.reward_updates
    assert seq.margins == bat.margins
    assert seq.env_steps == bat.env_steps
    for name, p in seq.reward.state_dict().items():
        assert np.array_equal(p.numpy(), bat.reward.state_dict()[name].numpy()), name
    for name, p in seq.policy.state_dict().items():
        assert np.array_equal(p.numpy(), bat.policy.state_dict()[name].numpy()), name


def test_batched_sampled_rollouts_have_the_sequential_distribution():
    """Sampled θ⁺: the batch draws other action noise; its episodes must still follow the
    one-copy roll-outs' distribution (on the point task, chi-square)."""
    task = PointTask()
    learner = RPCL(task, small_config(), OnlineDemonstrations(task, Alternate()), seed=4)
    actor = NumpyActor(learner.policy)
    n = 3000
    s0 = task.sample_initial_states(np.random.default_rng(0), n)

    # Each episode as (length, number of right pushes): what its action noise decided.
    def key(t):
        return 6 * t.length + int(np.sum(t.actions))

    seq = [key(learner._episode(actor, s0=row)) for row in s0]
    bat = [key(t) for t in learner._episodes(actor, False, s0)]
    table = np.array([np.bincount(seq, minlength=36), np.bincount(bat, minlength=36)])
    table = table[:, table.sum(axis=0) > 0]
    assert table.shape[1] >= 6, "the test needs several kinds of episode"
    assert chi2_contingency(table).pvalue > 1e-3
    assert seq != bat  # other noise: not the same sequence


def test_reward_rollouts_is_validated():
    with pytest.raises(ConfigError, match="reward_rollouts"):
        default_config("cartpole", reward_rollouts="parallel")
