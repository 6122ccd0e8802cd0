"""The generic ``lqr`` and ``mpc``: any MuJoCo robot from its task spec alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers import demonstrators_for, load_demonstrator
from controllers.drone_mpc import DroneMPC
from controllers.linear import linearize, operating_point
from controllers.lqr import LQR
from controllers.mpc import MPC
from robots import RobotError, load_task, testing
from robots.cartpole.task import CartPole
from rpcl.evaluation import rollout
from tests.helpers import PLUGIN_ROBOT

# The gain of the cart-pole LQR as first derived (Pinocchio model, 20 ms, Bryson weights);
# the generic lqr must reproduce it.
CARTPOLE_K = [-0.3262099378642795, -8.434746794851149, -1.0500964260319066, -2.102579854952806]


@pytest.fixture
def double_pendulum(tmp_path: Path):
    """The double pendulum of tests/plugin_robot, plugged in as an installed distribution."""
    with testing.temporary_distribution(PLUGIN_ROBOT, tmp_path / "site"):
        yield load_task("double-pendulum")


@pytest.mark.parametrize("task_id", ["cartpole", "cartpole-continuous"])
def test_generic_lqr_keeps_the_cartpole_gain(task_id: str) -> None:
    lqr = load_demonstrator("lqr", load_task(task_id))
    assert isinstance(lqr, LQR)
    np.testing.assert_allclose(lqr.K.ravel(), CARTPOLE_K, rtol=1e-9)
    assert lqr.linear.x0.tolist() == [0.0] * 4  # centre of the initial states: upright
    assert lqr.linear.u0.tolist() == [0.0]  # nothing to hold against at upright


def test_operating_point_is_the_centre_of_the_initial_states(cartpole) -> None:
    assert operating_point(cartpole).tolist() == [0.0, 0.0, 0.0, 0.0]
    shifted = type("Shifted", (CartPole,), {"operating_point": (0.5, 0.0, 0.0, 0.0)})()
    assert operating_point(shifted).tolist() == [0.5, 0.0, 0.0, 0.0]
    # A cart-pole at rest anywhere on the track is an equilibrium: the gain is the same.
    np.testing.assert_allclose(LQR(shifted).K.ravel(), CARTPOLE_K, rtol=1e-9)


def test_discrete_lqr_pushes_right_when_u_is_non_negative(cartpole) -> None:
    lqr = LQR(cartpole)
    states = np.array([[0.0, 0.01, 0.0, 0.0], [0.0, -0.01, 0.0, 0.0], [0.0] * 4])
    assert lqr.act(None, states).tolist() == [1, 0, 1]


def test_lqr_refuses_a_point_that_is_not_an_equilibrium() -> None:
    leaning = type("Leaning", (CartPole,), {"operating_point": (0.0, 0.1, 0.0, 0.0)})()
    with pytest.raises(RobotError, match=r"not an equilibrium.*joint 'hinge'"):
        LQR(leaning)
    moving = type("Moving", (CartPole,), {"operating_point": (0.0, 0.0, 0.3, 0.0)})()
    with pytest.raises(RobotError, match=r"not an equilibrium: velocity 'x_dot'"):
        LQR(moving)


def test_lqr_refuses_an_uncontrollable_linearisation(cartpole_mjcf) -> None:
    unpowered = cartpole_mjcf(lambda xml: xml.replace('gear="10"', 'gear="0"'))
    with pytest.raises(RobotError, match=r"not stabilisable.*joint 'hinge'"):
        LQR(CartPole("continuous", model_path=unpowered))


def test_generic_controllers_refuse_what_they_cannot_model(mountaincar) -> None:
    with pytest.raises(RobotError, match="not a MuJoCo robot"):
        LQR(mountaincar)
    with pytest.raises(RobotError, match=r"joint 'rootz' needs a generalised force"):
        LQR(load_task("walker"))
    with pytest.raises(RobotError, match="free joint"):
        LQR(load_task("crazyflie-thrust"))
    with pytest.raises(RobotError, match="continuous-action"):
        MPC(load_task("cartpole"))
    assert "lqr" not in demonstrators_for("walker") and "mpc" not in demonstrators_for("walker")
    assert {"lqr", "mpc"} <= set(demonstrators_for("cartpole", "continuous"))


def test_mpc_equals_lqr_where_no_bound_is_active(cartpole_continuous) -> None:
    lqr, mpc = LQR(cartpole_continuous), MPC(cartpole_continuous, horizon=30)
    small = np.array([[0.01, 0.005, 0.0, -0.01]])
    mpc.reset(cartpole_continuous.observe(small), small)
    np.testing.assert_allclose(mpc.act(None, small), lqr.act(None, small), atol=1e-7)
    big = np.array([[0.0, 0.2, 0.0, 1.0]])  # LQR asks for more than the actuator gives
    assert abs(lqr.control(big)[0, 0]) > 1.0
    mpc.reset(cartpole_continuous.observe(big), big)
    assert abs(mpc.act(None, big)[0, 0]) == pytest.approx(1.0)
    assert mpc.failures == 0


def test_mpc_balances_the_continuous_cartpole(cartpole_continuous) -> None:
    mpc = load_demonstrator("mpc", cartpole_continuous)
    res = rollout(cartpole_continuous, mpc, cartpole_continuous.evaluation_states(3))
    assert res.lengths.tolist() == [1000] * 3 and mpc.failures == 0


def test_mpc_of_the_drone_is_its_specialisation() -> None:
    task = load_task("crazyflie-thrust")
    mpc = load_demonstrator("mpc", task)
    assert isinstance(mpc, DroneMPC) and MPC.for_task(task) is DroneMPC
    assert demonstrators_for("crazyflie", "thrust") == ["mpc"]


def test_a_robot_from_outside_gets_lqr_and_mpc_for_free(double_pendulum) -> None:
    """A robot brought from outside: MJCF and task spec only, ``lqr`` balances it."""
    task = double_pendulum
    assert {"lqr", "mpc"} <= set(demonstrators_for(task.name))
    lin = linearize(task)
    assert np.max(np.abs(np.linalg.eigvals(lin.Ad))) > 1.0  # unstable upright
    lqr = load_demonstrator("lqr", task)
    res = rollout(task, lqr, task.evaluation_states(200))
    assert res.lengths.min() == task.time_limit and not res.failed.any()
    mpc = load_demonstrator("mpc", task)
    res = rollout(task, mpc, task.evaluation_states(4))
    assert res.lengths.min() == task.time_limit and mpc.failures == 0


def test_linearisation_includes_joint_damping(double_pendulum) -> None:
    """Pinocchio's ABA has no damping; the linear model adds MuJoCo's (finite differences)."""
    import mujoco

    task = double_pendulum
    lin = linearize(task)
    model, data = task.model, mujoco.MjData(task.model)
    eps = 1e-6

    def qacc(v: np.ndarray) -> np.ndarray:
        data.qpos[:], data.qvel[:], data.ctrl[:] = 0.0, v, 0.0
        mujoco.mj_forward(model, data)
        return data.qacc.copy()

    cols = [(qacc(eps * e) - qacc(-eps * e)) / (2 * eps) for e in np.eye(2)]
    np.testing.assert_allclose(lin.A[2:, 2:], np.column_stack(cols), atol=1e-6)
    assert np.all(np.diag(lin.A[2:, 2:]) < 0)
