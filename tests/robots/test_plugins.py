"""Plug-in checks: each newcomer mistake gets one message naming the robot, the file and the fix.

Every case is a robot in a distribution of its own, made from the double pendulum of
``tests/plugin_robot`` with one mistake, and plugged in as an installed distribution would be
(:func:`robots.testing.temporary_distribution`). A broken plug-in must never break the other
robots or ``import rpcl``.
"""

from __future__ import annotations

import contextlib
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from robots import (
    RobotError,
    RobotWarning,
    check_robot,
    load_task,
    robot_classes,
    robot_problems,
    testing,
)
from tests.helpers import PLUGIN_ROBOT, REPO_ROOT

PACKAGE = "rpcl_double_pendulum"
BUILT_IN = {"cartpole", "crazyflie", "mountaincar", "walker"}


@pytest.fixture
def plugin(tmp_path: Path) -> Iterator[Callable[..., Path]]:
    """``plugin(name, edit=..., entry=..., dist=...)``: install an edited copy of the plugin."""
    stack = contextlib.ExitStack()
    count = 0

    def install(
        package: str,
        edit: Callable[[str], str] = lambda src: src,
        entry: str | None = None,
        dist: str | None = None,
        package_data: bool = True,
        pyproject: bool = True,
        xml: Callable[[str], str] = lambda src: src,
    ) -> Path:
        nonlocal count
        count += 1
        root = tmp_path / f"src{count}"
        shutil.copytree(PLUGIN_ROBOT / PACKAGE, root / package)
        task = root / package / "task.py"
        task.write_text(edit(task.read_text()))
        model = root / package / "model.xml"
        model.write_text(xml(model.read_text()))
        if pyproject:
            data = '[tool.setuptools.package-data]\n"*" = ["*.xml"]\n' if package_data else ""
            (root / "pyproject.toml").write_text(
                '[build-system]\nrequires = ["setuptools>=69"]\n'
                'build-backend = "setuptools.build_meta"\n\n'
                f'[project]\nname = "{dist or package}"\nversion = "0.1"\n\n' + data
            )
        name = entry or package.replace("_", "-")
        eps = {"rpcl.robots": {name: f"{package}.task:DoublePendulum"}}
        site = tmp_path / f"site{count}"
        stack.enter_context(testing.temporary_distribution(root, site, entry_points=eps))
        return root

    with stack:
        yield install


def renamed(name: str, env: str) -> Callable[[str], str]:
    """Edit: the task registers as ``name`` with gymnasium stem ``env``."""
    return lambda src: src.replace('"double-pendulum"', f'"{name}"').replace(
        '"DoublePendulum"', f'"{env}"'
    )


def one_line(message: str) -> bool:
    return "\n" not in message.strip()


def test_the_plugin_robot_passes_every_check(plugin) -> None:
    plugin("dp_ok", edit=renamed("dp-ok", "DpOk"))
    assert "dp-ok" in robot_classes() and not robot_problems()
    testing.check_plugin("dp-ok")


def test_missing_env_name_breaks_neither_import_nor_other_robots(plugin, run_cli) -> None:
    plugin(
        "dp_noenv", edit=lambda s: renamed("dp-noenv", "X")(s).replace('    env_name = "X"\n', "")
    )
    with pytest.warns(RobotWarning, match="env_name"):
        classes = robot_classes()
    assert BUILT_IN <= set(classes) and "dp-noenv" not in classes
    [message] = robot_problems()["dp-noenv"]
    assert one_line(message)
    assert "robot 'dp-noenv'" in message and "task.py" in message
    assert "does not set 'env_name'" in message and 'env_name = "Acrobot"' in message
    import rpcl.envs

    # registering the environments names the left-out robot in one line, not each problem
    with pytest.warns(RobotWarning, match=r"left out: dp-noenv; `rpcl robots` names"):
        assert "rpcl/CartPole-v0" in rpcl.envs.register_envs()
    rc, _, err = run_cli("robots", "--check", "dp-noenv")
    assert rc == 2 and "env_name" in err
    rc, _, err = run_cli("eval", "cartpole", "--policy", "lqr", "--episodes", "2")
    assert rc == 0, err
    rc, _, err = run_cli("eval", "dp-noenv", "--policy", "lqr", "--episodes", "2")
    assert rc == 2 and "does not set 'env_name'" in err


def test_rpcl_robots_exits_2_for_a_robot_broken_at_load_and_lists_the_others(
    plugin, run_cli
) -> None:
    """A problem found loading a robot (here: no env_name) exits 2, as one found building it
    does, and is said once, on one line; the healthy robots are listed all the same."""
    plugin(
        "dp_noenv", edit=lambda s: renamed("dp-noenv", "X")(s).replace('    env_name = "X"\n', "")
    )
    rc, out, err = run_cli("robots")
    assert rc == 2
    assert "rpcl/CartPole-v0" in out and "dp-noenv" not in out
    lines = [line for line in err.splitlines() if "dp-noenv" in line]
    assert len(lines) == 1 and "does not set 'env_name'" in lines[0], err
    rc, out, _ = run_cli("robots", "--help")
    assert rc == 0 and "exit status 2" in " ".join(out.split())


def test_import_rpcl_survives_a_broken_plugin(plugin, tmp_path: Path) -> None:
    root = plugin("dp_broken", edit=lambda s: s + "\nraise ImportError('half-written plug-in')\n")
    site = next(tmp_path.glob("site*"))
    code = "import rpcl, robots; print(sorted(robots.robot_classes()))"
    env = {"PYTHONPATH": f"{root}:{site}:{REPO_ROOT}", "PATH": "/usr/bin"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "cartpole" in done.stdout and "half-written plug-in" in done.stderr
    # once each, one line each, without a source line of the harness
    warned = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(warned) == 2, done.stderr
    assert "left out: dp-broken" in warned[0] and "half-written plug-in" in warned[1]
    assert all(line.startswith("rpcl.robots:0: RobotWarning: ") for line in warned)


def test_name_differing_from_the_entry_point(plugin, run_cli) -> None:
    plugin("dp_named", edit=renamed("acrobot", "Named"), entry="dp-named")
    [message] = robot_problems()["dp-named"]
    assert one_line(message)
    assert "DoublePendulum.name is 'acrobot' but its entry point is named 'dp-named'" in message
    assert "set name = 'dp-named'" in message
    rc, _, err = run_cli("robots", "--check", "dp-named")
    assert rc == 2 and "entry point is named 'dp-named'" in err


def test_a_clash_with_a_built_in_robot_names_both_distributions(plugin) -> None:
    plugin("dp_clash", edit=renamed("cartpole", "Clash"), entry="cartpole", dist="my-robots")
    [message] = robot_problems()["cartpole"]
    assert one_line(message)
    assert "'rpcl-bench'" in message and "'my-robots'" in message
    assert "the robot of 'rpcl-bench' is kept" in message and "rename the entry point" in message
    with pytest.warns(UserWarning, match="registered by both"):
        assert robot_classes()["cartpole"].__module__ == "robots.cartpole.task"


def test_wrong_observation_size_fails_at_load_not_in_training(plugin, run_cli) -> None:
    plugin(
        "dp_obs",
        edit=lambda s: (
            renamed("dp-obs", "DpObs")(s)
            .replace(
                'observation_names = ("q1", "q2", "v1", "v2")', 'observation_names = ("q1", "q2")'
            )
            .replace("observation_scale = (limit, limit, 2.0, 2.0)", "")
        ),
    )
    with pytest.raises(RobotError, match=r"observe\(\) returns shape \(1, 4\)") as exc:
        load_task("dp-obs")
    assert one_line(str(exc.value)) and "robot 'dp-obs'" in str(exc.value)
    assert "observation_names has 2 features" in str(exc.value)
    rc, _, err = run_cli("robots", "--check", "dp-obs")
    assert rc == 2 and "observation_names has 2 features" in err
    rc, _, err = run_cli("eval", "dp-obs", "--policy", "lqr", "--episodes", "2")
    assert rc == 2 and "observation_names has 2 features" in err
    rc, _, err = run_cli("robots")
    assert rc == 2 and "dp-obs" in err


def test_observation_scale_of_the_wrong_length(plugin) -> None:
    plugin(
        "dp_scale",
        edit=lambda s: renamed("dp-scale", "DpScale")(s).replace(
            "observation_scale = (limit, limit, 2.0, 2.0)", "observation_scale = (1.0,)"
        ),
    )
    with pytest.raises(RobotError, match="observation_scale has 1 entries"):
        load_task("dp-scale")


def test_action_spec_with_more_components_than_actuators(plugin, run_cli) -> None:
    def edit(src: str) -> str:
        src = renamed("dp-act", "DpAct")(src)
        src = src.replace("low=(-1.0, -1.0), high=(1.0, 1.0)", "low=(-1.0,) * 3, high=(1.0,) * 3")
        return src.replace("action.reshape(-1, 2)", "action.reshape(sim.batch_size, 2)")

    plugin("dp_act", edit=edit)
    rc, _, err = run_cli("robots", "--check", "dp-act")
    message = err.strip().removeprefix("rpcl robots --check: ")
    assert rc == 2 and one_line(message)
    assert "robot 'dp-act'" in message and "task.py" in message
    assert "has 3 components and the model has 2 actuator(s)" in message
    assert "give one action component per actuator" in message


def test_model_file_missing_from_a_regular_install(plugin, tmp_path: Path) -> None:
    root = plugin("dp_wheel", edit=renamed("dp-wheel", "DpWheel"), pyproject=False)
    site = tmp_path / "site1"
    # As pip installs a wheel built without package-data: the package in site-packages,
    # RECORD listing its Python files, and no model.xml.
    shutil.move(str(root / "dp_wheel"), site / "dp_wheel")
    (site / "dp_wheel" / "model.xml").unlink()
    info = next(site.glob("*.dist-info"))
    (info / "RECORD").write_text("dp_wheel/__init__.py,,\ndp_wheel/task.py,,\n")
    assert "dp-wheel" not in robot_problems()  # the loader does not build robots
    [message] = check_robot("dp-wheel")
    assert one_line(message) and "robot 'dp-wheel'" in message
    assert "model.xml is missing from the installed package" in message
    assert '[tool.setuptools.package-data] "*" = ["*.xml"]' in message
    with pytest.raises(RobotError, match="package-data"):
        load_task("dp-wheel")


def test_model_file_not_shipped_by_an_editable_install(plugin) -> None:
    plugin("dp_edit", edit=renamed("dp-edit", "DpEdit"), package_data=False)
    [message] = check_robot("dp-edit")
    assert one_line(message) and "does not ship model.xml in a wheel" in message
    assert "package-data" in message


NO_ACTUATORS = r"(?s)\s*<actuator>.*</actuator>"


def one_motor(src: str) -> str:
    """Edit: a one-dimensional action written into the model's controls as (B, 1)."""
    return src.replace("low=(-1.0, -1.0), high=(1.0, 1.0)", "low=(-1.0,), high=(1.0,)").replace(
        "action.reshape(-1, 2)", "action.reshape(-1, 1)"
    )


def test_a_model_without_actuators_fails_every_check(plugin, run_cli, tmp_path: Path) -> None:
    """No <actuator> and no required_actuators: the action could move nothing."""
    import re

    plugin(
        "dp_noact",
        edit=lambda s: one_motor(renamed("dp-noact", "DpNoact")(s)).replace(
            'required_actuators = ("shoulder_motor", "elbow_motor")', "required_actuators = ()"
        ),
        xml=lambda x: re.sub(NO_ACTUATORS, "", x),
    )
    rc, _, err = run_cli("robots", "--check", "dp-noact")
    message = err.strip().removeprefix("rpcl robots --check: ")
    assert rc == 2 and one_line(message), err
    assert "has 1 components and the model has 0 actuator(s)" in message
    with pytest.raises(AssertionError, match="0 actuator"):
        testing.check_robot_passes("dp-noact", tmp_path, gym=False)
    with pytest.raises(RobotError, match="0 actuator"):
        load_task("dp-noact")  # nor does the gymnasium environment run with the action ignored


def test_two_motors_and_a_one_dimensional_action_are_refused(plugin, run_cli) -> None:
    """NumPy would broadcast the (B, 1) action into both motors; the simulator refuses it."""
    from robots.mujoco_task import MujocoSimulator

    plugin("dp_one", edit=lambda s: one_motor(renamed("dp-one", "DpOne")(s)))
    rc, _, err = run_cli("robots", "--check", "dp-one")
    message = err.strip().removeprefix("rpcl robots --check: ")
    assert rc == 2 and one_line(message)
    assert "has 1 components and the model has 2 actuator(s)" in message
    assert "give one action component per actuator" in message
    cls = robot_classes()["dp-one"]
    model = cls.__mro__[1].__new__(cls)  # the model alone, without the task's checks
    model.model_path = cls.model_path
    sim = MujocoSimulator(model._load_and_validate(), model._load_and_validate(), 1)
    with pytest.raises(RobotError, match=r"shape \(1, 1\) .* 2 actuator\(s\): expected shape"):
        sim.advance(np.ones((1, 1)), 1)
    sim.advance(np.ones((1, 2)), 1)  # one control per actuator is what it takes


def test_a_control_method_of_the_wrong_width_is_named(plugin) -> None:
    """A task that maps actions through control() is checked on control()'s output."""

    def edit(src: str) -> str:
        src = renamed("dp-ctrl", "DpCtrl")(src)
        return src.replace(
            "    def step(self, sim",
            "    def control(self, action):\n"
            "        return action.reshape(-1, 2)[:, :1]\n\n"
            "    def step(self, sim",
        ).replace(
            "sim.advance(action.reshape(-1, 2),", "sim.advance(self.control(action).repeat(2, 1),"
        )

    plugin("dp_ctrl", edit=edit)
    [message] = check_robot("dp-ctrl")
    assert one_line(message)
    assert "control() returns shape (2, 1)" in message and "2 actuator(s)" in message


def test_an_action_that_changes_nothing_is_named(plugin, tmp_path: Path) -> None:
    """A step() that drops one action component moves the robot all the same: only the
    effect of each component shows the mistake."""
    plugin(
        "dp_dead",
        edit=lambda s: renamed("dp-dead", "DpDead")(s).replace(
            "sim.advance(action.reshape(-1, 2),",
            "sim.advance(action.reshape(-1, 2) * [1.0, 0.0],",
        ),
    )
    [message] = check_robot("dp-dead")
    assert one_line(message) and "action component 1 changes nothing" in message
    with pytest.raises(AssertionError, match="action component 1 changes nothing"):
        testing.check_robot_passes("dp-dead", tmp_path, gym=False)


def test_a_typo_in_model_path_names_model_path(plugin, run_cli) -> None:
    """Not "ship it in package-data": the file is there, model_path names another."""
    import gymnasium as gym

    import rpcl.envs

    plugin(
        "dp_typo",
        edit=lambda s: renamed("dp-typo", "DpTypo")(s).replace(
            'with_name("model.xml")', 'with_name("modle.xml")'
        ),
    )
    expected = "modle.xml does not exist (that folder has model.xml); fix DoublePendulum.model_path"
    [message] = check_robot("dp-typo")
    assert one_line(message) and expected in message and "package-data" not in message
    with pytest.raises(RobotError, match=r"does not exist \(that folder has model.xml\)"):
        load_task("dp-typo")
    rpcl.envs.register_envs()
    with pytest.raises(RobotError, match=r"fix DoublePendulum\.model_path in task\.py"):
        gym.make("rpcl/DpTypo-v0")
    for argv in (("robots", "--check", "dp-typo"), ("eval", "dp-typo", "--policy", "lqr")):
        rc, _, err = run_cli(*argv)
        assert rc == 2 and expected in err and "package-data" not in err, argv
    rc, _, err = run_cli("robots")
    lines = [line for line in err.splitlines() if "dp-typo" in line]
    assert rc == 2 and len(lines) == 1 and expected in lines[0], err


def test_mujocos_multi_line_xml_errors_come_on_one_line(plugin, run_cli) -> None:
    plugin(
        "dp_xml",
        edit=renamed("dp-xml", "DpXml"),
        xml=lambda x: x.replace('<joint name="elbow"', '<joint name="elbow" range="1 2 3"'),
    )
    rc, _, err = run_cli("robots")
    lines = [line for line in err.splitlines() if "dp-xml" in line]
    assert rc == 2 and len(lines) == 1, err
    assert "model.xml" in lines[0]
    with pytest.raises(RobotError) as exc:
        load_task("dp-xml")
    assert one_line(str(exc.value))


def test_headless_gymnasium_check_env_with_its_defaults(plugin, monkeypatch) -> None:
    """gymnasium's check_env, render check included, passes without a display: the
    environment lists 'human' only where a display exists."""
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import rpcl.envs
    from rpcl.rendering import rendering_available

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    plugin("dp_gym", edit=renamed("dp-gym", "DpGym"))
    testing.check_gym_env("dp-gym")
    rpcl.envs.register_envs()
    env = gym.make("rpcl/DpGym-v0").unwrapped
    assert "human" not in env.metadata["render_modes"]
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*observation space m.*infinity")
        check_env(env)
    monkeypatch.setenv("DISPLAY", ":0")
    modes = gym.make("rpcl/DpGym-v0").unwrapped.metadata["render_modes"]
    assert modes == (["rgb_array", "human"] if rendering_available() else [])


def test_observation_bounds_bound_the_gymnasium_space(plugin) -> None:
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import rpcl.envs

    bounds = "observation_bounds = ((-4.0, -4.0, -50.0, -50.0), (4.0, 4.0, 50.0, 50.0))"
    plugin(
        "dp_box",
        edit=lambda s: renamed("dp-box", "DpBox")(s).replace(
            "    time_limit = 300", f"    {bounds}\n    time_limit = 300"
        ),
    )
    rpcl.envs.register_envs()
    env = gym.make("rpcl/DpBox-v0").unwrapped
    assert env.observation_space.high.tolist() == [4.0, 4.0, 50.0, 50.0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert not [w for w in caught if "infinity" in str(w.message)]
    plugin(
        "dp_badbox",
        edit=lambda s: renamed("dp-badbox", "DpBadbox")(s).replace(
            "    time_limit = 300",
            "    observation_bounds = ((-1.0,), (1.0,))\n    time_limit = 300",
        ),
    )
    with pytest.raises(RobotError, match="observation_bounds must be"):
        load_task("dp-badbox")
