"""The drone's state layout and its batched simulator: ``B`` drones over one floor.

The state is MuJoCo's ``(qpos, qvel)`` of the free joint ``root`` of ``model.xml``; the
slices below are read from the model once, by joint name. :class:`CrazyflieSimulator` adds
what landing needs to :class:`robots.mujoco_task.MujocoSimulator`: the take-off bookkeeping,
the rotor thrusts as the actuators' own wrench, and the floor contacts.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from robots.base import RobotError
from robots.crazyflie.attitude import quat_to_rot
from robots.crazyflie.rotors import rotor_wrenches
from robots.mujoco_task import MujocoSimulator, joint_addresses

MODEL_XML = Path(__file__).with_name("model.xml")  # the drone alone (Pinocchio reads it)


def free_joint_layout(model: mujoco.MjModel) -> tuple[slice, slice, slice, slice]:
    """The state's position, quaternion, linear and angular velocity slices of the drone's
    free joint ``root``, from its addresses in the model."""
    q, v = joint_addresses(model, "root")
    nq = model.nq
    return (
        slice(q.start, q.start + 3),
        slice(q.start + 3, q.stop),
        slice(nq + v.start, nq + v.start + 3),
        slice(nq + v.start + 3, nq + v.stop),
    )


# Where the state (qpos, then qvel) holds what, computed once from model.xml's joint "root":
# POSITION and QUATERNION are also the qpos slices; LINEAR_DOF and ANGULAR_DOF the qvel ones.
POSITION, QUATERNION, VELOCITY, ANGULAR_VELOCITY = free_joint_layout(
    mujoco.MjModel.from_xml_path(str(MODEL_XML))
)
X, Y, Z = range(POSITION.start, POSITION.stop)
NQ = QUATERNION.stop  # qpos of one drone
LINEAR_DOF = slice(VELOCITY.start - NQ, VELOCITY.stop - NQ)
ANGULAR_DOF = slice(ANGULAR_VELOCITY.start - NQ, ANGULAR_VELOCITY.stop - NQ)
OBSERVED = np.r_[POSITION, VELOCITY]  # the observation (x, y, z, vx, vy, vz)


class CrazyflieSimulator(MujocoSimulator):
    """``B`` drones over one floor, with the per-episode bookkeeping landing needs.

    ``airborne[i]`` records that copy ``i`` has risen above the take-off height since its
    state was last set: a touchdown counts only after a take-off, so the start on the floor
    is not a landing. ``set_state`` resets it from the given state.

    Rotor thrusts go in through :meth:`apply_thrust`. A single copy uses the MJCF's motor
    actuators. A batch applies the same wrench as a body force (``xfrc_applied``): in
    MuJoCo 4.0.1 a site transmission computes a dense ``3 × nv`` Jacobian for every actuator,
    ``O(nu · nv) = O(B²)`` per step — 160 ms of a 230 ms physics step at ``B = 1000`` — while
    the body force costs ``O(B)``. The wrench is the actuators' own (:func:`rotor_wrenches`:
    gear, site, ``ctrlrange``), and ``tests/robots/test_crazyflie.py`` checks that a batch
    evolves as the single copy does.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        single: mujoco.MjModel,
        batch_size: int,
        takeoff_height: float,
        rotors: mujoco.MjModel,
    ) -> None:
        super().__init__(model, single, batch_size)
        self.takeoff_height = takeoff_height
        self.airborne = np.zeros(batch_size, dtype=bool)
        # Map each geom to its copy (-1 for the world); the floor is the world's contact geom.
        copy_of_body = np.full(model.nbody, -1)
        self.bodies = np.zeros(batch_size, dtype=np.int64)
        for body in range(1, model.nbody):
            jnt = model.body_jntadr[body]
            if jnt >= 0:
                copy_of_body[body] = model.jnt_qposadr[jnt] // self.nq
                self.bodies[copy_of_body[body]] = body
        self.geom_copy = copy_of_body[model.geom_bodyid]
        floors = np.flatnonzero((model.geom_bodyid == 0) & (model.geom_contype > 0))
        if len(floors) != 1:
            raise RobotError(f"a crazyflie batch needs exactly one floor geom, found {len(floors)}")
        self.floor = int(floors[0])
        # Rotor model, from the single copy's actuators.
        self.native = model.nu == batch_size * rotors.nu
        self.wrench = rotor_wrenches(rotors)
        self.thrust_low = rotors.actuator_ctrlrange[:, 0].copy()
        self.thrust_high = rotors.actuator_ctrlrange[:, 1].copy()
        self.com = rotors.body_ipos[rotors.body_jntadr >= 0][0].copy()
        # Flat views of MjData for the compiled one-copy period (robots/crazyflie/fast.py).
        self.flat_qpos, self.flat_qvel, self.flat_ctrl = (
            self.data.qpos,
            self.data.qvel,
            self.data.ctrl,
        )

    def set_state(self, state: np.ndarray, rows: np.ndarray | None = None) -> None:
        super().set_state(state, rows)
        up = state[:, Z] > self.takeoff_height
        if rows is None:
            self.airborne[:] = up
        else:
            self.airborne[rows] = up[rows]

    def apply_thrust(self, thrust: np.ndarray) -> None:
        """Set the rotor thrusts ``(B, 4)`` (N) for the next physics steps."""
        if self.native:
            self.ctrl[:] = thrust
            return
        thrust = np.clip(thrust, self.thrust_low, self.thrust_high)  # as ctrlrange clamps
        body = thrust @ self.wrench.T  # (B, 6) body-frame wrench about the body origin
        # The attitude at the current qpos, as the next mj_step's kinematics will see it
        # (data.xmat still holds the previous step's).
        R = quat_to_rot(self.qpos[:, QUATERNION])
        force = np.einsum("bij,bj->bi", R, body[:, :3])
        # xfrc_applied acts at the centre of mass: move the torque there from the origin.
        torque = np.einsum("bij,bj->bi", R, body[:, 3:] - np.cross(self.com, body[:, :3]))
        self.data.xfrc_applied[self.bodies, :3] = force
        self.data.xfrc_applied[self.bodies, 3:] = torque

    def on_floor(self) -> np.ndarray:
        """Boolean ``(B,)``: some geom of copy ``i`` touches the floor now."""
        touching = np.zeros(self.batch_size, dtype=bool)
        ncon = self.data.ncon
        if ncon:
            pair = self.data.contact.geom[:ncon]
            other = np.where(pair[:, 0] == self.floor, pair[:, 1], pair[:, 0])
            hit = (pair == self.floor).any(axis=1)
            copies = self.geom_copy[other[hit]]
            touching[copies[copies >= 0]] = True
        return touching
