"""The Crazyflie's rotor geometry, read from the MJCF actuators (gear, site, lever arm)."""

from __future__ import annotations

import mujoco
import numpy as np

from robots.base import RobotError


def rotor_wrenches(model: mujoco.MjModel) -> np.ndarray:
    """Body-frame wrench per newton of each rotor command, read from the MJCF actuators.

    Returns the ``(6, nu)`` map from rotor thrusts to the wrench ``(force, torque)`` about
    the body origin, both in the body frame: the force is the actuator gear's force part
    along the site axes, the torque its torque part plus the site's lever arm (``r × F``).
    This is exactly what MuJoCo's site transmission applies (for a body whose frame is its
    only body frame, as here).
    """
    cols = []
    for i in range(model.nu):
        if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_SITE:
            raise RobotError(f"actuator {model.actuator(i).name!r} does not act on a site")
        site = model.actuator_trnid[i, 0]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.site_quat[site])
        rot = rot.reshape(3, 3)
        force = rot @ model.actuator_gear[i, :3]
        torque = rot @ model.actuator_gear[i, 3:] + np.cross(model.site_pos[site], force)
        cols.append([*force, *torque])
    return np.array(cols).T


def rotor_wrench_matrix(model: mujoco.MjModel) -> np.ndarray:
    """The ``(4, nu)`` mixer: rotor thrusts to ``(F_z, tau_x, tau_y, tau_z)`` (body frame)."""
    wrench = rotor_wrenches(model)
    if np.any(np.abs(wrench[:2]) > 1e-12):
        raise RobotError("rotor thrusts must act along the body z axis")
    return wrench[2:]
