"""The batched vector environment: B copies in one simulator agree with B single environments."""

from __future__ import annotations

import numpy as np
import pytest

from robots import load_task
from rpcl.envs import RobotEnv
from rpcl.rollout import run_episode
from rpcl.vec_env import SourceRewards, TaskVecEnv


def _stream(task, seed: int):
    rng = task.training_rng(seed)
    return lambda: task.sample_initial_states(rng, 1)[0]


@pytest.mark.parametrize(
    "task_id",
    ["walker", "cartpole", "crazyflie", "mountaincar-absorbing", "walker-fallcost-absorbing"],
)
def test_batched_copies_agree_with_single_environments_step_by_step(task_id):
    """Same initial states, same actions: every observation, reward, end and reset of the
    B-copy VecEnv is the single gymnasium environment's (the MuJoCo batch to rounding)."""
    B, steps = 4, 120
    task = load_task(task_id)
    task.time_limit = 60  # several episodes per copy: the per-copy resets are exercised
    draws = _stream(task, seed=5)
    s0_log: list[np.ndarray] = []

    def draw():
        s0_log.append(draws())
        return s0_log[-1]

    vec = TaskVecEnv(task, B, draw)
    singles = [RobotEnv(load_task(task_id)) for _ in range(B)]
    for env in singles:
        env.task.time_limit = task.time_limit
    obs = vec.reset()
    for i, env in enumerate(singles):
        o, _ = env.reset(options={"initial_state": s0_log[i]})
        np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(steps):
        spec = task.action_spec
        if spec.discrete:
            actions = rng.integers(0, spec.n, size=B)
        else:
            actions = rng.uniform(spec.low, spec.high, size=(B, *spec.shape))
        vec.step_async(actions)
        obs, rewards, dones, infos = vec.step_wait()
        for i, env in enumerate(singles):
            o, r, term, trunc, _ = env.step(actions[i])
            assert bool(dones[i]) == (term or trunc)
            assert rewards[i] == pytest.approx(r, rel=1e-5, abs=1e-6)
            if dones[i]:
                np.testing.assert_allclose(infos[i]["terminal_observation"], o, atol=1e-5)
                assert infos[i]["TimeLimit.truncated"] == (trunc and not term)
                o, _ = env.reset(options={"initial_state": s0_log[B + resets]})
                resets += 1
            np.testing.assert_allclose(obs[i], o, rtol=1e-5, atol=1e-5)
    assert resets > 0


def test_finished_episodes_are_the_run_episode_trajectories():
    """A copy's recorded episode is what :func:`run_episode` records for the same s0 and
    actions: observations, actions, env rewards, flags and score."""
    task = load_task("cartpole")
    vec = TaskVecEnv(task, 1, _stream(task, seed=2))
    s0 = _stream(task, seed=2)()
    vec.reset()
    actions = []
    while not vec.finished:
        a = np.array([len(actions) % 2])
        actions.append(a)
        vec.step_async(a)
        vec.step_wait()
    traj = vec.pop_finished()[0]
    replay = iter(actions)
    ref = run_episode(task, task.make_simulator(1), lambda o: next(replay), s0)
    np.testing.assert_array_equal(traj.obs, ref.obs)
    np.testing.assert_array_equal(traj.actions, ref.actions)
    np.testing.assert_array_equal(traj.env_rewards, ref.env_rewards)
    assert (traj.failed, traj.reached, traj.truncated) == (ref.failed, ref.reached, ref.truncated)
    assert traj.score == pytest.approx(ref.score)
    assert vec.env_steps == ref.length


class _Marked:
    """A reward source that pays 7 per transition and records what it was asked."""

    def __init__(self):
        self.env_seen = []

    def transition_rewards(self, obs, actions, next_obs, env):
        self.env_seen.append(env)
        return np.full(len(obs), 7.0)


def test_the_reward_wrapper_replaces_the_environment_reward():
    task = load_task("cartpole")
    source = _Marked()
    env = SourceRewards(TaskVecEnv(task, 3, _stream(task, 0)), source)
    env.reset()
    for _ in range(30):
        env.step_async(np.zeros(3, dtype=np.int64))
        _, rewards, _, infos = env.step_wait()
        np.testing.assert_array_equal(rewards, 7.0)
        assert all("reward" not in k for info in infos for k in info)
    assert len(source.env_seen) == 30
