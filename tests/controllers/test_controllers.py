"""Demonstrators: the cart-pole LQRs and MountainCar energy pumping."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controllers import Demonstrator, demonstrator_classes, demonstrators_for, load_demonstrator
from controllers.linear import linearize
from controllers.lqr import LQR, PaperCartPoleLQR
from robots import RobotError, load_task
from rpcl.evaluation import rollout


def test_registry():
    classes = demonstrator_classes()
    assert {"lqr", "lqr-paper", "energy"} <= set(classes)
    assert all(issubclass(c, Demonstrator) for c in classes.values())
    assert {"lqr", "lqr-paper"} <= set(demonstrators_for("cartpole"))
    assert "lqr-paper" not in demonstrators_for("cartpole", "continuous")
    assert demonstrators_for("mountaincar", "continuous") == ["energy"]
    with pytest.raises(RobotError, match="unknown demonstrator 'pid'"):
        load_demonstrator("pid", load_task("cartpole"))


# -- LQR ----------------------------------------------------------------------------------
def test_linearisation_matches_finite_differences_of_aba(cartpole):
    """A, B from pin.computeABADerivatives vs central differences of pin.aba at upright."""
    lin = linearize(cartpole)
    np.testing.assert_array_equal(lin.x0, np.zeros(4))  # the operating point: upright at rest
    A, B = lin.A, lin.B
    model = cartpole.pinocchio_model()
    data = model.createData()
    gear = cartpole.model.actuator("push").gear[0]

    def f(x: np.ndarray, u: float) -> np.ndarray:
        q, v = x[:2], x[2:]
        return np.concatenate([v, pin.aba(model, data, q, v, np.array([gear * u, 0.0]))])

    eps = 1e-6
    A_fd = np.column_stack([(f(eps * e, 0.0) - f(-eps * e, 0.0)) / (2 * eps) for e in np.eye(4)])
    B_fd = ((f(np.zeros(4), eps) - f(np.zeros(4), -eps)) / (2 * eps))[:, None]
    np.testing.assert_allclose(A, A_fd, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, atol=1e-7)
    # The physics it must contain: gravity destabilises theta; a push accelerates the cart.
    assert A[3, 1] > 0 and B[2, 0] > 0 and B[3, 0] < 0
    # Against the closed form of the rod-on-cart model (m_c 1, m_p 0.1, l 0.5, g 9.8).
    mc, mp, half, g = 1.0, 0.1, 0.5, 9.8
    denom = half * (4 / 3 - mp / (mc + mp))
    assert A[3, 1] == pytest.approx(g / denom, rel=1e-9)
    assert B[3, 0] == pytest.approx(-gear / (mc + mp) / denom, rel=1e-9)


@pytest.mark.parametrize("variant", ["discrete", "continuous"])
def test_lqr_closed_loop_is_stable(variant):
    lqr = LQR(load_task("cartpole" if variant == "discrete" else "cartpole-continuous"))
    eig = np.linalg.eigvals(lqr.Ad - lqr.Bd @ lqr.K)
    assert np.all(np.abs(eig) < 1.0), eig
    assert np.max(np.abs(np.linalg.eigvals(lqr.Ad))) > 1.0  # the open loop is unstable


def test_lqr_weights_follow_brysons_rule(cartpole):
    lqr = LQR(cartpole)
    q = lqr.params()["Q"]
    assert q == pytest.approx([1 / 2.4**2, 1 / np.deg2rad(12) ** 2, 1.0, 1.0])
    assert lqr.params()["R"] == 1.0
    with pytest.raises(RobotError, match="Q weights"):
        LQR(cartpole, q_weights=(1.0, 1.0))


def small_angle_states(n: int = 9) -> np.ndarray:
    theta = np.linspace(-0.15, 0.15, n)  # up to 8.6 degrees, inside the 12 degree limit
    return np.column_stack([np.zeros(n), theta, np.zeros(n), np.zeros(n)])


@pytest.mark.parametrize("task_fixture", ["cartpole", "cartpole_continuous"])
def test_lqr_keeps_the_mujoco_cartpole_upright(request, task_fixture):
    task = request.getfixturevalue(task_fixture)
    res = rollout(task, LQR(task), small_angle_states(), record=True)
    assert res.lengths.tolist() == [1000] * 9 and not res.failed.any()
    final = res.final_states
    assert np.all(np.abs(final[:, 1]) < 0.02)  # the pole is up at the end
    assert np.all(np.abs(final[:, 0]) < 0.5)  # and the cart near the middle
    if task.action_spec.discrete is False:
        # Continuous LQR converges to the equilibrium.
        assert np.all(np.abs(final) < 1e-3)


def test_paper_gain(cartpole):
    d = PaperCartPoleLQR(cartpole)
    np.testing.assert_array_equal(d.K, [-0.9299, -2.0221, 32.3251, 11.0069])
    obs = np.array([[0.0, 0.0, 0.01, 0.0], [0.0, 0.0, -0.01, 0.0]])
    assert d.act(obs, None).tolist() == [1, 0]  # leaning right: push right
    res = rollout(cartpole, d, small_angle_states(5))
    assert res.lengths.min() > 100  # balances for a while, not perfectly


def test_paper_gain_refuses_the_continuous_variant(cartpole_continuous):
    with pytest.raises(RobotError, match="discrete"):
        PaperCartPoleLQR(cartpole_continuous)
    with pytest.raises(RobotError, match="discrete"):
        load_demonstrator("lqr-paper", cartpole_continuous)


def test_demonstrator_refuses_another_robot(mountaincar, cartpole):
    with pytest.raises(RobotError, match="not a MuJoCo robot"):
        LQR(mountaincar)
    with pytest.raises(RobotError, match="drives"):
        load_demonstrator("energy", cartpole)


# -- energy pumping -----------------------------------------------------------------------
@pytest.mark.parametrize("task_fixture", ["mountaincar", "mountaincar_continuous"])
def test_energy_pumping_reaches_the_goal(request, task_fixture):
    task = request.getfixturevalue(task_fixture)
    states = np.array([[-0.6, 0.0], [-0.5, 0.0], [-0.4, 0.0], [-1.0, 0.0], [0.3, -0.05]])
    res = rollout(task, load_demonstrator("energy", task), states, record=True)
    assert res.success.all() and (res.lengths < 300).all()
    goal = 0.5 if task.action_spec.discrete else 0.45
    assert np.all(res.final_states[:, 0] >= goal)
    assert all(traj[:-1, 0].max() < goal for traj in res.trajectories)  # ends at the goal
