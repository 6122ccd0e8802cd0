"""``robots.testing``, the public helper a robot's own distribution tests itself with, run on
the harness's robots and on the double pendulum of tests/plugin_robot."""

from __future__ import annotations

from pathlib import Path

import pytest

from robots import load_task, robot_classes, testing
from robots.cartpole.task import CartPole
from tests.helpers import PLUGIN_ROBOT


@pytest.mark.parametrize("name", sorted(robot_classes()))
def test_every_built_in_robot_passes_the_plugin_checks(name: str) -> None:
    testing.check_plugin(name)


@pytest.mark.parametrize("name", ["cartpole", "walker"])
def test_engines_agree_on_the_hinge_and_slide_robots(name: str) -> None:
    testing.check_engines_agree(load_task(name))


@pytest.mark.parametrize("name", ["cartpole", "crazyflie"])
def test_bad_mjcf_copies_are_refused(name: str, tmp_path: Path) -> None:
    testing.check_bad_mjcf(name, tmp_path)


def test_the_helpers_fail_on_a_broken_robot(cartpole_mjcf, tmp_path: Path) -> None:
    """Checks that cannot fail are no checks: each one catches its own fault."""
    heavier = cartpole_mjcf(lambda xml: xml.replace('mass="0.1"', 'mass="0.2"'))
    task = CartPole(model_path=heavier)
    task.pinocchio_model = lambda: CartPole().pinocchio_model()  # the other engine's model
    with pytest.raises(AssertionError, match="mass matrix"):
        testing.check_engines_agree(task)
    with pytest.raises(AssertionError, match="pinned"):
        testing.check_evaluation_hash("cartpole", "0000000000000000")


def test_a_robot_outside_robots_passes_every_check(tmp_path: Path) -> None:
    with testing.temporary_distribution(PLUGIN_ROBOT, tmp_path / "site"):
        digest = testing.check_robot_passes("double-pendulum", tmp_path)
    assert digest == "f0b8149fb1820a6c"
    assert "double-pendulum" not in robot_classes()  # gone with the distribution
