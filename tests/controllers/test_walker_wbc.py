"""The walker's whole-body QP controller (CasADi): physical QP solutions, and it walks."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import load_demonstrator
from controllers.walker_gait import WalkerGait
from controllers.walker_wbc import WalkerWBC
from robots import load_task
from rpcl.evaluation import rollout


@pytest.fixture(scope="module")
def walker():
    return load_task("walker")


def test_wbc_walks_from_fixed_states(walker) -> None:
    wbc = load_demonstrator("wbc", walker)
    assert isinstance(wbc, WalkerWBC)
    res = rollout(walker, wbc, walker.evaluation_states(3))
    speed = res.final_states[:, 1] / (res.lengths * walker.control_period)
    assert not res.failed.any() and res.lengths.tolist() == [1000] * 3
    assert speed.min() >= 0.7, speed
    assert wbc.failures == 0 and wbc.solves > 2000


def test_qp_solution_is_physical(walker) -> None:
    """The QP's torques, accelerations and contact wrench obey the model it was given."""
    wbc = WalkerWBC(walker)
    NQ, NU = wbc.nq, wbc.nu  # the decision vector: (q̈, τ, λ)
    res = rollout(walker, WalkerGait(walker), walker.evaluation_states(1), record=True)
    state = res.trajectories[0][200:201]  # mid-stride, in single support
    wbc.reset(None, state)
    wbc.gait.act(state)
    tau = wbc._solve(state[0], wbc.gait.last_targets, 0)
    captured = wbc.last_qp
    z, A = captured["x"], captured["a"]
    assert tau is not None and np.allclose(tau, z[NQ : NQ + NU])
    np.testing.assert_allclose(A[: NQ + 3] @ z, captured["lba"][: NQ + 3], atol=1e-6)
    fx, fz, my = z[NQ + NU :]
    assert fz > 0 and abs(fx) <= wbc.mu * fz + 1e-9
    assert np.all(tau >= wbc.tau_low - 1e-9) and np.all(tau <= wbc.tau_high + 1e-9)
    # Equations of motion against Pinocchio, independently of the QP's own matrices.
    import pinocchio as pin

    model = walker.pinocchio_model()
    data = model.createData()
    q, v = state[0, :NQ], state[0, NQ:]
    stance = int(wbc.gait.last_targets["stance"][0])
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = wbc.gait.kin.foot_frames[stance]
    J = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    tau_full = np.concatenate([np.zeros(3), tau]) + J[[0, 2, 4]].T @ z[NQ + NU :]
    tau_full -= walker.model.dof_damping * v
    np.testing.assert_allclose(pin.aba(model, data, q, v, tau_full), z[:NQ], atol=1e-6)
    # The centre of pressure lies under the foot capsule.
    height = data.oMf[frame].translation[2]
    assert abs((my + height * fx) / fz) <= wbc.foot_half + 1e-9


def test_a_failed_solve_falls_back_to_the_gait(walker) -> None:
    states = walker.evaluation_states(2)
    wbc, gait = WalkerWBC(walker), WalkerGait(walker)

    def broken(**_):
        raise RuntimeError("solver crashed")

    wbc._qp = broken
    wbc.reset(None, states)
    gait.reset(None, states)
    wbc._single[:] = True  # past the first step: the QP is asked, and fails
    np.testing.assert_array_equal(wbc.act(None, states), gait.act(None, states))
    assert wbc.failures == 2
