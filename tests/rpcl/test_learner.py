"""The learner's loop: demonstration counts, controls, determinism, resume, divergence."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from robots import RobotError, load_task
from rpcl.actor_critic import ActorCritic
from rpcl.config import default_config
from rpcl.learner import RPCL, NonFiniteError, Trajectory
from rpcl.sources import OnlineDemonstrations
from rpcl.utility import fibonacci, reward_update_episodes, stereo_utility
from tests.helpers import Alternate, PointTask, small_config


@pytest.mark.slow  # 5000 episodes
def test_demonstration_count_follows_the_schedule():
    task = PointTask()
    demos = OnlineDemonstrations(task, Alternate())
    learner = RPCL(task, small_config(episodes=5000, min_episodes=200), demos, seed=1)
    result = learner.train()
    # K = 1, E = 5000: at most K x |{F_i < E}| = 20 demonstrations (Section 3.3)
    assert result["demonstrations"] == demos.count == len(fibonacci(5000)) == 20
    assert result["reward_updates"] == 20
    assert learner.rho == pytest.approx(0.99 * 0.99**20)


def test_rho_zero_uses_no_demonstrations_and_frozen_and_constant_rewards_stay_put():
    task = PointTask()
    demos = OnlineDemonstrations(task, Alternate())
    learner = RPCL(task, small_config(rho=0.0, episodes=40), demos, seed=0)
    before = [p.clone() for p in learner.reward.parameters()]
    learner.train()
    assert demos.count == 0 and learner.demonstrations_used == 0
    assert learner.reward_updates > 0  # φ still moves on the first term of eq. 6
    assert any(
        not torch.equal(a, b) for a, b in zip(before, learner.reward.parameters(), strict=True)
    )

    frozen = RPCL(task, small_config(reward_source="frozen", episodes=40), None, seed=0)
    before = [p.clone() for p in frozen.reward.parameters()]
    frozen.train()
    assert all(torch.equal(a, b) for a, b in zip(before, frozen.reward.parameters(), strict=True))
    assert frozen.reward_updates == 0

    const = RPCL(task, small_config(reward_source="constant", episodes=3), None, seed=0)
    traj = const._episode(const.actor)
    assert torch.equal(const.step_rewards(traj), torch.ones(traj.length))


def test_rpcl_needs_a_demonstration_source():
    with pytest.raises(ValueError, match="demonstration"):
        RPCL(PointTask(), small_config(), None)


def test_same_seed_same_numbers_and_training_never_uses_the_evaluation_set():
    task = load_task("cartpole")
    runs = []
    for _ in range(2):
        config = default_config("cartpole", episodes=8, reward_source="env")
        learner = RPCL(task, config, None, seed=3)
        stats = []
        learner.train(callback=stats.append)
        runs.append([(s["length"], s["actor_loss"]) for s in stats])
    assert runs[0] == runs[1]
    draws = task.training_rng(0).uniform(size=5)
    assert not np.allclose(draws, task.evaluation_states(1)[0, :1])
    eval_set = task.evaluation_states()
    train_s0 = task.sample_initial_states(task.training_rng(0), 50)
    assert not any((np.abs(eval_set - s).max(axis=1) < 1e-15).any() for s in train_s0)


def _random_trajectories(task, learner, n):
    out = []
    for i in range(n):
        rng = np.random.default_rng(i)
        act = lambda obs, rng=rng: rng.integers(0, 2, size=1)  # noqa: E731
        from rpcl.learner import run_episode

        out.append(run_episode(task, learner.sim, act, learner.draw_s0()))
    return out


def test_short_cartpole_run_ranks_demonstrations_above_random():
    from controllers import load_demonstrator

    task = load_task("cartpole")
    demo_policy = load_demonstrator("lqr-paper", task)
    demos = OnlineDemonstrations(task, demo_policy, "lqr-paper")
    learner = RPCL(task, default_config("cartpole", episodes=60), demos, seed=0)
    learner.train()
    # One demonstration per φ step: K per reward step of the Fibonacci schedule.
    updates = reward_update_episodes(learner.episode)
    assert learner.demonstrations_used == len(updates) * learner.config.reward_steps > 0

    def utility(traj: Trajectory) -> float:
        with torch.no_grad():
            return float(
                stereo_utility(learner.reward(learner.reward_features(traj)), (0.9, 0.995))
            )

    demo_u = [utility(demos.demonstrate(learner.draw_s0())) for _ in range(5)]
    rand_u = [utility(t) for t in _random_trajectories(task, learner, 5)]
    assert min(demo_u) > max(rand_u)


def test_train_run_resumes_to_the_same_result(tmp_path):
    from rpcl.train import train_run

    kw = {"method": "ac-env", "seed": 5, "progress": False}
    full = train_run("cartpole", episodes=12, out=tmp_path / "full", **kw)
    train_run("cartpole", episodes=6, out=tmp_path / "part", **kw)
    resumed = train_run("cartpole", episodes=12, out=tmp_path / "part", **kw)
    assert resumed["env_steps"] == full["env_steps"]
    rows = lambda p: list(csv.DictReader(open(p / "curve.csv")))  # noqa: E731
    a, b = rows(tmp_path / "full"), rows(tmp_path / "part")
    assert [r["length"] for r in a] == [r["length"] for r in b]
    assert [r["actor_loss"] for r in a] == [r["actor_loss"] for r in b]


def test_divergence_stops_with_a_clear_message_and_keeps_the_checkpoint(tmp_path, monkeypatch):
    from rpcl import train as train_mod

    calls = {"n": 0}
    original = ActorCritic.policy_step

    def exploding(self, traj, source=None):
        calls["n"] += 1
        if calls["n"] > 4:
            raise NonFiniteError("policy loss is not finite (nan)")
        return original(self, traj, source)

    monkeypatch.setattr(ActorCritic, "policy_step", exploding)
    with pytest.raises(RobotError, match="diverged at episode 5"):
        train_mod.train_run(
            "cartpole",
            method="ac-env",
            episodes=10,
            out=tmp_path,
            progress=False,
            checkpoint_every_s=0.0,
        )
    from rpcl.checkpoint import load_checkpoint

    assert load_checkpoint(tmp_path)["learner"]["episode"] == 4


class _RecordingDemonstrations(OnlineDemonstrations):
    """The online source, keeping every start it was asked to demonstrate from."""

    def __init__(self, task, policy):
        super().__init__(task, policy)
        self.starts: list[np.ndarray] = []

    def demonstrate_batch(self, s0):
        self.starts += [np.array(row) for row in s0]  # demonstrate() comes here too
        return super().demonstrate_batch(s0)


@pytest.mark.parametrize("reward_steps", [1, 3])
def test_visited_starts_demonstrate_from_states_the_learner_reached(reward_steps):
    """demo_starts="visited" with visited_fraction=1: every demonstration starts at a
    non-terminal state of a θ⁺ roll-out (line 27), and θ⁺ is rolled out again from it."""
    task = PointTask()
    demos = _RecordingDemonstrations(task, Alternate())
    config = small_config(
        episodes=8, reward_steps=reward_steps, demo_starts="visited", visited_fraction=1.0
    )
    learner = RPCL(task, config, demos, seed=0)
    policy = learner.policy_learner
    recorded, starts_of_plus = [], []
    original = policy.plus_rollouts

    def plus_rollouts(plus, s0, greedy, record_states=False):
        trajs = original(plus, s0, greedy, record_states)
        if record_states:
            recorded.extend(t.states.copy() for t in trajs)
        else:
            starts_of_plus.extend(np.array(row) for row in s0)
        return trajs

    policy.plus_rollouts = plus_rollouts
    learner.train()
    assert len(demos.starts) == learner.demonstrations_used > 0
    assert len(recorded) == len(demos.starts)  # one recorded roll-out per demonstration
    for start, states in zip(demos.starts, recorded, strict=True):
        assert any(np.array_equal(start, s) for s in states[:-1])  # a non-terminal state
    # θ⁺ started again from each moved start (all of them, at visited_fraction = 1)
    assert [s.tolist() for s in starts_of_plus] == [s.tolist() for s in demos.starts]
    # some start is not an initial state: the walk leaves [-0.05, 0.05] after one step
    assert any(abs(float(s[0])) > 0.05 for s in demos.starts)


def test_visited_starts_need_a_probability():
    with pytest.raises(ValueError, match="visited_fraction"):
        small_config(visited_fraction=1.5)
    with pytest.raises(ValueError, match="demo_starts"):
        small_config(demo_starts="anywhere")
