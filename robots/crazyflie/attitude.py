"""The Crazyflie's inner attitude loop as plain arithmetic, shared by the batch and the
compiled one-copy control period.

:meth:`robots.crazyflie.task.Crazyflie.rotor_thrusts` evaluates these functions on arrays
over a batch; :mod:`robots.crazyflie.fast` compiles the very same functions for floats. Every
sum is written out in one fixed order, so both compute the same numbers bit for bit.
"""

from __future__ import annotations

import numpy as np

# A column of the written-out inner loop: an array over a batch, or one float.
Column = np.ndarray | float


def quat_to_rot(quat: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrices ``(B, 3, 3)`` of quaternions ``(w, x, y, z)``.

    Written out element by element (:func:`_rotation_columns`), so that every sum has one
    fixed order: the one-copy kernel of :mod:`robots.crazyflie.fast` computes the same
    numbers bit for bit.
    """
    quat = np.asarray(quat, dtype=np.float64)
    rows = _rotation_columns(quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3])
    return np.stack(
        [np.stack(rows[0:3], -1), np.stack(rows[3:6], -1), np.stack(rows[6:9], -1)], axis=1
    )


def _rotation_columns(qw: Column, qx: Column, qy: Column, qz: Column) -> tuple[Column, ...]:
    """The nine entries ``R00, R01, ..., R22`` of the normalised quaternion's rotation.

    Plain arithmetic on arrays (a batch) or on floats (the compiled one-copy kernel), so
    both evaluate the same expressions in the same order.
    """
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / n, qx / n, qy / n, qz / n
    return (
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    )


def attitude_thrusts(
    vr_x: Column, vr_y: Column, vr_z: Column,
    qw: Column, qx: Column, qy: Column, qz: Column,
    vx: Column, vy: Column, vz: Column,
    wx: Column, wy: Column, wz: Column,
    gains: np.ndarray, J: np.ndarray, U: np.ndarray, low: np.ndarray, high: np.ndarray,
) -> tuple[Column, Column, Column, Column]:  # fmt: skip
    """The inner loop of :meth:`Crazyflie.rotor_thrusts`, one expression per quantity.

    Every argument but the last five is a column (array over a batch, or a float for the
    compiled one-copy kernel, which compiles this very function): velocity set-point
    ``vr``, attitude quaternion ``q``, linear velocity ``v`` (world) and angular velocity
    ``w`` (body). ``gains`` holds ``(k_x, k_y, k_z, a_max, mass, gravity, min_force_z,
    wn², 2ζwn)``, ``J`` the inertia, ``U`` the unmixer (wrench to rotor thrusts), ``low`` and
    ``high`` the thrust bounds. Returns the four rotor thrusts. Sums are written out, not
    left to matmul or einsum, whose order depends on the BLAS kernel the CPU picks.
    """
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = _rotation_columns(qw, qx, qy, qz)
    # Velocity P loop; the horizontal acceleration bounded so the commanded tilt stays small.
    ax, ay, az = gains[0] * (vr_x - vx), gains[1] * (vr_y - vy), gains[2] * (vr_z - vz)
    horiz = np.sqrt(ax * ax + ay * ay)
    shrink = np.minimum(1.0, gains[3] / np.maximum(horiz, 1e-12))
    fx, fy = gains[4] * (ax * shrink), gains[4] * (ay * shrink)
    fz = np.maximum(gains[4] * (az + gains[5]), gains[6])  # never invert
    fn = np.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / fn, fy / fn, fz / fn  # desired body z: along the force
    thrust = fx * R02 + fy * R12 + fz * R22  # the force along the current body z axis
    # Desired heading (yaw) zero: y_des = z_des × e_x = (0, z_z, -z_y), normalised;
    # x_des = y_des × z_des.
    yn = np.sqrt(zz * zz + zy * zy)
    yy, yz = zz / yn, -zy / yn
    xx, xy, xz = yy * zz - yz * zy, yz * zx, -(yy * zx)
    # Attitude error on SO(3): e_R = vee(R_des^T R - R^T R_des) / 2 (Lee et al. 2010).
    # E = R_des^T R has E_ik = d_i . R[:, k] with d_0 = x_des, d_1 = y_des, d_2 = z_des.
    E21 = zx * R01 + zy * R11 + zz * R21
    E12 = yy * R12 + yz * R22
    E02 = xx * R02 + xy * R12 + xz * R22
    E20 = zx * R00 + zy * R10 + zz * R20
    E10 = yy * R10 + yz * R20
    E01 = xx * R01 + xy * R11 + xz * R21
    ex, ey, ez = 0.5 * (E21 - E12), 0.5 * (E02 - E20), 0.5 * (E10 - E01)
    aax = -gains[7] * ex - gains[8] * wx
    aay = -gains[7] * ey - gains[8] * wy
    aaz = -gains[7] * ez - gains[8] * wz
    # Torque J·α + ω × (J·ω).
    jx = J[0, 0] * wx + J[0, 1] * wy + J[0, 2] * wz
    jy = J[1, 0] * wx + J[1, 1] * wy + J[1, 2] * wz
    jz = J[2, 0] * wx + J[2, 1] * wy + J[2, 2] * wz
    tx = (J[0, 0] * aax + J[0, 1] * aay + J[0, 2] * aaz) + (wy * jz - wz * jy)
    ty = (J[1, 0] * aax + J[1, 1] * aay + J[1, 2] * aaz) + (wz * jx - wx * jz)
    tz = (J[2, 0] * aax + J[2, 1] * aay + J[2, 2] * aaz) + (wx * jy - wy * jx)
    # Mixer inverse: (F_z, τ) -> rotor thrusts, clamped to the actuators' ranges.
    t0 = U[0, 0] * thrust + U[0, 1] * tx + U[0, 2] * ty + U[0, 3] * tz
    t1 = U[1, 0] * thrust + U[1, 1] * tx + U[1, 2] * ty + U[1, 3] * tz
    t2 = U[2, 0] * thrust + U[2, 1] * tx + U[2, 2] * ty + U[2, 3] * tz
    t3 = U[3, 0] * thrust + U[3, 1] * tx + U[3, 2] * ty + U[3, 3] * tz
    return (
        np.minimum(np.maximum(t0, low[0]), high[0]),
        np.minimum(np.maximum(t1, low[1]), high[1]),
        np.minimum(np.maximum(t2, low[2]), high[2]),
        np.minimum(np.maximum(t3, low[3]), high[3]),
    )
