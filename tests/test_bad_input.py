"""Bad models and bad inputs fail with a RobotError naming the problem; the CLI exits 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robots import RobotError, load_task
from robots.cartpole.task import CartPole
from rpcl.evaluation import rollout
from tests.helpers import strip_block


# -- models -------------------------------------------------------------------------------
def test_malformed_mjcf(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body name='cart'></worldbody></mujoco>")
    with pytest.raises(RobotError, match="malformed MJCF") as err:
        CartPole(model_path=path)
    assert str(path) in str(err.value)


def test_missing_mjcf_file(tmp_path):
    with pytest.raises(RobotError, match="not found"):
        CartPole(model_path=tmp_path / "nothing.xml")


def test_mjcf_missing_the_actuator(cartpole_mjcf):
    path = cartpole_mjcf(lambda xml: strip_block(xml, "actuator"))
    with pytest.raises(RobotError, match="lacks actuator 'push'"):
        CartPole(model_path=path)


def test_mjcf_missing_a_joint(cartpole_mjcf):
    path = cartpole_mjcf(lambda xml: xml.replace('name="hinge"', 'name="pivot"'))
    with pytest.raises(RobotError, match="lacks joint 'hinge'"):
        CartPole(model_path=path)


def test_mjcf_with_the_wrong_joint_count(cartpole_mjcf):
    extra = '<joint name="hinge" type="hinge" axis="0 1 0"/>\n<joint name="roll" axis="1 0 0"/>'
    path = cartpole_mjcf(
        lambda xml: xml.replace('<joint name="hinge" type="hinge" axis="0 1 0"/>', extra)
    )
    with pytest.raises(RobotError, match=r"nq=3, nv=3 .* 4 components"):
        CartPole(model_path=path)


def test_mjcf_that_does_not_compile(cartpole_mjcf):
    path = cartpole_mjcf(lambda xml: xml.replace('joint="slider" gear', 'joint="rail" gear'))
    with pytest.raises(RobotError, match="does not compile"):
        CartPole(model_path=path)


def test_an_edited_but_valid_mjcf_loads(cartpole_mjcf):
    path = cartpole_mjcf(lambda xml: xml.replace('mass="0.1"', 'mass="0.2"'))
    task = CartPole(model_path=path)
    assert task.model.body("pole").mass[0] == 0.2
    assert task.pinocchio_model().inertias[2].mass == pytest.approx(0.2)


# -- names --------------------------------------------------------------------------------
def test_unknown_robot_and_variant():
    with pytest.raises(RobotError, match=r"unknown robot 'nosuchbot'.*cartpole"):
        load_task("nosuchbot")
    with pytest.raises(RobotError, match="no action variant 'hover'"):
        CartPole("hover")


# -- states and actions -------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((2, 5)), np.zeros((2, 2, 4))])
def test_initial_state_of_the_wrong_shape(cartpole, bad):
    with pytest.raises(RobotError, match=r"4 components .*x.*theta"):
        cartpole.check_states(bad)
    with pytest.raises(RobotError, match="4 components"):
        rollout(cartpole, None, bad)  # refused before the policy is touched


def test_initial_state_not_finite(cartpole):
    with pytest.raises(RobotError, match="NaN or inf"):
        cartpole.check_states([0.0, np.inf, 0.0, 0.0])


def test_mountaincar_state_outside_the_track(mountaincar):
    with pytest.raises(RobotError, match="position must be in"):
        mountaincar.check_states([2.0, 0.0])
    with pytest.raises(RobotError, match="velocity"):
        mountaincar.check_states([-0.5, 1.0])


def test_bad_actions(cartpole, cartpole_continuous):
    with pytest.raises(RobotError, match="outside"):
        cartpole.check_action(np.array([0, 2]), 2)
    with pytest.raises(RobotError, match="integers"):
        cartpole.check_action(np.array([0.5]), 1)
    with pytest.raises(RobotError, match="NaN"):
        cartpole_continuous.check_action(np.array([[np.nan]]), 1)
    np.testing.assert_array_equal(cartpole_continuous.check_action([[3.0]], 1), [[1.0]])


# -- the command line ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "nosuchbot", "--policy", "lqr"], "unknown robot 'nosuchbot'"),
        (["eval", "cartpole", "--policy", "nosuchpolicy"], "unknown policy 'nosuchpolicy'"),
        (["eval", "cartpole", "--policy", "energy"], "drives ['mountaincar']"),
        (["eval", "cartpole-continuous", "--policy", "lqr-paper"], "discrete variant"),
        (["eval", "cartpole", "--policy", "lqr", "--episodes", "0"], "at least 1"),
        (["eval", "cartpole", "--policy", "lqr", "--episodes", "1001"], "[1, 1000]"),
        (["eval", "cartpole", "--policy", "lqr", "--episodes", "ten"], "not an integer"),
        (["eval", "cartpole", "--policy", "lqr", "--set", "r"], "key=value"),
        (["eval", "cartpole", "--policy", "lqr", "--set", "gain=2"], "gain"),
        (["eval", "cartpole", "--policy", "lqr", "--set", "r=-1"], "R > 0"),
        (["eval", "cartpole"], "--policy"),
        (["record", "cartpole", "--demonstrator", "lqr", "--episodes", "2"], "--out"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_cli_bad_input_exits_2(run_cli, argv, message):
    rc, _, err = run_cli(*argv)
    assert rc == 2
    assert message in err
    assert "Traceback" not in err


def test_cli_unwritable_json_fails_before_evaluating(run_cli, tmp_path):
    rc, out, err = run_cli(
        "eval", "cartpole", "--policy", "lqr", "--json", tmp_path / "no" / "r.json"
    )
    assert rc == 2 and "does not exist" in err and out == ""


# -- paths: results stay under results/, --out must be a directory ---------------------------
_TINY = """
name = "NAME"
seeds = [0]
eval_states = 3
[[robot]]
task = "cartpole"
demonstrator = "lqr"
methods = []
"""


@pytest.mark.parametrize("name", ["../../esc", "a/b", "..", ".", "/abs", "x\\ny", ""])
def test_a_suite_name_that_is_no_folder_name_is_refused(run_cli, tmp_path, monkeypatch, name):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)  # run without --out from a subfolder
    suite = work / "s.toml"
    suite.write_text(_TINY.replace('"NAME"', json.dumps(name)))
    rc, _, err = run_cli("bench", "--preset", suite)
    assert rc == 2, err
    assert "a suite name is one folder name under results/" in err
    assert len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b", "s.toml"]  # nothing made


@pytest.mark.parametrize("where", ["file", "file/sub"])
def test_bench_out_under_a_file_is_bad_input(run_cli, tmp_path, where):
    (tmp_path / "file").write_text("mine")
    suite = tmp_path / "s.toml"
    suite.write_text(_TINY.replace("NAME", "tiny"))
    rc, _, err = run_cli("bench", "--preset", suite, "--out", tmp_path / where)
    assert rc == 2, err  # as `rpcl train --out FILE`
    assert f"{tmp_path / 'file'} is a file, not a directory" in err
    assert (tmp_path / "file").read_text() == "mine"


# -- one line ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "cartpole", "--policy", "lqr", "--episodes", "1", "--set",
          "q_weights=[1e308,1e308,1e308,1e308]"], "lqr: cartpole: the Riccati equation has no"),
        (["train", "cartpole", "--demonstrator", "lqr", "--set", "rh\no=1"],
         "--set 'rh\\no': unknown hyper-parameter"),
        (["train", "cartpole", "--demonstrator", "lqr", "--set", "stop=a\nb"],
         "stop='a\\nb': choose one of"),
    ],
)  # fmt: skip
def test_one_line_and_no_warning_before_it(run_cli, tmp_path, argv, message):
    rc, _, err = run_cli(*argv, *(["--out", tmp_path / "o"] if argv[0] == "train" else []))
    assert rc == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and "warning" not in err


def test_mpc_with_weights_beyond_the_float_range_is_one_line(run_cli):
    rc, _, err = run_cli("eval", "cartpole-continuous", "--policy", "mpc", "--episodes", 1,
                         "--set", "q_weights=[1e308,1e308,1e308,1e308]")  # fmt: skip
    assert rc == 2 and "the Riccati equation has no solution" in err, err
    assert len(err.strip().splitlines()) == 1 and "warning" not in err
    rc, _, err = run_cli("eval", "cartpole-continuous", "--policy", "mpc", "--episodes", 1,
                         "--set", "horizon=1000000000000000")  # fmt: skip
    assert rc == 2 and "the horizon must be in [1, 1000] steps" in err


@pytest.mark.parametrize("seed", ["18446744073709551616", "-1", "4294967296"])
@pytest.mark.parametrize("command", ["train", "record"])
def test_a_seed_out_of_range_names_seed(run_cli, tmp_path, seed, command):
    argv = [command, "cartpole", "--demonstrator", "lqr", "--seed", seed]
    argv += ["--episodes", "1", "--out", tmp_path / ("o.npz" if command == "record" else "o")]
    rc, _, err = run_cli(*argv)
    assert rc == 2
    errors = [line for line in err.splitlines() if "error:" in line]
    assert errors == [f"rpcl {command}: error: argument --seed: must be in [0, 4294967295], "
                      f"got {int(seed)}"]  # fmt: skip
    assert not list(tmp_path.iterdir())


def test_record_episodes_beyond_the_maximum_is_one_line(run_cli, tmp_path):
    out = tmp_path / "d.npz"
    rc, _, err = run_cli("record", "cartpole", "--demonstrator", "lqr", "--episodes",
                         "1000000000000", "--out", out)  # fmt: skip
    assert rc == 2 and "demonstration episodes must be in [1, 100000], got 1000000000000" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
