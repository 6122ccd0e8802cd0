"""Demonstration datasets: record, save, load, and refusing a mismatch."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controllers import load_demonstrator
from robots import RobotError, load_task
from rpcl.demonstration_files import (
    DemonstrationSet,
    load_demonstrations,
    overlaps_evaluation_set,
)
from rpcl.demonstrations import record_demonstrations, training_initial_states


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    task = load_task("cartpole")
    d = load_demonstrator("lqr-paper", task)
    states = training_initial_states(task, 6, seed=7)
    demos = record_demonstrations(task, d, states, name=d.name, params=d.params(), seed=7)
    path = demos.save(tmp_path_factory.mktemp("demos") / "cartpole-lqr-paper.npz")
    return task, d, states, demos, path


def test_record(recorded):
    task, d, states, demos, _ = recorded
    assert len(demos) == 6 and demos.task == "cartpole" and demos.demonstrator == "lqr-paper"
    np.testing.assert_array_equal(demos.initial_states, states)
    for i, traj in enumerate(demos.trajectories):
        assert traj.shape == (demos.lengths[i] + 1, task.state_dim)
        np.testing.assert_array_equal(traj[0], states[i])
        assert demos.actions[i].shape == (demos.lengths[i],)
        # The recorded actions are the demonstrator's actions on the recorded states.
        obs = task.observe(traj[:-1])
        np.testing.assert_array_equal(demos.actions[i], d.act(obs, traj[:-1]))
    assert np.array_equal(demos.terminated, demos.lengths < 1000)
    assert demos.metadata["numpy_version"] == np.__version__
    assert demos.metadata["mujoco_version"] and demos.metadata["rpcl_bench_version"]
    assert demos.metadata["seed"] == 7


def test_save_and_load_round_trip(recorded):
    task, d, states, demos, path = recorded
    back = load_demonstrations(
        path,
        task=task,
        demonstrator="lqr-paper",
        params=d.params(),
        initial_states=demos.initial_states_hash,
    )
    assert back.task == demos.task and back.params == demos.params
    np.testing.assert_array_equal(back.initial_states, states)
    assert len(back.trajectories) == len(demos.trajectories)
    for a, b in zip(back.trajectories, demos.trajectories, strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(back.actions, demos.actions, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(back.terminated, demos.terminated)
    meta = back.metadata
    for key in ("rpcl_bench_version", "numpy_version", "mujoco_version", "initial_states"):
        assert meta[key] == demos.metadata.get(key, demos.initial_states_hash)
    assert load_demonstrations(path, task="cartpole").demonstrator == "lqr-paper"
    assert not path.with_name(path.name + ".tmp").exists()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"task": "mountaincar"}, "robot"),
        ({"task": "cartpole-continuous"}, "task"),
        ({"demonstrator": "lqr"}, "demonstrator"),
        ({"params": {"K": [-0.93, -2.0221, 32.3251, 11.0069]}}, "params"),
        ({"params": {}}, "params"),
        ({"initial_states": "0123456789abcdef"}, "initial_states"),
    ],
)
def test_mismatch_is_refused(recorded, kwargs, field):
    path = recorded[-1]
    with pytest.raises(RobotError, match=rf"demonstration {field} mismatch"):
        load_demonstrations(path, **kwargs)


def test_states_only(tmp_path):
    task = load_task("mountaincar")
    d = load_demonstrator("energy", task)
    states = training_initial_states(task, 5, seed=1)
    demos = record_demonstrations(task, d, states, name="energy", record_actions=False)
    assert demos.actions is None
    back = load_demonstrations(demos.save(tmp_path / "m.npz"), task=task, demonstrator="energy")
    assert back.actions is None and back.params == {}
    assert [o.shape[1] for o in back.observations(task)] == [2] * 5


def test_evaluation_states_are_refused(cartpole):
    d = load_demonstrator("lqr", cartpole)
    evaluation = cartpole.evaluation_states(3)
    assert overlaps_evaluation_set(cartpole, evaluation)
    assert not overlaps_evaluation_set(cartpole, training_initial_states(cartpole, 50, seed=0))
    with pytest.raises(RobotError, match="evaluation set"):
        record_demonstrations(cartpole, d, evaluation, name="lqr")


def test_not_a_demonstration_file(tmp_path):
    bad = tmp_path / "x.npz"
    np.savez(bad, something=np.zeros(3))
    with pytest.raises(RobotError, match="not a demonstration file"):
        load_demonstrations(bad)
    (tmp_path / "y.npz").write_text("garbage")
    with pytest.raises(RobotError, match="not a demonstration file"):
        DemonstrationSet.load(tmp_path / "y.npz")
    with pytest.raises(RobotError, match="not found"):
        load_demonstrations(tmp_path / "missing.npz")


def test_cli_record(run_cli, tmp_path):
    out = tmp_path / "demos.npz"
    rc, stdout, err = run_cli(
        "record", "cartpole-continuous", "--demonstrator", "lqr", "--episodes", "3",
        "--out", out, "--seed", "4", "--set", "r=2.0",
    )  # fmt: skip
    assert rc == 0, err
    task = load_task("cartpole-continuous")
    demos = load_demonstrations(out, task=task, demonstrator="lqr")
    assert demos.params["R"] == 2.0
    np.testing.assert_array_equal(
        demos.initial_states, task.sample_initial_states(task.training_rng(4), 3)
    )
    assert demos.lengths.tolist() == [1000, 1000, 1000]
    assert demos.initial_states_hash in stdout
    # The file's metadata is plain JSON (no pickles).
    with np.load(out, allow_pickle=False) as z:
        assert json.loads(str(z["metadata"]))["demonstrator"] == "lqr"
