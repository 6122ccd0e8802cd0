"""What the walker's gait reads from the Pinocchio model of walker.xml, for a batch of states.

Foot heights, ankle positions and the centre of mass (Pinocchio kinematics, the foot
capsule's geometry from the MJCF), and the static feed-forward torques ``tau = g(q) − J_cᵀ λ``
with the stance foot as the base: the planar contact wrench ``λ`` balances the unactuated
root rows of the gravity vector (``pin.computeGeneralizedGravity``, ``pin.getFrameJacobian``).
Nothing here is typed in: every number comes from the model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robots import Task

RIGHT, LEFT = 0, 1  # rows of Walker.legs, the (hip, knee, ankle) qpos indices per leg


class WalkerModel:
    """The quantities the gait reads from the Pinocchio model, for a batch of states.

    Foot geometry (capsule end points and radius) comes from the MJCF through the task's
    MuJoCo model; kinematics, centre of mass, gravity and contact Jacobians from Pinocchio.
    """

    def __init__(self, task: Task) -> None:
        import mujoco
        import pinocchio as pin

        self.pin = pin
        self.model = task.pinocchio_model()
        self.data = self.model.createData()
        mj = task.model  # type: ignore[attr-defined]
        self.foot_frames = [self.model.getFrameId(f"{side}_foot") for side in ("right", "left")]
        self.ankle_joints = [self.model.getJointId(f"{side}_ankle") for side in ("right", "left")]
        # End points of the foot capsule in its body frame (same for both feet).
        g = mj.geom("right_foot").id
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, mj.geom_quat[g])
        axis = rot.reshape(3, 3)[:, 2] * mj.geom_size[g, 1]
        self.foot_points = np.stack([mj.geom_pos[g] + axis, mj.geom_pos[g] - axis])
        self.foot_radius = float(mj.geom_size[g, 0])
        self.nq = self.model.nq
        self.upper = np.triu(np.ones((self.nq, self.nq), dtype=bool))  # on and above diagonal

    def evaluate(self, state: np.ndarray, stance: np.ndarray) -> dict[str, np.ndarray]:
        """Per row: foot heights ``(B, 2)``, ankle x ``(B, 2)``, CoM x and x-velocity ``(B,)``,
        and the static feed-forward torques ``(B, 9)`` with leg ``stance[i]`` as the base."""
        pin, model, data, NQ = self.pin, self.model, self.data, self.nq
        n = len(state)
        foot_z, ankle_x = np.empty((n, 2)), np.empty((n, 2))
        com_x, com_vx = np.empty(n), np.empty(n)
        gravity = np.empty((n, NQ))
        jacobian = np.empty((n, 3, NQ))
        crba = np.empty((n, NQ, NQ))
        frame_ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i in range(n):
            q, v = state[i, :NQ], state[i, NQ:]
            pin.computeJointJacobians(model, data, q)  # also runs forward kinematics
            pin.updateFramePlacements(model, data)
            for leg in (RIGHT, LEFT):
                placement = data.oMf[self.foot_frames[leg]]
                pts = self.foot_points @ placement.rotation.T + placement.translation
                foot_z[i, leg] = pts[:, 2].min() - self.foot_radius
                ankle_x[i, leg] = data.oMi[self.ankle_joints[leg]].translation[0]
            pin.centerOfMass(model, data, q, v)
            com_x[i], com_vx[i] = data.com[0][0], data.vcom[0][0]
            gravity[i] = pin.computeGeneralizedGravity(model, data, q)
            J = pin.getFrameJacobian(model, data, self.foot_frames[stance[i]], frame_ref)
            jacobian[i] = J[[0, 2, 4]]  # the planar wrench: force x, force z, moment about y
            crba[i] = pin.crba(model, data, q)  # the upper triangle is M
        # Per row as before, batched: LAPACK solves each 3 x 3 system as one call per row
        # would, and the mass matrix is mirrored from CRBA's upper triangle as
        # np.triu(M) + np.triu(M, 1).T did (x + 0.0 for each entry, the same numbers).
        wrench = np.linalg.solve(
            np.swapaxes(jacobian[:, :, :3], 1, 2), gravity[:, :3, None]
        )  # balances the unactuated root
        ff = np.empty((n, NQ))
        for i in range(n):
            ff[i] = gravity[i] - jacobian[i].T @ wrench[i, :, 0]
        mass = np.where(self.upper, crba, np.swapaxes(crba, 1, 2)) + 0.0
        return {
            "foot_z": foot_z,
            "ankle_x": ankle_x,
            "com_x": com_x,
            "com_vx": com_vx,
            "ff": ff,
            "M": mass,
        }


def torso_inertia(model: Any) -> float:
    """Pitch inertia [kg m²] of the torso body about the hip axis, from the Pinocchio model."""
    torso = model.inertias[model.frames[model.getFrameId("torso")].parentJoint]
    lever = torso.lever - model.jointPlacements[model.getJointId("right_hip")].translation
    return float(torso.inertia[1, 1] + torso.mass * (lever[0] ** 2 + lever[2] ** 2))
