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

import pytest

from robots import RobotError, check_robot, load_task, robot_classes, robot_problems, testing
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
    ) -> Path:
        nonlocal count
        count += 1
        root = tmp_path / f"src{count}"
        shutil.copytree(PLUGIN_ROBOT / PACKAGE, root / package)
        task = root / package / "task.py"
        task.write_text(edit(task.read_text()))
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
    with pytest.warns(UserWarning, match="env_name"):
        classes = robot_classes()
    assert BUILT_IN <= set(classes) and "dp-noenv" not in classes
    [message] = robot_problems()["dp-noenv"]
    assert one_line(message)
    assert "robot 'dp-noenv'" in message and "task.py" in message
    assert "does not set 'env_name'" in message and 'env_name = "Acrobot"' in message
    # import rpcl in a fresh interpreter with the plugin still registered: no error
    import rpcl.envs

    with pytest.warns(UserWarning, match="env_name"):
        assert "rpcl/CartPole-v0" in rpcl.envs.register_envs()
    rc, _, err = run_cli("robots", "--check", "dp-noenv")
    assert rc == 2 and "env_name" in err
    rc, _, err = run_cli("eval", "cartpole", "--policy", "lqr", "--episodes", "2")
    assert rc == 0, err
    rc, _, err = run_cli("eval", "dp-noenv", "--policy", "lqr", "--episodes", "2")
    assert rc == 2 and "does not set 'env_name'" in err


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
