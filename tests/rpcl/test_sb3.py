"""stable-baselines3's PPO, SAC and DQN as RPCL policy learners (rpcl.sb3)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
import torch

from robots import load_task
from rpcl.checkpoint import load_checkpoint, load_policy
from rpcl.evaluation import evaluate
from rpcl.learner import RPCL
from rpcl.train import build_config, make_demonstrations, train_run
from rpcl.utility import reward_update_episodes

SMALL = {
    "ppo": {"n_steps": 32, "batch_size": 32, "n_envs": 2, "n_epochs": 2},
    "sac": {"learning_starts": 20, "batch_size": 16, "policy_kwargs": {"net_arch": [16, 16]}},
    "dqn": {"learning_starts": 20, "batch_size": 16, "train_freq": 4},
}
TASK = {"ppo": "cartpole", "sac": "cartpole-continuous", "dqn": "cartpole"}
DEMO = {"cartpole": "lqr-paper", "cartpole-continuous": "lqr"}


def _learner(kind: str, method: str = "rpcl", seed: int = 0, episodes: int = 12) -> RPCL:
    task = load_task(TASK[kind])
    task.time_limit = 60
    overrides = {"policy_learner": kind, "sb3": SMALL[kind], "episodes": episodes}
    config = build_config(task, method, overrides)
    demos = make_demonstrations(task, DEMO[task.task_id], config, seed)
    return RPCL(task, config, demos, seed)


def _digest(learner: RPCL) -> str:
    h = hashlib.sha256()
    for module in (learner.policy, learner.reward):
        for name, tensor in module.state_dict().items():
            h.update(name.encode())
            h.update(tensor.detach().to(torch.float64).numpy().tobytes())
    h.update(np.asarray(learner.margins).tobytes())
    h.update(str(learner.env_steps).encode())
    return h.hexdigest()


@pytest.mark.parametrize("kind", ["ppo", "sac", "dqn"])
def test_each_learner_counts_episodes_takes_fibonacci_reward_steps_and_is_deterministic(kind):
    runs = []
    for _ in range(2):
        learner = _learner(kind)
        summary = learner.train()
        learner.close()
        runs.append(_digest(learner))
        assert summary["episodes"] == 12 and summary["policy_learner"] == kind
        assert len(learner.inventory) == 12  # every finished episode reached lines 19-20
        assert learner.reward_learner.reward_updates == len(reward_update_episodes(12))
        assert learner.demonstrations_used == len(reward_update_episodes(12))
        # every simulated step is counted: the episodes handed over and those still running
        lengths = sum(t.length for t in learner.inventory.items)
        assert learner.env_steps >= lengths
    assert runs[0] == runs[1]  # same seed, same numbers
    other = _learner(kind, seed=1)
    other.train()
    other.close()
    assert _digest(other) != runs[0]


def test_sb3_num_timesteps_counts_the_held_steps_that_env_steps_leaves_out():
    """On a termination-free task a copy whose episode ended is held to the time limit: SB3
    learns from those steps (``sb3_num_timesteps``), ``env_steps`` counts the simulated ones
    only. On the standard task the two agree (no θ⁺ roll-outs on the environment reward)."""
    counts = {}
    for task_id in ("cartpole", "cartpole-absorbing"):
        task = load_task(task_id)
        task.time_limit = 40
        overrides = {"policy_learner": "ppo", "sb3": SMALL["ppo"], "episodes": 4}
        learner = RPCL(task, build_config(task, "ac-env", overrides), None, 0)
        summary = learner.train()
        learner.close()
        counts[task_id] = summary["sb3_num_timesteps"], summary["env_steps"]
    sb3_steps, simulated = counts["cartpole"]
    assert sb3_steps == simulated
    sb3_steps, simulated = counts["cartpole-absorbing"]
    # 4 episodes on 2 copies: each copy's first one took all 40 steps of its horizon
    assert sb3_steps > 2 * 40 and simulated < sb3_steps  # a random θ drops the pole in < 40


def test_the_sb3_learner_learns_from_the_source_not_the_environment():
    """Under the learned reward the rewards in PPO's buffer are g(s_{t+1}|φ) of the
    observations it collected, not the environment's +1."""
    learner = _learner("ppo", episodes=3)
    learner.train()
    buffer = learner.policy_learner.model.rollout_buffer
    rewards = buffer.rewards[: buffer.pos].ravel()
    assert not np.allclose(rewards, 1.0)  # the cart-pole's environment reward is +1 a step
    assert np.all(np.abs(rewards) <= 1.0)  # tanh-bounded g
    learner.close()


def test_sb3_run_checkpoints_weights_only_evaluates_and_resumes(tmp_path: Path):
    out = tmp_path / "run"
    overrides = {"policy_learner": "ppo", "sb3": SMALL["ppo"]}
    first = train_run(
        "cartpole", method="ac-env", episodes=6, overrides=overrides, out=out, progress=False
    )
    assert first["episodes"] == 6 and first["env_steps"] > 0
    state = load_checkpoint(out)  # torch.load(weights_only=True) inside
    assert state["learner"]["config"]["policy_learner"] == "ppo"
    assert all(isinstance(v, torch.Tensor) for v in state["learner"]["policy"].values())
    policy = load_policy(out, load_task("cartpole"))
    result = evaluate(load_task("cartpole"), policy, 5)
    assert result.n_episodes == 5 and np.all(result.lengths >= 1)
    resumed = train_run(
        "cartpole", method="ac-env", episodes=9, overrides=overrides, out=out, progress=False
    )
    assert resumed["episodes"] == 9
    lines = (out / "curve.csv").read_text().splitlines()
    assert len(lines) == 1 + 9


@pytest.mark.parametrize(
    ("robot", "settings", "message"),
    [
        ("cartpole", ["policy_learner=sac"], "policy_learner=sac needs continuous actions"),
        ("cartpole-continuous", ["policy_learner=dqn"], "dqn needs discrete actions"),
        ("cartpole", ["policy_learner=ppo", "sb3.n_stepz=4"], "unknown sb3 setting 'n_stepz'"),
        ("cartpole", ["policy_learner=ppo", "sb3.n_steps=0.5"], "sb3.n_steps=0.5"),
        ("cartpole", ["policy_learner=ppo", "sb3.seed=3"], "sb3.seed is set by rpcl"),
        ("cartpole", ["sb3.n_steps=64"], "apply to policy_learner=ppo, sac or dqn"),
        (
            "cartpole",
            ["policy_learner=a2c"],
            "--set policy_learner=a2c: choose one of ['ac', 'ppo', 'sac', 'dqn']",
        ),
    ],
)
def test_bad_policy_learner_input_is_one_line_exit_2_nothing_written(
    run_cli, tmp_path, robot, settings, message
):
    out = tmp_path / "never"
    args = ["train", robot, "--method", "ac-env", "--episodes", "2", "--out", str(out)]
    for item in settings:
        args += ["--set", item]
    code, _, err = run_cli(*args)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_policy_learner_that_is_not_installed_is_named(monkeypatch):
    import sys

    from rpcl.config import ConfigError
    from rpcl.sb3 import check_policy_learner

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails
    task = load_task("cartpole")
    config = build_config(task, "ac-env", {}).replace(policy_learner="ppo")
    with pytest.raises(ConfigError, match="needs stable-baselines3, which is not installed"):
        check_policy_learner(task, config)
