"""The walker gait demonstrator: its model quantities, optimiser, artifact and behaviour."""

from __future__ import annotations

import json
import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from controllers import load_demonstrator
from controllers.walker_cmaes import CMAES
from controllers.walker_gait import WalkerGait
from controllers.walker_gait_artifact import ARTIFACT, DEFAULT_SETTINGS, inputs_hash, load_artifact
from controllers.walker_gait_search import optimise
from controllers.walker_model import LEFT, RIGHT, WalkerModel
from controllers.walker_simbicon import PARAMS, Simbicon, from_unit, param_bounds, to_unit
from robots import RobotError
from robots.walker.task import Walker


@pytest.fixture(scope="module")
def task() -> Walker:
    return Walker()


@pytest.fixture(scope="module")
def gait(task) -> WalkerGait:
    return load_demonstrator("gait", task)


def test_model_quantities_match_mujoco(task):
    """Foot heights, ankle positions and CoM from Pinocchio equal MuJoCo's at random poses."""
    kin = WalkerModel(task)
    m = task.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    states = task.sample_initial_states(rng, 6)
    states[:, 3:9] += rng.uniform(-0.4, 0.4, (6, 6))
    states[:, [4, 7]] = -np.abs(states[:, [4, 7]])
    out = kin.evaluate(states, np.array([RIGHT, LEFT] * 3))
    for i, state in enumerate(states):
        d.qpos[:], d.qvel[:] = state[:9], state[9:]
        mujoco.mj_forward(m, d)
        for leg, side in enumerate(("right", "left")):
            g = m.geom(f"{side}_foot").id
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g, 1]
            low = min(d.geom_xpos[g, 2] + axis[2], d.geom_xpos[g, 2] - axis[2])
            assert out["foot_z"][i, leg] == pytest.approx(low - m.geom_size[g, 0], abs=1e-9)
            ankle = m.joint(f"{side}_ankle").id
            assert out["ankle_x"][i, leg] == pytest.approx(d.xanchor[ankle, 0], abs=1e-9)
        assert out["com_x"][i] == pytest.approx(d.subtree_com[1, 0], abs=1e-9)
        mujoco.mj_subtreeVel(m, d)
        assert out["com_vx"][i] == pytest.approx(d.subtree_linvel[1, 0], abs=1e-9)


def test_feed_forward_is_the_static_inverse_dynamics(task):
    """``ff`` balances gravity with a wrench at the stance foot: root rows vanish, the swing
    leg gets exactly its gravity torque."""
    kin = WalkerModel(task)
    pm, pd = kin.model, kin.model.createData()
    states = task.evaluation_states(4)
    stance = np.array([LEFT, RIGHT, LEFT, RIGHT])
    out = kin.evaluate(states, stance)
    for i, state in enumerate(states):
        q = state[:9]
        g = pin.computeGeneralizedGravity(pm, pd, q)
        pin.computeJointJacobians(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        frame = kin.foot_frames[stance[i]]
        J = pin.getFrameJacobian(pm, pd, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[[0, 2, 4]]
        wrench, *_ = np.linalg.lstsq(J.T, g - out["ff"][i], rcond=None)
        np.testing.assert_allclose(J.T @ wrench + out["ff"][i], g, atol=1e-9)
        np.testing.assert_allclose(out["ff"][i, :3], 0.0, atol=1e-9)
        swing = task.legs[1 - stance[i]]  # (hip, knee, ankle) of the swinging leg
        np.testing.assert_allclose(out["ff"][i, swing], g[swing], atol=1e-12)
        assert wrench[1] == pytest.approx(
            pm.gravity.linear[2] * -sum(pm.inertias[j].mass for j in range(pm.njoints)), rel=1e-9
        )  # the stance foot carries the whole weight


def test_cmaes_stays_in_the_box_and_converges():
    """A quadratic whose minimum lies outside the box: CMA-ES ends on the box's boundary."""
    centre = np.array([0.3, 0.7, 1.5, -0.5])
    es = CMAES(np.full(4, 0.5), 0.2, seed=1)
    for _ in range(150):
        x = es.ask()
        assert np.all((x >= 0.0) & (x <= 1.0))
        es.tell(x, np.sum((x - centre) ** 2, axis=1))
    target = np.clip(centre, 0.0, 1.0)
    np.testing.assert_allclose(es.mean, target, atol=2e-3)


def test_optimised_parameters_respect_the_limits(task, gait):
    """Every parameter inside its search range, joint targets inside the model's joint limits,
    and the action inside the actuators' control range."""
    low, high = param_bounds(task)
    values = np.asarray(gait.artifact["params"])
    assert values.shape == (len(PARAMS),)
    assert np.all((values >= low - 1e-12) & (values <= high + 1e-12))
    for p, lo, hi in zip(PARAMS, low, high, strict=True):
        if p.joint is not None:
            jlo, jhi = task.model.jnt_range[task.model.joint(p.joint).id]
            assert jlo <= lo <= hi <= jhi
    np.testing.assert_allclose(from_unit(task, to_unit(task, values)), values, rtol=1e-12)
    rng = np.random.default_rng(0)
    wild = task.evaluation_states(8) + rng.normal(0, 0.5, (8, 18))
    g = Simbicon(task, values)
    g.reset(wild)
    action = g.act(wild)
    assert action.shape == (8, 6)
    assert np.all(np.abs(action) <= 1.0)


def test_artifact_hash_is_checked(task, tmp_path):
    art = load_artifact(task, ARTIFACT, strict=True)  # the shipped artifact is current
    assert art["inputs_hash"] == inputs_hash(task, DEFAULT_SETTINGS)
    assert ARTIFACT.stat().st_size < 1_000_000
    stale = dict(art, inputs_hash="0" * 16)
    path = tmp_path / "stale.json"
    path.write_text(json.dumps(stale))
    with pytest.warns(RuntimeWarning, match="rebuild"):
        WalkerGait(task, artifact=path)
    with pytest.raises(RobotError, match="rebuild"):
        WalkerGait(task, artifact=path, strict=True)
    with pytest.raises(RobotError, match="--rebuild"):
        WalkerGait(task, artifact=tmp_path / "missing.json")


def test_walks_without_falling_from_standing(task, gait):
    """From a few evaluation states, through the batch API: no fall in 2 s, forward motion
    after 1 s (the first step starts from standing), more than 0.5 m after 2 s."""
    states = task.evaluation_states(4)
    sim = task.make_simulator(len(states))
    sim.set_state(states)
    gait.reset(task.observe(states), states)
    for k in range(80):
        state = sim.get_state()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            action = gait.act(task.observe(state), state)
        result = task.step(sim, action)
        assert not result.failed.any()
        if k == 39:
            assert np.all(sim.get_state()[:, 1] > 0.0)
    assert np.all(sim.get_state()[:, 1] > 0.5)


def test_gait_settles_into_a_periodic_cycle(task, gait):
    """SIMBICON's gait is a limit cycle: after it settles, successive strides repeat."""
    state0 = task.evaluation_states(1)
    sim = task.make_simulator(1)
    sim.set_state(state0)
    gait.reset(task.observe(state0), state0)
    touchdowns, x = [], []
    previous = gait.gait.stance.copy()
    for k in range(480):  # 12 s
        state = sim.get_state()
        action = gait.act(task.observe(state), state)
        if gait.gait.stance[0] == RIGHT and previous[0] == LEFT:
            touchdowns.append((k, state[0].copy()))
        previous = gait.gait.stance.copy()
        assert not task.step(sim, action).failed[0]
        x.append(sim.qpos[0, 1])
    assert len(touchdowns) >= 6
    (k1, _), (k2, s2), (k3, s3) = touchdowns[-3:]
    assert abs((k3 - k2) - (k2 - k1)) <= 2  # stride period repeats within two control steps
    # The state at touchdown repeats (x excluded): joint angles within 0.1 rad.
    np.testing.assert_allclose(s3[[0, 2, 3, 4, 5, 6, 7, 8]], s2[[0, 2, 3, 4, 5, 6, 7, 8]], atol=0.1)
    speed = (x[-1] - x[119]) / (360 * task.control_period)
    assert speed > 0.5


def test_optimisation_runs_and_keeps_its_bounds(task):
    """A tiny run of the rebuild path: an artifact with bounded parameters and its hash."""
    settings = {
        "stages": [[2, 2, 0.3]],
        "population": 6,
        "horizon_steps": 20,
        "validation_states": 2,
    }
    art = optimise(task, settings)
    low, high = param_bounds(task)
    values = np.asarray(art["params"])
    assert np.all((values >= low - 1e-12) & (values <= high + 1e-12))
    assert art["inputs_hash"] == inputs_hash(task, {**DEFAULT_SETTINGS, **settings})
    assert art["inputs_hash"] != inputs_hash(task, DEFAULT_SETTINGS)
    assert len(art["cost_history"]) == 2
    json.dumps(art)  # the artifact is plain JSON
