"""The cart-pole MJCF: its physical parameters, and MuJoCo and Pinocchio agreeing on it.

Template for every robot: build both engines from the one ``model.xml``, then compare the
mass matrix, the bias forces, gravity and one integration step at random states.

Tolerance. Both engines evaluate the same rigid-body equations in double precision, with
different algorithms (MuJoCo: composite rigid body + recursive Newton-Euler; Pinocchio:
CRBA, RNEA, ABA), so they agree to a few ulps of the largest term. Measured over 2000
random states (|v| ~ 2): mass matrix 3e-17, bias forces 1.3e-15, accelerations 1.4e-14
(entries up to ~100), velocities after one step 9e-16. ``ATOL = 1e-12`` leaves about two
orders of margin for other builds, while any modelling difference (a wrong mass, gravity
9.81 instead of 9.8 -- a relative 1e-3 -- or a missed inertia) is caught by many orders.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

ATOL = 1e-12
N_STATES = 50


@pytest.fixture(scope="module")
def engines(cartpole):
    m = cartpole.model
    d = mujoco.MjData(m)
    pm = cartpole.pinocchio_model()
    return m, d, pm, pm.createData()


def random_states(seed: int = 0, n: int = N_STATES) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(-2.4, 2.4, n), rng.uniform(-np.pi, np.pi, n)])
    v = rng.normal(0.0, 2.0, (n, 2))
    return q, v


def test_model_has_gymnasium_constants(cartpole):
    """The numbers robots/cartpole/README.md documents (gymnasium's CartPole)."""
    m = cartpole.model
    env = CartPoleEnv()
    cart, pole = m.body("cart"), m.body("pole")
    assert cart.mass[0] == env.masscart == 1.0
    assert pole.mass[0] == env.masspole == 0.1
    np.testing.assert_allclose(pole.ipos, [0, 0, env.length])  # half length 0.5 m
    # Uniform rod of length 2l about its centre: I = m (2l)^2 / 12.
    assert pole.inertia[1] == pytest.approx(env.masspole * (2 * env.length) ** 2 / 12, rel=1e-12)
    assert m.actuator("push").gear[0] == env.force_mag == 10.0
    np.testing.assert_array_equal(m.actuator("push").ctrlrange, [-1, 1])
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -env.gravity])
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert cartpole.control_period == pytest.approx(env.tau)  # 2 x 10 ms
    assert cartpole.x_threshold == env.x_threshold
    assert cartpole.theta_threshold == pytest.approx(env.theta_threshold_radians)
    assert m.dof_damping.tolist() == [0.0, 0.0] and m.dof_frictionloss.tolist() == [0.0, 0.0]


def test_pinocchio_reads_the_same_model(engines):
    m, _, pm, _ = engines
    assert (pm.nq, pm.nv) == (m.nq, m.nv) == (2, 2)
    assert list(pm.names)[1:] == ["slider", "hinge"]
    np.testing.assert_allclose(pm.gravity.linear, m.opt.gravity, atol=0)
    for jid, body in ((1, "cart"), (2, "pole")):
        assert pm.inertias[jid].mass == pytest.approx(m.body(body).mass[0], abs=ATOL)
    np.testing.assert_allclose(pm.inertias[2].lever, m.body("pole").ipos, atol=ATOL)


def test_mass_matrix_agrees(engines):
    m, d, pm, pd = engines
    M = np.zeros((m.nv, m.nv))
    for q, v in zip(*random_states(1), strict=True):
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        Mp = pin.crba(pm, pd, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # Pinocchio fills the upper triangle
        np.testing.assert_allclose(M, Mp, rtol=0, atol=ATOL)


def test_bias_forces_agree(engines):
    m, d, pm, pd = engines
    for q, v in zip(*random_states(2), strict=True):
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(
            d.qfrc_bias, pin.rnea(pm, pd, q, v, np.zeros(pm.nv)), rtol=0, atol=ATOL
        )


def test_gravity_agrees(engines):
    m, d, pm, pd = engines
    for q, _ in zip(*random_states(3), strict=True):
        d.qpos[:], d.qvel[:] = q, 0.0
        mujoco.mj_forward(m, d)
        g = pin.computeGeneralizedGravity(pm, pd, q)
        np.testing.assert_allclose(d.qfrc_bias, g, rtol=0, atol=ATOL)
        # Analytically: only the pole's weight acts, on the hinge: -m g l sin(theta).
        assert g[0] == pytest.approx(0.0, abs=ATOL)
        assert g[1] == pytest.approx(-0.1 * 9.8 * 0.5 * np.sin(q[1]), abs=ATOL)


def test_one_integration_step_agrees(engines):
    """MuJoCo's Euler (semi-implicit): v' = v + h aba(q, v, tau), q' = q + h v'."""
    m, _, pm, pd = engines
    h = m.opt.timestep
    gear = m.actuator("push").gear[0]
    rng = np.random.default_rng(4)
    d = mujoco.MjData(m)
    for q, v in zip(*random_states(4), strict=True):
        u = rng.uniform(-1, 1)
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, u
        mujoco.mj_step(m, d)
        tau = np.array([gear * u, 0.0])
        v_next = v + h * pin.aba(pm, pd, q, v, tau)
        q_next = q + h * v_next
        np.testing.assert_allclose(d.qvel, v_next, rtol=0, atol=ATOL)
        np.testing.assert_allclose(d.qpos, q_next, rtol=0, atol=ATOL)


def test_accelerations_equal_gymnasium_equations(engines):
    """The continuous-time dynamics are exactly gymnasium's CartPole (Barto et al. 1983)."""
    m, d, _, _ = engines
    env = CartPoleEnv()
    for q, v in zip(*random_states(5), strict=True):
        for u in (-1.0, 1.0):
            d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, u
            mujoco.mj_forward(m, d)
            theta, theta_dot, force = q[1], v[1], u * env.force_mag
            temp = (force + env.polemass_length * theta_dot**2 * np.sin(theta)) / env.total_mass
            thetaacc = (env.gravity * np.sin(theta) - np.cos(theta) * temp) / (
                env.length * (4 / 3 - env.masspole * np.cos(theta) ** 2 / env.total_mass)
            )
            xacc = temp - env.polemass_length * thetaacc * np.cos(theta) / env.total_mass
            np.testing.assert_allclose(d.qacc, [xacc, thetaacc], rtol=1e-10, atol=1e-10)


def test_one_control_step_is_close_to_gymnasium(cartpole):
    """Semi-implicit Euler at 2 x 10 ms vs gymnasium's explicit Euler at 20 ms: the same
    dynamics, a slightly different integrator (robots/cartpole/README.md)."""
    env = CartPoleEnv()
    tau = env.tau
    states = cartpole.evaluation_states(20)
    sim = cartpole.make_simulator(len(states))
    sim.set_state(states)
    cartpole.step(sim, np.ones(len(states), dtype=np.int64))
    ours = cartpole.observe(sim.get_state())
    d = mujoco.MjData(cartpole.model)
    for s, o in zip(states, ours, strict=True):
        d.qpos[:], d.qvel[:], d.ctrl[:] = s[:2], s[2:], 1.0
        mujoco.mj_forward(cartpole.model, d)
        acc = np.abs(d.qacc)  # (x_acc, theta_acc) at the start of the step
        env.reset()
        env.state = cartpole.observe(s[None])[0]
        theirs, *_ = env.step(1)
        diff = np.abs(o - theirs)  # (x, x_dot, theta, theta_dot)
        # Positions: explicit Euler moves with the old velocity, ours with the updated
        # ones: x differs by (3/4) tau^2 x_acc (2 substeps), i.e. ~3 mm under full force.
        np.testing.assert_allclose(diff[[0, 2]], 0.75 * tau**2 * acc, rtol=0.05)
        # Velocities: both integrate the same acceleration; they differ at O(tau^2).
        assert diff[[1, 3]].max() < 1e-3


def test_one_failure_rule_for_every_step_path():
    """robots.cartpole.reward.failed on arrays (the batch), on floats (step_one) and compiled
    (the one-copy kernel) gives the same answers, the thresholds themselves not failing."""
    from robots.cartpole.fast import failed_compiled
    from robots.cartpole.reward import failed

    x_max, theta_max = 2.4, 12 * 2 * np.pi / 360
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-3, 3, 200), [2.4, -2.4, np.nextafter(2.4, 3), 0.0, 0.0]])
    theta = np.concatenate([rng.uniform(-0.3, 0.3, 200), [0.0, 0.0, 0.0, theta_max, -0.3]])
    on_arrays = failed(x, theta, x_max, theta_max)
    assert on_arrays.tolist()[-5:] == [False, False, True, False, True]
    pairs = list(zip(x.tolist(), theta.tolist(), strict=True))
    assert [bool(failed(a, b, x_max, theta_max)) for a, b in pairs] == on_arrays.tolist()
    assert [failed_compiled(a, b, x_max, theta_max) for a, b in pairs] == on_arrays.tolist()
