"""Checkpoints: plain data only (a payload never runs), a format version, structural checks."""

from __future__ import annotations

import io
import os
import shutil
from datetime import timedelta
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


# -- the learner state read at resume (rpcl.learner_state) ----------------------------------
@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``rpcl train cartpole --demonstrator lqr --episodes 3 --out cp`` (the issue's ``cp``)."""
    from rpcl.cli import main

    out = tmp_path_factory.mktemp("cli") / "cp"
    assert main(["train", "cartpole", "--demonstrator", "lqr", "--episodes", "3", "--out",
                 str(out)]) == 0  # fmt: skip
    return out


def _files(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in path.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("episode", -1, "learner.episode: must be in [0, 2**53), found -1"),
        ("episode", "3", "learner.episode: expected an integer, found str '3'"),
        ("episode", 3.0, "learner.episode: expected an integer, found float 3.0"),
        ("episode", 10**30, "learner.episode: must be in [0, 2**53)"),
        ("env_steps", None, "learner.env_steps: expected an integer, found null"),
        ("rho", "0.5", "learner.rho: expected a number, found str"),
        ("rho", 1.5, "learner.rho: must be in [0, 1)"),
        ("schedule_index", "2", "learner.schedule_index: expected an integer"),
        ("schedule_index", 10**9, "learner.schedule_index: must be in [0, 100]"),
        ("inventory", [1, 2, 3], "learner.inventory: item 1 is 1, not a trajectory"),
        ("margins", ["a"], "learner.margins: item 1 is 'a', not a number"),
        ("torch_rng", [1], "learner.torch_rng: expected torch's generator state"),
        ("policy_opt", 5, "learner.policy_opt: expected an optimiser state"),
        ("kind", "Nope", "learner.kind 'Nope' is not a learner this package knows; known:"),
        ("kind", None, "learner has no 'kind'"),
    ],
)
def test_resume_refuses_a_learner_field_and_changes_nothing(
    tmp_path, cli_run, run_cli, field, value, message
):
    run = tmp_path / "run"
    shutil.copytree(cli_run, run)
    raw = torch.load(run / "checkpoint.pt", weights_only=True)
    if value is None and field == "kind":
        del raw["learner"]["kind"]
    else:
        raw["learner"][field] = value
    torch.save(raw, run / "checkpoint.pt")
    before = _files(run)
    rc, _, err = run_cli("train", "cartpole", "--demonstrator", "lqr", "--episodes", 6,
                         "--out", run)  # fmt: skip
    assert rc == 2, err
    assert message in err and str(run / "checkpoint.pt") in err
    assert len(err.strip().splitlines()) == 1
    assert _files(run) == before  # curve.csv keeps its header and episodes 1-3


def test_an_unedited_checkpoint_resumes(tmp_path, cli_run, run_cli):
    run = tmp_path / "run"
    shutil.copytree(cli_run, run)
    rc, _, err = run_cli("train", "cartpole", "--demonstrator", "lqr", "--episodes", 4,
                         "--out", run)  # fmt: skip
    assert rc == 0, err
    rows = (run / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("episode,") and [r.split(",")[0] for r in rows[1:]] == list("1234")


def test_a_deeply_nested_checkpoint_is_one_line(tmp_path, cartpole, run_cli):
    import sys

    deep: list = []
    for _ in range(5000):
        deep = [deep]
    path = tmp_path / "deep.pt"
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(20_000)  # torch.save pickles recursively; torch.load does not
    try:
        torch.save(_plain({"task": "cartpole", "config": {}, "x": deep}), path)
    finally:
        sys.setrecursionlimit(limit)
    rc, _, err = run_cli("eval", "cartpole", "--policy", path, "--episodes", 1)
    assert rc == 2 and "nested more than 64 levels deep" in err
    assert len(err.strip().splitlines()) == 1


def test_a_checkpoint_that_cannot_be_written_is_one_oserror(tmp_path, monkeypatch):
    import errno

    real = Path.write_bytes

    def full(self, data):
        real(self, bytes(data)[:10])  # a partial write, then the disk is full
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_bytes", full)
    path = tmp_path / "checkpoint.pt"
    with pytest.raises(OSError, match=r"cannot write checkpoint .*: No space left on device$"):
        save_checkpoint(path, {"learner": {"task": "cartpole", "config": {}}})
    assert list(tmp_path.iterdir()) == []  # no .tmp left behind


@pytest.mark.parametrize(
    ("method", "robot", "demonstrator", "overrides"),
    [("rpcl", "cartpole", "lqr", None), ("ac-env", "cartpole", "lqr", None),
     ("rpcl", "cartpole", "lqr", {"policy_learner": "ppo"}),
     ("ac-env", "cartpole", "lqr", {"policy_learner": "dqn"}),
     ("ac-env", "cartpole-continuous", "lqr", {"policy_learner": "sac"}),
     ("bc", "cartpole", "lqr", None), ("gail", "cartpole", "lqr", None),
     ("max-margin", "cartpole", "lqr", None),
     ("maxent", "mountaincar", "energy", {"demo_episodes": 2})],
)  # fmt: skip
def test_every_learner_kind_s_own_state_passes_its_table(
    tmp_path, method, robot, demonstrator, overrides
):
    """Each table of rpcl.learner_state describes what its learner's state_dict writes
    (RPCL's, with each policy learner)."""
    from rpcl.learner_state import LEARNER_KINDS, RPCL_BY_POLICY_LEARNER, check_learner_state
    from rpcl.train import train_run

    out = tmp_path / method
    train_run(robot, method=method, demonstrator=demonstrator, episodes=2, out=out,
              progress=False, snapshots=2, overrides=overrides)  # fmt: skip
    state = load_checkpoint(out, resume=True)["learner"]
    assert state["kind"] in LEARNER_KINDS
    table = LEARNER_KINDS[state["kind"]]
    if state["kind"] == "RPCL":
        table = RPCL_BY_POLICY_LEARNER[state["config"]["policy_learner"]]
    assert set(table) <= set(state)
    assert check_learner_state(state, resume=True) is None
    wrong = {**state, "config": {**state["config"], "policy_learner": "a2c"}}
    if state["kind"] == "RPCL":
        assert "policy_learner 'a2c' is not a policy learner" in check_learner_state(wrong)
    for snapshot in (out / "snapshots").glob("*.pt"):
        load_checkpoint(snapshot)  # a snapshot passes the evaluation check


# -- the fuzz of depth and size in checkpoints: nesting to 10 000, integers to 10**30 ----
def _nest(depth: int, kind: str) -> object:
    value: object = 1
    for i in range(depth):
        table = kind == "table" or (kind == "mixed" and i % 2)
        value = {"a": value} if table else [value]
    return value


def _integer_fields() -> list[str]:
    from rpcl.learner_state import LEARNER_KINDS

    fields = LEARNER_KINDS["RPCL"]
    return sorted(k for k, f in fields.items() if f.check(1) is None and f.check("1") is not None)


_LIMITS = settings(max_examples=60, deadline=timedelta(seconds=10))


@_LIMITS
@given(
    field=st.sampled_from(_integer_fields()),
    value=st.integers(-(10**30), 10**30) | st.integers(-3, 300),
    depth=st.integers(0, 10_000),
    kind=st.sampled_from(["array", "table", "mixed"]),
    where=st.sampled_from(["learner", "meta", "config", "margins"]),
)
def test_fuzz_checkpoint_depth_and_integers(tmp_path, cli_run, field, value, depth, kind, where):
    import copy
    import sys

    raw = copy.deepcopy(_raw_checkpoint(cli_run))
    raw["learner"][field] = value
    if depth:
        target = {"learner": raw["learner"], "meta": raw["meta"],
                  "config": raw["learner"]["config"]}.get(where)  # fmt: skip
        if target is None:
            raw["learner"]["margins"] = [_nest(depth, kind)]
        else:
            target["deep"] = _nest(depth, kind)
    path = tmp_path / "f.pt"
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 3 * depth + 1000))  # torch.save pickles recursively
    try:
        torch.save(raw, path)
    finally:
        sys.setrecursionlimit(limit)
    try:
        state = load_checkpoint(path, resume=True)
    except CheckpointError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
    else:
        assert 0 <= state["learner"][field] < 2**53 and depth < 64


_RAW: dict[Path, dict] = {}


def _raw_checkpoint(run: Path) -> dict:
    if run not in _RAW:
        _RAW[run] = torch.load(run / "checkpoint.pt", weights_only=True)
    return _RAW[run]
