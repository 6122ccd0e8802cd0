"""Checkpoints: plain data only (a payload never runs), a format version, structural checks."""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import RobotError
from rpcl.checkpoint import (
    FORMAT,
    FORMAT_VERSION,
    CheckpointError,
    from_plain,
    load_checkpoint,
    load_policy,
    save_checkpoint,
    to_plain,
)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real RPCL run of 3 episodes (its inventory holds trajectories)."""
    from rpcl.train import train_run

    out = tmp_path_factory.mktemp("run")
    train_run(
        "cartpole",
        method="rpcl",
        demonstrator="lqr",
        episodes=3,
        out=out,
        progress=False,
        overrides={"min_episodes": 0},
    )
    return out


class _Payload:
    """Unpickling this calls ``os.system``: what a hostile checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _write(path: Path, obj: object) -> Path:
    torch.save(obj, path)
    return path


def _plain(learner: object) -> dict:
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "learner": learner}


def test_a_payload_that_would_write_a_file_never_runs(tmp_path, run_cli):
    marker = tmp_path / "pwned"
    evil = _write(tmp_path / "evil.pt", _plain({"task": "cartpole", "x": _Payload(marker)}))
    with pytest.raises(CheckpointError, match=r"not a plain checkpoint.*nothing in it was run"):
        load_checkpoint(evil)
    rc, out, err = run_cli("eval", "cartpole", "--policy", evil, "--episodes", "2")
    assert rc == 2 and out == "" and "not a plain checkpoint" in err
    assert len(err.strip().splitlines()) == 1 and str(evil) in err
    assert not marker.exists()


def test_a_real_checkpoint_round_trips(tmp_path, cartpole):
    """A trained learner's state, saved and loaded, is the same state: every weight, the
    inventory's trajectories and the generators; and the policy it gives is the learner's."""
    from controllers import load_demonstrator
    from rpcl.config import default_config
    from rpcl.learner import RPCL
    from rpcl.sources import OnlineDemonstrations

    demos = OnlineDemonstrations(cartpole, load_demonstrator("lqr", cartpole), "lqr")
    learner = RPCL(cartpole, default_config("cartpole", episodes=3), demos, seed=0)
    learner.train()
    save_checkpoint(tmp_path / "checkpoint.pt", {"learner": learner.state_dict()})
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    for net in ("policy", "critic", "reward"):
        mine = getattr(learner, net).state_dict()
        assert state["learner"][net].keys() == mine.keys()
        for name, weight in mine.items():
            assert torch.equal(state["learner"][net][name], weight), f"{net}.{name}"
    saved = state["learner"]["inventory"]
    assert len(saved) == len(learner.inventory.items) > 0
    for back, kept in zip(saved, learner.inventory.items, strict=True):
        np.testing.assert_array_equal(back.obs, kept.obs)
        np.testing.assert_array_equal(back.actions, kept.actions)
    assert state["learner"]["rng"] == learner.rng.bit_generator.state
    observations = cartpole.evaluation_states(8)[:, :4]
    policy = load_policy(tmp_path / "checkpoint.pt", cartpole)
    np.testing.assert_array_equal(
        policy.act(observations, observations), learner.actor.greedy(observations)
    )
    assert state["format_version"] == FORMAT_VERSION
    inventory = state["learner"]["inventory"]
    assert inventory and type(inventory[0]).__name__ == "Trajectory"
    assert isinstance(inventory[0].obs, np.ndarray)
    assert isinstance(state["learner"]["rng"]["state"]["state"], int)


def test_plain_conversion_is_its_own_inverse():
    from rpcl.rollout import Trajectory

    traj = Trajectory(obs=np.ones((3, 2)), actions=np.array([0, 1]), failed=True, score=2.5)
    state = {"a": np.float64(1.5), "b": [traj, None], 3: (np.int64(4), torch.ones(2))}
    back = from_plain(to_plain(state))
    assert back["a"] == 1.5 and back[3][0] == 4 and torch.equal(back[3][1], torch.ones(2))
    np.testing.assert_array_equal(back["b"][0].obs, traj.obs)
    assert back["b"][0].failed is True and back["b"][1] is None
    with pytest.raises(TypeError, match=r"state\.x: a builtins.object cannot be saved"):
        to_plain({"x": object()})


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ([1, 2, 3], "a checkpoint is a dict, this file holds a list"),
        ({"learner": {}}, "not an rpcl-bench checkpoint"),
        ({"format": FORMAT, "format_version": 1, "learner": {}}, "format_version 1"),
        (_plain([1]), "'learner' must be a dict"),
        (_plain({"config": {}}), "learner.task must be a str"),
        (_plain({"task": "cartpole"}), "learner.config must be a dict"),
        (_plain({"task": "cartpole", "config": {}}), "holds no learner.policy"),
        (_plain({"task": "cartpole", "config": {"rho": 2.0}, "policy": {}}), "rho=2.0"),
        (_plain({"task": "cartpole", "config": {"nope": 1}}), "unknown hyper-parameter"),
        (_plain({"task": "mountaincar", "config": {}}), "trained on 'mountaincar'"),
        (_plain({"task": "cartpole", "config": {}, "policy": [1]}), "must map parameter names"),
        (
            _plain({"task": "cartpole", "config": {"x": torch.ones(1)}}),
            "learner.config.x is a Tensor",
        ),
        (
            _plain(
                {"task": "cartpole", "config": {}, "x": {"__dataclass__": "Evil", "fields": {}}}
            ),
            "unknown class 'Evil'",
        ),
    ],
)
def test_wrong_structures_are_one_line_errors(tmp_path, cartpole, content, message):
    path = _write(tmp_path / "c.pt", content)
    with pytest.raises(CheckpointError, match=message) as err:
        load_policy(path, cartpole)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_other_hidden_sizes_are_named(tmp_path, run_dir, cartpole):
    state = load_checkpoint(run_dir)
    state["learner"]["config"]["policy_hidden"] = (16,)
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"learner": state["learner"]})
    with pytest.raises(CheckpointError, match=r"has shape \(32, 4\).*\(16, 4\).*hidden sizes"):
        load_policy(path, cartpole)


@pytest.mark.parametrize("size", [0, 1, 100, 1000])
def test_truncated_checkpoints(tmp_path, run_dir, cartpole, size, run_cli):
    path = tmp_path / "t.pt"
    path.write_bytes((run_dir / "checkpoint.pt").read_bytes()[:size])
    with pytest.raises(CheckpointError, match="not a readable checkpoint") as err:
        load_checkpoint(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)
    rc, _, err_text = run_cli("eval", "cartpole", "--policy", path)
    assert rc == 2 and "Traceback" not in err_text


def test_every_reader_refuses_a_payload(tmp_path):
    """Resume (train_run) reads the run's checkpoint through the same loader."""
    from rpcl.train import train_run

    marker = tmp_path / "pwned"
    out = tmp_path / "run"
    out.mkdir()
    _write(out / "checkpoint.pt", _plain({"task": "cartpole", "x": _Payload(marker)}))
    before = sorted(p.name for p in out.iterdir())
    with pytest.raises(CheckpointError, match="not a plain checkpoint"):
        train_run("cartpole", method="ac-env", episodes=2, out=out, progress=False)
    assert not marker.exists()
    assert sorted(p.name for p in out.iterdir()) == before


def test_a_run_saved_before_an_option_was_retired_resumes(tmp_path):
    """A checkpoint whose configuration holds ``s0 = "sample"`` (the retired option's one
    value) is the same run: it resumes."""
    from rpcl.checkpoint import save_checkpoint
    from rpcl.train import train_run

    out = tmp_path / "run"
    train_run("cartpole", method="ac-env", episodes=2, out=out, progress=False)
    saved = load_checkpoint(out / "checkpoint.pt")
    saved["meta"]["config"]["s0"] = "sample"
    save_checkpoint(out / "checkpoint.pt", saved)
    assert (
        train_run("cartpole", method="ac-env", episodes=3, out=out, progress=False)["episodes"] == 3
    )


# -- fuzz -----------------------------------------------------------------------------------
_FUZZ = settings(max_examples=150)  # the conftest profile: derandomized


@_FUZZ
@given(
    cut=st.integers(0, 10_000),
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(1, 255)), max_size=4),
)
def test_fuzz_damaged_checkpoint_bytes(tmp_path, run_dir, cartpole, cut, flips):
    data = bytearray((run_dir / "checkpoint.pt").read_bytes())
    data = data[: len(data) - cut % len(data)] if cut else data
    for pos, xor in flips:
        if data:
            data[pos % len(data)] ^= xor
    path = tmp_path / "f.pt"
    path.write_bytes(bytes(data))
    try:
        load_policy(path, cartpole)
    except RobotError:
        pass


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=10,
)


@_FUZZ
@given(
    learner=st.dictionaries(
        st.sampled_from(["task", "config", "policy", "kind", "grid", "q", "reward"]),
        _json | st.just("cartpole") | st.just({"net.0.weight": torch.zeros(2)}),
        max_size=5,
    )
)
def test_fuzz_checkpoint_structures(tmp_path, cartpole, learner):
    buf = io.BytesIO()
    torch.save(_plain(learner), buf)
    path = tmp_path / "s.pt"
    path.write_bytes(buf.getvalue())
    try:
        load_policy(path, cartpole)
    except RobotError:
        pass


def test_copied_run_dir_still_evaluates(tmp_path, run_dir, cartpole):
    from rpcl.evaluation import evaluate

    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    original = evaluate(cartpole, load_policy(run_dir / "checkpoint.pt", cartpole), 20)
    copied = evaluate(cartpole, load_policy(copy / "checkpoint.pt", cartpole), 20)
    np.testing.assert_array_equal(copied.scores, original.scores)
    assert copied.initial_states == original.initial_states
