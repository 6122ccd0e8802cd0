"""The planar walker task: model loading, two-engine agreement, batching, task definition."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import load_task
from robots.walker.task import JOINTS, Walker, dm_control_walker_xml
from tests.helpers import REPO_ROOT


@pytest.fixture(scope="module")
def task() -> Walker:
    return Walker()


def test_model_comes_from_dm_control_and_is_not_copied(task):
    path = dm_control_walker_xml()
    assert path.is_file() and "dm_control" in path.parts
    assert task.model_path == path
    assert not list(REPO_ROOT.joinpath("robots", "walker").glob("*.xml"))
    assert [task.model.joint(i).name for i in range(task.model.njnt)] == list(JOINTS)
    assert load_task("walker").name == "walker"


def test_edits_are_visual_only(task):
    """The edited model drops the textures but keeps every dynamics parameter of the file."""
    raw = mujoco.MjSpec.from_file(str(task.model_path)).compile()
    edited = task.model
    assert raw.ntex == 2 and edited.ntex == 0
    for field in (
        "body_mass",
        "body_inertia",
        "body_ipos",
        "body_pos",
        "jnt_range",
        "dof_armature",
        "dof_damping",
        "actuator_gear",
        "actuator_ctrlrange",
        "geom_size",
        "geom_friction",
        "geom_contype",
        "geom_conaffinity",
    ):
        np.testing.assert_array_equal(getattr(raw, field), getattr(edited, field), err_msg=field)
    assert raw.opt.timestep == edited.opt.timestep == 0.0025
    assert task.control_period == pytest.approx(0.025)


def test_mujoco_and_pinocchio_agree(task):
    """Mass matrix, bias and gravity forces at random states.

    Both engines evaluate the same rigid-body algorithms (CRB and RNEA) on the same
    parameters, so they must agree to round-off: tolerance 1e-9 relative to the largest
    entry. MuJoCo's mass matrix includes the joint armature, as does Pinocchio's CRBA (the
    MJCF parser reads it); ``qfrc_bias`` excludes passive forces (joint damping), and
    ``pin.rnea(q, v, 0)`` adds no damping either.
    """
    m = task.model
    d = mujoco.MjData(m)
    pm = task.pinocchio_model()
    pd = pm.createData()
    assert (pm.nq, pm.nv) == (m.nq, m.nv)
    np.testing.assert_allclose(pm.armature, m.dof_armature)
    rng = np.random.default_rng(0)
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    for _ in range(20):
        q = rng.uniform(np.where(m.jnt_limited, lo, -2.0), np.where(m.jnt_limited, hi, 2.0))
        v = rng.uniform(-3, 3, m.nv)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        Mp = pin.crba(pm, pd, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(Mp, M, atol=1e-9 * np.abs(M).max())
        bias = pin.rnea(pm, pd, q, v, np.zeros(m.nv))
        np.testing.assert_allclose(bias, d.qfrc_bias, atol=1e-9 * np.abs(d.qfrc_bias).max())
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        gravity = pin.computeGeneralizedGravity(pm, pd, q)
        np.testing.assert_allclose(gravity, d.qfrc_bias, atol=1e-9 * np.abs(gravity).max())
        assert abs(gravity[0]) == pytest.approx(m.body_subtreemass[1] * 9.81)


def test_batch_copies_evolve_like_one_copy(task):
    """Copies share one floor, need no qpos offset and reproduce a single copy's motion."""
    batch = 5
    sim = task.make_simulator(batch)
    floors = [sim.model.geom(i).name for i in range(sim.model.ngeom)]
    assert sum(name.endswith("floor") for name in floors) == 1
    assert sim.model.ngeom == batch * (task.model.ngeom - 1) + 1
    assert sim.model.ntex == 0
    floor, ref = (
        sim.model.geom(next(n for n in floors if n.endswith("floor"))),
        task.model.geom("floor"),
    )
    for field in ("size", "pos", "quat", "friction", "contype", "conaffinity", "solref", "solimp"):
        np.testing.assert_array_equal(getattr(floor, field), getattr(ref, field), err_msg=field)
    np.testing.assert_array_equal(sim.offset, 0.0)
    single = task.make_simulator(1)
    state = task.evaluation_states(1)
    sim.set_state(np.repeat(state, batch, axis=0))
    single.set_state(state)
    rng = np.random.default_rng(1)
    for _ in range(40):  # one second with the same random torques in every copy
        action = rng.uniform(-0.3, 0.3, (1, 6))
        task.step(sim, np.repeat(action, batch, axis=0))
        task.step(single, action)
    ref = single.get_state()[0]
    assert np.abs(ref[:9] - state[0, :9]).max() > 0.05  # the robot did move
    np.testing.assert_allclose(sim.get_state(), np.repeat(ref[None], batch, 0), atol=1e-8)
    # Each copy's feet touch the one floor: heights equal those of the single copy.
    assert sim.data.ncon == batch * single.data.ncon


def test_initial_states(task):
    states = task.evaluation_states()
    assert states.shape == (1000, 18)
    np.testing.assert_array_equal(states, Walker().evaluation_states())
    q, v = states[:, :9], states[:, 9:]
    assert np.all(q[:, 1] == 0.0)
    assert np.all(np.abs(q[:, [2, 3, 5, 6, 8]]) <= task.perturbation)
    assert np.all((q[:, [4, 7]] <= 0.0) & (q[:, [4, 7]] >= -task.knee_perturbation))
    assert np.all(np.abs(v) <= task.perturbation)
    # Standing: the lowest point of the robot is on the floor, and the state is not a fall.
    np.testing.assert_allclose(task.lowest_point(q[:50]), 0.0, atol=1e-12)
    assert not task.fallen(states).any()
    train = task.sample_initial_states(task.training_rng(0), 10)
    assert not np.isin(train, states).all(axis=1).any()


def test_observation_layout(task):
    state = task.evaluation_states(3)
    obs = task.observe(state)
    assert obs.shape == (3, task.observation_dim) == (3, 17)
    np.testing.assert_allclose(obs[:, 0], state[:, 0] + 1.3)  # torso height
    np.testing.assert_allclose(obs[:, 1], state[:, 2])  # pitch
    np.testing.assert_allclose(obs[:, 2:5], state[:, [10, 9, 11]])  # vx, vz, pitch rate
    np.testing.assert_allclose(obs[:, 5:11], state[:, 3:9])
    np.testing.assert_allclose(obs[:, 11:], state[:, 12:])


def test_score_falls_and_effort(task):
    """Without torque the walker collapses (a fall); the score is progress minus effort."""
    sim = task.make_simulator(2)
    sim.set_state(task.evaluation_states(2))
    action = np.array([np.zeros(6), np.full(6, 0.5)])
    x0 = sim.qpos[:, 1].copy()
    result = task.step(sim, action)
    effort = task.effort_weight * np.array([0.0, 6 * 0.25]) * task.control_period
    np.testing.assert_allclose(result.score, sim.qpos[:, 1] - x0 - effort)
    np.testing.assert_allclose(result.reward, result.score)
    failed_at = None
    for k in range(200):
        if task.step(sim, np.zeros((2, 6))).failed[0]:
            failed_at = k
            break
    assert failed_at is not None and failed_at < 120
    fallen = task.evaluation_states(1).copy()
    fallen[0, 0] = -0.5  # torso at 0.8 m
    assert task.fallen(fallen)[0]
    fallen[0, 0], fallen[0, 2] = 0.0, 0.9
    assert task.fallen(fallen)[0]


def test_fallcost_version_charges_the_fall_and_keeps_the_score():
    """walker-fallcost: the same steps and score as the walker; its reward is the score,
    minus 100 on the step that falls (``Walker.fall_cost``)."""
    plain, charged = load_task("walker"), load_task("walker-fallcost")
    # A reward version (robots.base.Task.versions), not an action variant.
    assert (charged.variant, charged.version, charged.task_id) == (
        "continuous",
        "fallcost",
        "walker-fallcost",
    )
    assert charged.gym_id == "rpcl/Walker-fallcost-v0"
    s0 = plain.sample_initial_states(np.random.default_rng(3), 4)
    sims = [t.make_simulator(4) for t in (plain, charged)]
    for sim in sims:
        sim.set_state(s0)
    fell = np.zeros(4, dtype=bool)
    for _ in range(80):
        a = np.ones((4, 6))
        r_plain, r_charged = plain.step(sims[0], a), charged.step(sims[1], a)
        np.testing.assert_array_equal(r_plain.score, r_charged.score)
        np.testing.assert_array_equal(r_plain.failed, r_charged.failed)
        expected = r_plain.score - charged.fall_cost * r_plain.failed
        np.testing.assert_allclose(r_charged.reward, expected)
        fell |= r_plain.failed
    assert fell.any()
    one = charged.make_simulator(1)
    one.set_state(s0[:1])
    for _ in range(80):
        reward, score, failed, _ = charged.step_one(one, np.ones((1, 6)))
        assert reward == (score - 100.0 if failed else score)
        if failed:
            break
    assert failed
