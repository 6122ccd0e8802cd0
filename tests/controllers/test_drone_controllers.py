"""The drone demonstrators: the CasADi model against Pinocchio, and landings by PI and MPC."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controllers import load_demonstrator
from controllers.drone_model import DroneModel, error_state
from controllers.drone_mpc import DroneMPC
from controllers.drone_pi import DronePI
from robots import RobotError
from robots.crazyflie.task import Crazyflie


@pytest.fixture(scope="module")
def thrust_task() -> Crazyflie:
    return Crazyflie("thrust")


@pytest.fixture(scope="module")
def drone(thrust_task: Crazyflie) -> DroneModel:
    return DroneModel.from_task(thrust_task)


def land(task: Crazyflie, policy, states: np.ndarray, record: bool = False):
    """Run ``policy`` from ``states`` until every episode ends; final states and outcomes."""
    B = len(states)
    sim = task.make_simulator(B)
    sim.set_state(states)
    state = sim.get_state()
    policy.reset(task.observe(state), state)
    alive = np.ones(B, dtype=bool)
    reached, failed = np.zeros(B, dtype=bool), np.zeros(B, dtype=bool)
    final = state.copy()
    history = [state]
    for _ in range(task.time_limit):
        action = task.check_action(policy.act(task.observe(state), state), B)
        result = task.step(sim, action)
        state = sim.get_state()
        history.append(state)
        reached |= alive & result.reached
        failed |= alive & result.failed
        ended = alive & (result.reached | result.failed)
        final[ended] = state[ended]
        alive &= ~ended
        if not alive.any():
            break
    final[alive] = state[alive]
    return final, reached, failed, np.stack(history, axis=1) if record else None


# -- the prediction model ------------------------------------------------------------------
def test_casadi_dynamics_match_pinocchio_aba(thrust_task: Crazyflie, drone: DroneModel) -> None:
    """Symbolic free-body dynamics = ``pin.aba`` at random states (round-off, 1e-9 relative)."""
    model = thrust_task.pinocchio_model()
    data = model.createData()
    aba = drone.casadi_aba()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = pin.randomConfiguration(model, -np.ones(7), np.ones(7))
        v = rng.normal(0, 3, 6)
        tau = rng.normal(0, 0.05, 6)
        expected = pin.aba(model, data, q, v, tau)
        R = pin.Quaternion(q[3:]).toRotationMatrix()
        got = np.array(aba(R, v, tau)).ravel()
        assert np.allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def test_hover_linearisation_matches_aba_derivatives(
    thrust_task: Crazyflie, drone: DroneModel
) -> None:
    """The MPC's (A, B) equal Pinocchio's analytical ABA derivatives at hover."""
    model = thrust_task.pinocchio_model()
    data = model.createData()
    A, B = drone.linearise_hover()
    q0, v0 = pin.neutral(model), np.zeros(6)
    pin.computeABADerivatives(model, data, q0, v0, drone.actuation @ drone.hover_thrust)
    minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
    assert np.allclose(A[6:, :6], data.ddq_dq, atol=1e-9)
    assert np.allclose(A[6:, 6:], data.ddq_dv, atol=1e-9)
    assert np.allclose(B[6:], minv @ drone.actuation, rtol=1e-9)
    assert np.allclose(A[:6, 6:], np.eye(6))  # kinematics at the identity attitude
    # Hover: four equal thrusts of m g / 4, with m and g from the model.
    assert drone.hover_thrust == pytest.approx(np.full(4, drone.mass * 9.81 / 4))
    # Non-trivial coupling: a pitch angle accelerates along +x (g · θ).
    assert A[6, 4] == pytest.approx(9.81)


def test_error_state_uses_body_frame_velocity(thrust_task: Crazyflie) -> None:
    state = np.zeros((1, 13))
    yaw = np.pi / 2
    state[0, 3:7] = (np.cos(yaw / 2), 0, 0, np.sin(yaw / 2))  # facing +y
    state[0, 7:10] = (0.0, 1.0, 0.0)  # flying along world +y = body +x
    x = error_state(state, np.zeros((1, 3)))
    assert x[0, 3:6] == pytest.approx([0, 0, yaw])
    assert x[0, 6:9] == pytest.approx([1.0, 0, 0], abs=1e-12)


# -- MPC -------------------------------------------------------------------------------------
def test_mpc_respects_thrust_bounds_and_falls_back_safely(thrust_task: Crazyflie) -> None:
    mpc = DroneMPC(thrust_task)
    states = thrust_task.evaluation_states(2)
    states[:, 2] = 0.3
    states[1, 10:13] = (20.0, -20.0, 5.0)  # spinning hard: bounds must be active
    mpc.reset(thrust_task.observe(states), states)
    action = mpc.act(thrust_task.observe(states), states)
    assert action.shape == (2, 4) and np.all((action >= 0) & (action <= 1))
    assert np.any((action[1] < 1e-9) | (action[1] > 1 - 1e-9))  # a bound is active
    assert mpc.failures == 0 and mpc.solves == 2

    def broken(**_):
        raise RuntimeError("solver crashed")

    assert np.array_equal(mpc.act(thrust_task.observe(states), states), action)
    assert mpc.solves == 2  # an unchanged state (an ended episode) costs no solve
    mpc.qp._solver = broken
    states[:, 2] += 1e-3
    fallback = mpc.act(thrust_task.observe(states), states)  # previous plan, shifted
    assert mpc.failures == 2 and np.all(np.isfinite(fallback))
    mpc.reset(thrust_task.observe(states), states)
    hover = mpc.act(thrust_task.observe(states), states)  # no plan yet: hover thrust
    m = mpc.model
    assert hover == pytest.approx(
        np.tile((m.hover_thrust - m.thrust_low) / (m.thrust_high - m.thrust_low), (2, 1))
    )
    assert mpc.failures == 4


def test_mpc_drives_only_the_thrust_variant() -> None:
    with pytest.raises(RobotError, match="thrust"):
        load_demonstrator("mpc", Crazyflie("discrete"))


def test_mpc_lands_inside_the_circle(thrust_task: Crazyflie) -> None:
    mpc = load_demonstrator("mpc", thrust_task)
    states = thrust_task.evaluation_states(6)
    final, reached, failed, _ = land(thrust_task, mpc, states)
    assert reached.all() and not failed.any()
    assert np.hypot(final[:, 0], final[:, 1]).max() < thrust_task.landing_radius
    assert mpc.failures == 0


# -- PI ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["discrete", "continuous"])
def test_pi_lands_inside_the_circle(variant: str) -> None:
    task = Crazyflie(variant)
    pi = load_demonstrator("pi", task)
    assert isinstance(pi, DronePI)
    states = task.evaluation_states(8)
    final, reached, failed, history = land(task, pi, states, record=True)
    assert reached.all() and not failed.any()
    assert np.hypot(final[:, 0], final[:, 1]).max() < task.landing_radius
    # The paper's staging: in transit between start and goal the drone flies level at height.
    dist = np.hypot(history[..., 0], history[..., 1])
    transit = (dist > 0.4) & (dist < 1.0)
    assert transit.any() and np.all(history[..., 2][transit] > 0.3)


def test_pi_discrete_actions_are_valid() -> None:
    task = Crazyflie("discrete")
    pi = DronePI(task)
    states = task.evaluation_states(3)
    actions = pi.act(task.observe(states), states)
    assert actions.dtype.kind == "i" and np.all(actions == 5)  # on the floor: take off
