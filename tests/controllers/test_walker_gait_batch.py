"""The gait's kinematics, batched for speed: the same numbers as the per-row formulas."""

from __future__ import annotations

import numpy as np

from controllers.walker_model import WalkerModel
from robots import load_task


def test_batched_evaluate_equals_the_per_row_formulas():
    """Feed-forward and mass matrix as first written, one row at a time (np.linalg.solve of
    each 3 x 3 system, np.triu(M) + np.triu(M, 1).T): bit for bit."""
    task = load_task("walker")
    kin = WalkerModel(task)
    rng = np.random.default_rng(0)
    states = task.sample_initial_states(rng, 40)
    legs = task.legs.ravel()
    states[:, legs] += rng.uniform(-0.6, 0.6, (40, legs.size))  # poses away from standing
    stance = rng.integers(0, 2, 40)
    batch = kin.evaluate(states, stance)
    pin, model, data = kin.pin, kin.model, kin.data
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i, (row, leg) in enumerate(zip(states, stance, strict=True)):
        q = row[: task.model.nq]
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        g = pin.computeGeneralizedGravity(model, data, q)
        Jp = pin.getFrameJacobian(model, data, kin.foot_frames[leg], frame)[[0, 2, 4]]
        ff = g - Jp.T @ np.linalg.solve(Jp[:, :3].T, g[:3])
        M = pin.crba(model, data, q)
        assert np.array_equal(batch["ff"][i], ff)
        assert np.array_equal(batch["M"][i], np.triu(M) + np.triu(M, 1).T)
        alone = kin.evaluate(row[None], stance[i : i + 1])
        assert all(np.array_equal(alone[k][0], batch[k][i]) for k in batch)
