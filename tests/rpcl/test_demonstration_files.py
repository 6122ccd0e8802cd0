"""Demonstration files: provenance (robot, variant, demonstrator, parameters, initial-state
hash) carried and checked on load; malformed files are one-line errors, never tracebacks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import RobotError
from rpcl.demonstration_files import DemonstrationError, DemonstrationSet, load_demonstrations
from rpcl.demonstrations import record_demonstrations, training_initial_states


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two recorded episodes of ``lqr`` on the cart-pole (training seed 0)."""
    from controllers import load_demonstrator
    from robots import load_task

    task = load_task("cartpole")
    policy = load_demonstrator("lqr", task)
    demos = record_demonstrations(
        task, policy, training_initial_states(task, 2, 0), name="lqr", params=policy.params()
    )
    return demos.save(tmp_path_factory.mktemp("demos") / "lqr.npz")


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _rewrite(path: Path, out: Path, **changes: np.ndarray | None) -> Path:
    data = _arrays(path)
    for k, v in changes.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    with open(out, "wb") as f:
        np.savez(f, **data)
    return out


def _meta(path: Path, **changes: object) -> np.ndarray:
    meta = json.loads(str(_arrays(path)["metadata"]))
    for k, v in changes.items():
        if v is None:
            meta.pop(k, None)
        else:
            meta[k] = v
    return np.array(json.dumps(meta))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"metadata": "no-robot"}, "metadata has no 'robot'"),
        ({"metadata": "robot-int"}, "metadata robot=3 is not a str"),
        ({"metadata": "bad-task"}, "unknown robot 'nosuchbot'"),
        ({"metadata": "other-robot"}, "is not the robot of task"),
        ({"metadata": np.array("{not json")}, "metadata is not valid JSON"),
        ({"metadata": np.arange(3)}, "metadata is not a JSON string"),
        ({"state_offsets": np.array([0, 5, 3])}, "state_offsets do not cut"),
        ({"state_offsets": np.array([0, 1001, 9999])}, "state_offsets do not cut"),
        ({"state_offsets": np.array([0.0, 1001.0, 2002.0])}, "state_offsets must be 3 integers"),
        ({"state_offsets": np.array([0, 2002])}, "state_offsets must be 3 integers"),
        ({"action_offsets": np.array([0, 7, 2000])}, "does not start at its s0|episode 0 has"),
        ({"actions": None}, "has_actions but actions/action_offsets are missing"),
        ({"states": np.full((2002, 4), np.nan)}, "states hold NaN or inf"),
        ({"states": np.zeros((2002, 3))}, "states have 3 components"),
        ({"initial_states": np.zeros((2, 4))}, "does not start at its s0"),
        ({"terminated": np.zeros(5)}, "terminated must be 2 booleans"),
        ({"initial_states": None}, "lacks ['initial_states']"),
    ],
)
def test_malformed_files_are_one_line_errors(tmp_path, demo_file, change, message):
    key, value = next(iter(change.items()))
    if isinstance(value, str):
        value = {
            "no-robot": _meta(demo_file, robot=None),
            "robot-int": _meta(demo_file, robot=3),
            "bad-task": _meta(demo_file, task="nosuchbot"),
            "other-robot": _meta(demo_file, robot="walker"),
        }[value]
    path = _rewrite(demo_file, tmp_path / "bad.npz", **{key: value})
    with pytest.raises(DemonstrationError) as err:
        load_demonstrations(path)
    text = str(err.value)
    assert str(path) in text and "\n" not in text
    assert any(m in text for m in message.split("|")), text


def test_the_tampered_initial_states_hash_is_caught(tmp_path, demo_file):
    path = _rewrite(demo_file, tmp_path / "h.npz", metadata=_meta(demo_file, initial_states="x"))
    with pytest.raises(DemonstrationError, match="do not match their recorded hash"):
        load_demonstrations(path)


def test_provenance_is_checked(demo_file, cartpole, cartpole_continuous):
    from controllers import load_demonstrator

    demos = load_demonstrations(
        demo_file,
        task=cartpole,
        demonstrator="lqr",
        params=load_demonstrator("lqr", cartpole).params(),
        initial_states=DemonstrationSet.load(demo_file).initial_states_hash,
    )
    assert demos.demonstrator == "lqr" and demos.task == "cartpole"
    with pytest.raises(DemonstrationError, match=r"task mismatch.*'cartpole-continuous'"):
        load_demonstrations(demo_file, task=cartpole_continuous)  # the variant
    with pytest.raises(DemonstrationError, match=r"demonstrator mismatch.*'lqr-paper'"):
        load_demonstrations(demo_file, demonstrator="lqr-paper")
    with pytest.raises(DemonstrationError, match="params mismatch"):
        load_demonstrations(demo_file, params=load_demonstrator("lqr", cartpole, r=2.0).params())
    with pytest.raises(DemonstrationError, match="initial_states mismatch"):
        load_demonstrations(demo_file, initial_states="0000")


def test_a_baseline_records_the_demonstrator_it_learned_from(run_cli, tmp_path, demo_file):
    out = tmp_path / "bc"
    base = ["train", "cartpole", "--method", "bc", "--episodes", "1", "--out", out]
    base += ["--set", f"demo_file={demo_file}", "--set", "demo_episodes=2"]
    rc, _, err = run_cli(*base, "--demonstrator", "lqr-paper")
    assert rc == 2 and "demonstrator mismatch: the file holds 'lqr', expected 'lqr-paper'" in err
    assert not out.exists()
    rc, _, err = run_cli(*base, "--demonstrator", "lqr", "--set", "demo_epsilon=0")
    assert rc == 0, err
    meta = json.loads((out / "config.json").read_text())
    assert meta["demonstrator"] == "lqr"
    assert (
        meta["demonstrations"]["initial_states"]
        == DemonstrationSet.load(demo_file).initial_states_hash
    )
    rc, _, err = run_cli(*base[:-4], "--out", tmp_path / "bc2", "--set", f"demo_file={demo_file}",
                         "--set", "demo_episodes=2")  # fmt: skip
    assert rc == 0, err
    assert json.loads((tmp_path / "bc2" / "config.json").read_text())["demonstrator"] == "lqr"


def test_demonstrations_from_the_evaluation_set_are_refused(tmp_path, cartpole):
    from controllers import load_demonstrator

    policy = load_demonstrator("lqr", cartpole)
    demos = record_demonstrations(
        cartpole, policy, cartpole.evaluation_states(2), name="lqr", allow_evaluation_states=True
    )
    path = demos.save(tmp_path / "leak.npz")
    with pytest.raises(DemonstrationError, match="fixed evaluation set"):
        load_demonstrations(path, task=cartpole)


# -- fuzz -----------------------------------------------------------------------------------
_FUZZ = settings(max_examples=150)  # the conftest profile: derandomized
_ARRAYS = st.one_of(
    st.lists(st.integers(-3, 3000), max_size=4).map(np.array),
    st.lists(st.floats(), max_size=6).map(np.array),
    st.lists(st.lists(st.floats(-1, 1), min_size=4, max_size=4), max_size=3).map(np.array),
    st.text(max_size=30).map(np.array),
    st.just(None),
)


@_FUZZ
@given(
    changes=st.dictionaries(
        st.sampled_from(["initial_states", "states", "state_offsets", "actions",
                         "action_offsets", "terminated", "metadata"]),
        _ARRAYS, min_size=1, max_size=3,
    ),
    meta=st.dictionaries(
        st.sampled_from(["robot", "task", "demonstrator", "params", "initial_states",
                         "n_episodes", "has_actions", "format_version"]),
        st.none() | st.integers() | st.text(max_size=5) | st.booleans() | st.just({}),
        max_size=2,
    ),
)  # fmt: skip
def test_fuzz_demonstration_files(tmp_path, demo_file, cartpole, changes, meta):
    if meta and "metadata" not in changes:
        changes["metadata"] = _meta(demo_file, **meta)
    path = _rewrite(demo_file, tmp_path / "f.npz", **changes)
    try:
        load_demonstrations(path, task=cartpole)
    except RobotError:
        pass


@_FUZZ
@given(cut=st.integers(0, 5000), flips=st.lists(st.integers(0, 10**6), max_size=3))
def test_fuzz_damaged_demonstration_bytes(tmp_path, demo_file, cut, flips):
    data = bytearray(demo_file.read_bytes())
    data = data[: max(0, len(data) - cut)]
    for pos in flips:
        if data:
            data[pos % len(data)] ^= 0x5A
    path = tmp_path / "d.npz"
    path.write_bytes(bytes(data))
    try:
        load_demonstrations(path)
    except RobotError:
        pass


def test_a_pickle_in_a_demonstration_file_is_never_loaded(tmp_path, demo_file):
    data = _arrays(demo_file)
    data["states"] = np.array([object()], dtype=object)
    path = tmp_path / "obj.npz"
    with open(path, "wb") as f:
        np.savez(f, **data)
    with pytest.raises(DemonstrationError, match="holds pickled objects, which are never loaded"):
        load_demonstrations(path)
    path.write_bytes(b"\x80\x04junk")
    with pytest.raises(DemonstrationError, match=r"not an \.npz archive"):
        load_demonstrations(path)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (7, "hold 7, outside the task's 2 actions [0, 2)"),
        (-1, "hold -1, outside the task's 2 actions [0, 2)"),
        (np.nan, "hold nan, not an action index (integers in [0, 2))"),
        (0.5, "hold 0.5, not an action index"),
    ],
)
def test_actions_outside_the_action_space_are_refused_at_load(
    tmp_path, run_cli, demo_file, actions, message
):
    acts = _arrays(demo_file)["actions"]
    bad = np.full(acts.shape, actions, dtype=acts.dtype if float(actions).is_integer() else float)
    path = _rewrite(demo_file, tmp_path / "bad.npz", actions=bad)
    out = tmp_path / "run"
    rc, _, err = run_cli("train", "cartpole", "--method", "bc", "--demonstrator", "lqr",
                         "--set", f"demo_file={path}", "--episodes", 2, "--out", out)  # fmt: skip
    assert rc == 2, err
    assert f"{path}: the actions of episode 1 {message}" in err
    assert len(err.strip().splitlines()) == 1  # no tensor dump
    assert not out.exists()  # no config.json, no curve.csv


def test_continuous_actions_of_the_wrong_size_or_not_finite(tmp_path, cartpole_continuous):
    from controllers import load_demonstrator

    task = cartpole_continuous
    policy = load_demonstrator("lqr", task)
    demos = record_demonstrations(task, policy, training_initial_states(task, 1, 0), name="lqr",
                                  params=policy.params())  # fmt: skip
    good = demos.save(tmp_path / "c.npz")
    assert load_demonstrations(good, task=task).actions is not None  # unclipped is fine
    acts = _arrays(good)["actions"]
    for bad, message in ((np.full_like(acts, np.inf), "are not all finite"),
                         (np.zeros((len(acts), 3)), "the task takes vectors of 1")):  # fmt: skip
        path = _rewrite(good, tmp_path / "bad.npz", actions=bad)
        with pytest.raises(DemonstrationError, match="the actions of episode 1") as err:
            load_demonstrations(path, task=task)
        assert message in str(err.value) and str(path) in str(err.value)


def test_a_demonstration_file_that_cannot_be_written_leaves_nothing(tmp_path, demo_file,
                                                                    monkeypatch):  # fmt: skip
    import errno
    import os

    demos = DemonstrationSet.load(demo_file)

    real = Path.write_bytes

    def full(self, data):  # the archive is built in memory; the disk fills as it is written
        real(self, bytes(data)[:10])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(OSError, match=r"cannot write .*d\.npz: No space left on device"):
        demos.save(tmp_path / "d.npz")
    assert list(tmp_path.iterdir()) == []
