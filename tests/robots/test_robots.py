"""The robot registry, ``rpcl robots``, and the fixed evaluation sets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robots import EVALUATION_SIZE, RobotError, load_task, robot_classes, split_task_id, task_ids
from robots.cartpole.task import CartPole

# Pinned: the fixed evaluation sets must never change by accident (every stored result is
# paired through them). A deliberate change of seed, sampler or hash updates these values.
PINNED_HASHES = {
    "cartpole": "4edc4d56e39f1dfb",
    "crazyflie": "ddd9ed29a0536084",
    "mountaincar": "57a17a401e565d8a",
    "walker": "8805568e1c91d4f5",
}


def test_registry_has_the_classic_robots():
    classes = robot_classes()
    assert {"cartpole", "mountaincar"} <= set(classes)
    ids = task_ids()
    for tid in ("cartpole", "cartpole-continuous", "mountaincar", "mountaincar-continuous"):
        assert tid in ids
    assert split_task_id("cartpole-continuous") == ("cartpole", "continuous")
    assert load_task("mountaincar-continuous").variant == "continuous"
    with pytest.raises(RobotError, match="unknown robot"):
        split_task_id("cartpole-hovering")


def test_rpcl_robots_table(run_cli):
    rc, out, err = run_cli("robots")
    assert rc == 0, err
    rows = {line.split()[0]: line for line in out.splitlines()[2:]}
    assert {"cartpole", "cartpole-continuous", "mountaincar", "mountaincar-continuous"} <= set(rows)
    assert "rpcl/CartPole-v0" in rows["cartpole"] and "Discrete(2)" in rows["cartpole"]
    assert "rpcl/CartPole-continuous-v0" in rows["cartpole-continuous"]
    assert "Box(1,)" in rows["cartpole-continuous"]
    assert "rpcl/MountainCar-v0" in rows["mountaincar"] and "Discrete(3)" in rows["mountaincar"]
    # Demonstrators per variant: the paper's gain drives the discrete cart-pole only.
    assert rows["cartpole"].rstrip().endswith("lqr, lqr-paper")
    assert rows["cartpole-continuous"].rstrip().endswith("lqr, mpc")  # the generic ones
    assert rows["mountaincar"].rstrip().endswith("energy")


def test_rpcl_robots_json(run_cli, tmp_path):
    rc, out, err = run_cli("robots", "--json")
    assert rc == 0, err
    rows = {r["task"]: r for r in json.loads(out)}
    cp = rows["cartpole"]
    assert cp["gym_id"] == "rpcl/CartPole-v0"
    assert cp["observation"] == ["x", "x_dot", "theta", "theta_dot"]
    assert cp["control_period_s"] == pytest.approx(0.02)
    assert cp["time_limit"] == 1000
    assert cp["demonstrators"] == ["lqr", "lqr-paper"]
    assert rows["cartpole-continuous"]["demonstrators"] == ["lqr", "mpc"]
    assert rows["mountaincar-continuous"]["action"] == "Box(1,)"
    assert rows["mountaincar"]["higher_is_better"] is False
    path = tmp_path / "robots.json"
    assert run_cli("robots", "--json", path)[0] == 0
    assert json.loads(path.read_text()) == json.loads(out)


@pytest.mark.parametrize("name", sorted(PINNED_HASHES))
def test_evaluation_set_is_fixed(name):
    task = load_task(name)
    states = task.evaluation_states()
    assert states.shape == (EVALUATION_SIZE, task.state_dim)
    assert len(np.unique(states, axis=0)) == EVALUATION_SIZE
    # Deterministic: the same twice, and across freshly built tasks (and variants).
    fresh = type(task)()
    np.testing.assert_array_equal(fresh.evaluation_states(), states)
    assert task.evaluation_hash() == fresh.evaluation_hash() == PINNED_HASHES[name]
    assert load_task(f"{name}-continuous").evaluation_hash() == PINNED_HASHES[name]
    # A prefix is the first n states of the same set, with its own hash.
    np.testing.assert_array_equal(task.evaluation_states(10), states[:10])
    assert task.evaluation_hash(10) != task.evaluation_hash()
    # Inside the task's initial-state distribution.
    assert np.all(np.isfinite(states))
    task.check_states(states)


@pytest.mark.parametrize("name", sorted(PINNED_HASHES))
def test_training_draws_are_not_the_evaluation_set(name):
    task = load_task(name)
    evaluation = {row.tobytes() for row in task.evaluation_states()}
    for seed in (0, 1, 20_240_601):
        drawn = task.sample_initial_states(task.training_rng(seed), EVALUATION_SIZE)
        assert not any(row.tobytes() in evaluation for row in drawn), seed
    a = task.sample_initial_states(task.training_rng(5), 8)
    np.testing.assert_array_equal(a, task.sample_initial_states(task.training_rng(5), 8))
    assert not np.array_equal(a, task.sample_initial_states(task.training_rng(6), 8))


def test_cartpole_initial_states_follow_gymnasium():
    states = CartPole().evaluation_states()
    assert np.all(np.abs(states) <= 0.05)
    assert states.min() < -0.045 and states.max() > 0.045  # uniform over the whole box


def test_evaluation_set_size_is_checked(cartpole):
    for n in (0, EVALUATION_SIZE + 1):
        with pytest.raises(RobotError, match="evaluation set size"):
            cartpole.evaluation_states(n)
