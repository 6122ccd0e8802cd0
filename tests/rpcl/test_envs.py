"""The gymnasium environments registered for every robot and variant."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rpcl
from robots import RobotError

ENV_IDS = rpcl.register_envs()


def test_classic_ids_are_registered():
    for env_id in (
        "rpcl/CartPole-v0",
        "rpcl/CartPole-continuous-v0",
        "rpcl/MountainCar-v0",
        "rpcl/MountainCar-continuous-v0",
    ):
        assert env_id in ENV_IDS and env_id in gym.registry


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_with_its_defaults_passes_headless(env_id, monkeypatch):
    """gymnasium's check_env as a user runs it (render check included: every mode the
    environment lists is made and drawn) without a display, and stable-baselines3's."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(env_id).unwrapped
    assert "human" not in env.metadata["render_modes"]
    with warnings.catch_warnings():
        # The observation boxes are unbounded on purpose (velocities have no hard limit).
        warnings.filterwarnings("ignore", message=".*observation space m.*infinity")
        check_env(env)
        sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
        sb3_checker.check_env(env, warn=False)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_seed_is_reproducible(env_id):
    env = gym.make(env_id)
    obs1, info1 = env.reset(seed=123)
    steps1 = [env.step(env.action_space.sample())[0] for _ in range(3)]
    env.action_space.seed(0)
    obs2, info2 = env.reset(seed=123)
    np.testing.assert_array_equal(obs1, obs2)
    np.testing.assert_array_equal(info1["state"], info2["state"])
    obs3, _ = env.reset(seed=124)
    assert not np.array_equal(obs1, obs3)
    assert len(steps1) == 3
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_to_a_given_initial_state(env_id):
    env = gym.make(env_id).unwrapped
    task = env.task
    s = task.evaluation_states(7)[6]
    obs, info = env.reset(options={"initial_state": s})
    np.testing.assert_allclose(info["state"], s, rtol=0, atol=0)
    held = env.sim.get_state()[0]
    if env_id.startswith("rpcl/MountainCar-continuous"):  # gymnasium keeps it in float32
        np.testing.assert_array_equal(held, s.astype(np.float32))
    else:  # exactly the given state, bit for bit
        np.testing.assert_array_equal(held, s)
    np.testing.assert_array_equal(obs, task.observe(held[None])[0])
    env.close()


def test_cartpole_env_steps_match_the_batched_task(cartpole):
    env = gym.make("rpcl/CartPole-v0")
    s = cartpole.evaluation_states(1)
    env.reset(options={"initial_state": s[0]})
    sim = cartpole.make_simulator(1)
    sim.set_state(s)
    for a in (1, 1, 0, 1, 0, 0):
        obs, reward, terminated, truncated, info = env.step(a)
        cartpole.step(sim, np.array([a]))
        np.testing.assert_array_equal(obs, cartpole.observe(sim.get_state())[0])
        assert reward == 1.0 and not terminated and not truncated and info["score"] == 1.0


def test_cartpole_env_terminates_and_truncates():
    env = gym.make("rpcl/CartPole-v0").unwrapped
    env.reset(options={"initial_state": [0.0, 0.0, 0.0, 0.0]})
    terminated = False
    while not terminated and env.steps < 200:  # always pushing right: the pole falls left
        *_, terminated, truncated, info = env.step(1)
    assert terminated and not truncated and info["failed"] and env.steps < 100
    env.reset(options={"initial_state": [0.0, 0.0, 0.0, 0.0]})
    env.steps = env.task.time_limit - 1  # the step that reaches the limit truncates
    *_, terminated, truncated, _ = env.step(0)
    assert truncated and not terminated


def test_reset_rejects_a_bad_initial_state():
    env = gym.make("rpcl/CartPole-v0").unwrapped
    with pytest.raises(RobotError, match="4 components"):
        env.reset(options={"initial_state": np.zeros(3)})
    with pytest.raises(ValueError, match="one state"):
        env.reset(options={"initial_state": np.zeros((2, 4))})
    with pytest.raises(RobotError, match="NaN"):
        env.reset(options={"initial_state": [0.0, np.nan, 0.0, 0.0]})
