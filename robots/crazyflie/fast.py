"""The crazyflie's control period compiled, for one copy and for a batch (throughput).

A velocity action is tracked by an inner loop that runs at the physics rate (10 substeps of
2 ms per 20 ms control period, :meth:`robots.crazyflie.task.Crazyflie.step`). In NumPy,
the loop costs ~150 small array operations per substep, ~300 µs, against ~2 µs for the
substep's ``mj_step``: one training step took 15x its physics. Here the whole control
period runs as one compiled call: numba compiles the *same* Python function the batch
evaluates on arrays (:func:`robots.crazyflie.attitude.attitude_thrusts`), now on floats, and
calls MuJoCo's C ``mj_step`` directly between substeps. Same expressions in the same order,
IEEE arithmetic without fast-math contraction: the thrusts are the NumPy path's bit for bit
(``tests/robots/test_crazyflie_fast.py``), and so is the run (``tests/test_fingerprint.py``).

Landing needs the floor contacts after each substep once the drone is airborne. Reading
them is left to Python (:meth:`CrazyflieSimulator.on_floor`), but only where a contact is
possible: the kernel returns early after a substep where some geom of the airborne drone
that can collide with the floor might be within the floor's contact margin at the drone's
current position and attitude (:func:`contact_bounds`, :func:`may_touch`). In flight, and
hovering level just above the floor, one call does the ten substeps.

A batch (:func:`batch_kernel`) does the same for ``B`` drones: at each substep the loop over
copies computes each drone's thrusts and the wrench :meth:`CrazyflieSimulator.apply_thrust`
applies as a body force, then one ``mj_step`` advances every copy. It returns early after a
substep where some airborne drone :func:`may_touch` the floor, for Python to read the
batch's floor contacts. The wrench is ``apply_thrust``'s arithmetic in its order: ``thrust @
wrench.T`` is OpenBLAS's dgemm, which on this FMA CPU sums the rotors in order with fused
multiply-adds (:func:`fma`), and ``einsum("bij,bj->bi")`` is NumPy's pairwise
``(R_i0 v_0 + R_i2 v_2) + R_i1 v_1`` added to a zeroed output; the batch's states are the
NumPy loop's bit for bit (``tests/robots/test_crazyflie_fast.py``).
"""

from __future__ import annotations

import types
from collections.abc import Callable
from functools import cache

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba.extending import intrinsic

from robots.crazyflie import attitude as _attitude
from robots.crazyflie import reward as _reward
from robots.mujoco_task import c_mj_step


def _compiled(fn: Callable, **jitted: Callable) -> Callable:
    """``numba.njit`` of ``fn`` with the named globals replaced by compiled versions.

    The batch code calls plain Python helpers; here those names resolve to their compiled
    twins, so the source of the arithmetic stays one.
    """
    scope = {**fn.__globals__, **jitted}
    twin = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__)
    return numba.njit(cache=False)(twin)


@cache
def _inner_loop() -> tuple[Callable, Callable]:
    """:func:`robots.crazyflie.attitude._rotation_columns` and ``attitude_thrusts``,
    compiled once for every kernel here."""
    rotation = numba.njit(cache=False)(_attitude._rotation_columns)
    return rotation, _compiled(_attitude.attitude_thrusts, _rotation_columns=rotation)


@cache
def kernel() -> Callable:
    """The compiled control period (built and compiled once per process, ~1 s)."""
    _, attitude = _inner_loop()
    mj_step = c_mj_step()

    @numba.njit(cache=False)
    def period(
        model: int,
        data: int,
        qpos: np.ndarray,
        qvel: np.ndarray,
        ctrl: np.ndarray,
        v_ref: np.ndarray,
        tracking: bool,
        gains: np.ndarray,
        J: np.ndarray,
        U: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        start: int,
        substeps: int,
        takeoff: float,
        feet: np.ndarray,
        airborne: bool,
    ) -> tuple[int, bool]:
        for k in range(start, substeps):
            if tracking:  # the inner loop at the physics rate, as Crazyflie.step
                t0, t1, t2, t3 = attitude(
                    v_ref[0], v_ref[1], v_ref[2],
                    qpos[3], qpos[4], qpos[5], qpos[6],
                    qvel[0], qvel[1], qvel[2], qvel[3], qvel[4], qvel[5],
                    gains, J, U, low, high,
                )  # fmt: skip
                ctrl[0], ctrl[1], ctrl[2], ctrl[3] = t0, t1, t2, t3
            mj_step(model, data)
            z = qpos[2] - 0.0  # as the batch's z - offset (0 for the one copy)
            if z > takeoff:
                airborne = True
            if airborne and may_touch(z, qpos[3], qpos[4], qpos[5], qpos[6], feet):
                return k, airborne  # the caller reads the contacts of substep k
        return substeps, airborne

    return period


@intrinsic
def fma(typingctx: object, a: object, b: object, c: object) -> tuple:
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``), for compiled code only: the
    operation OpenBLAS's dgemm kernels accumulate with on a CPU with FMA."""
    sig = numba.types.float64(numba.types.float64, numba.types.float64, numba.types.float64)

    def codegen(context: object, builder: ir.IRBuilder, signature: object, args: list) -> object:
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@cache
def batch_kernel() -> Callable:
    """The compiled control period of a batch of drones driven by body forces (B ≥ 2)."""
    rotation, attitude = _inner_loop()
    mj_step = c_mj_step()

    @numba.njit(cache=False)
    def body_force(xfrc, body, t0, t1, t2, t3, qw, qx, qy, qz, wrench, com, low, high):
        # CrazyflieSimulator.apply_thrust for one copy, its operations in its order.
        c0 = np.minimum(np.maximum(t0, low[0]), high[0])  # np.clip
        c1 = np.minimum(np.maximum(t1, low[1]), high[1])
        c2 = np.minimum(np.maximum(t2, low[2]), high[2])
        c3 = np.minimum(np.maximum(t3, low[3]), high[3])
        w = np.empty(6)  # thrust @ wrench.T (dgemm: fused multiply-adds in rotor order)
        for r in range(6):
            w[r] = fma(c3, wrench[r, 3], fma(c2, wrench[r, 2], fma(c1, wrench[r, 1],
                       fma(c0, wrench[r, 0], 0.0))))  # fmt: skip
        R = rotation(qw, qx, qy, qz)  # quat_to_rot, row-major
        # body torque about the centre of mass: w[3:] - np.cross(com, w[:3])
        m0 = w[3] - (com[1] * w[2] - com[2] * w[1])
        m1 = w[4] - (com[2] * w[0] - com[0] * w[2])
        m2 = w[5] - (com[0] * w[1] - com[1] * w[0])
        for i in range(3):  # einsum("bij,bj->bi", R, ·) into a zeroed output
            a, b, c = R[3 * i], R[3 * i + 1], R[3 * i + 2]
            xfrc[body, i] = 0.0 + ((a * w[0] + c * w[2]) + b * w[1])
            xfrc[body, 3 + i] = 0.0 + ((a * m0 + c * m2) + b * m1)

    @numba.njit(cache=False)
    def period(
        model: int,
        data: int,
        qpos: np.ndarray,
        qvel: np.ndarray,
        xfrc: np.ndarray,
        bodies: np.ndarray,
        offset: np.ndarray,
        airborne: np.ndarray,
        v_ref: np.ndarray,
        thrust: np.ndarray,
        tracking: bool,
        gains: np.ndarray,
        J: np.ndarray,
        U: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        wrench: np.ndarray,
        com: np.ndarray,
        start: int,
        substeps: int,
        takeoff: float,
        feet: np.ndarray,
    ) -> int:
        B = qpos.shape[0]
        for k in range(start, substeps):
            for b in range(B):
                if tracking:  # the inner loop at the physics rate, as Crazyflie.step
                    t0, t1, t2, t3 = attitude(
                        v_ref[b, 0], v_ref[b, 1], v_ref[b, 2],
                        qpos[b, 3], qpos[b, 4], qpos[b, 5], qpos[b, 6],
                        qvel[b, 0], qvel[b, 1], qvel[b, 2], qvel[b, 3], qvel[b, 4], qvel[b, 5],
                        gains, J, U, low, high,
                    )  # fmt: skip
                else:
                    t0, t1, t2, t3 = thrust[b, 0], thrust[b, 1], thrust[b, 2], thrust[b, 3]
                body_force(
                    xfrc, bodies[b], t0, t1, t2, t3,
                    qpos[b, 3], qpos[b, 4], qpos[b, 5], qpos[b, 6], wrench, com, low, high,
                )  # fmt: skip
            mj_step(model, data)
            low_flight = False
            for b in range(B):
                z = qpos[b, 2] - offset[b, 2]  # as the batch's z - offset
                if z > takeoff:
                    airborne[b] = True
                if airborne[b] and may_touch(
                    z, qpos[b, 3], qpos[b, 4], qpos[b, 5], qpos[b, 6], feet
                ):
                    low_flight = True
            if low_flight:
                return k  # the caller reads the contacts of substep k
        return substeps

    return period


@cache
def outcome() -> Callable:
    """:func:`robots.crazyflie.reward.outcome` compiled for floats: the one copy's success,
    failure and environment reward from the same source as the batch's."""
    rotation, _ = _inner_loop()
    glide = numba.njit(cache=False)(_reward.glide_distance)
    return _compiled(_reward.outcome, _rotation_columns=rotation, glide_distance=glide)


def contact_bounds(model: mujoco.MjModel, body: int, floor: int) -> np.ndarray:
    """Where the geoms of ``body`` that can collide with geom ``floor`` could touch it.

    Row ``(p_x, p_y, p_z, h)`` per such geom: ``p`` its position in the body frame, ``h`` the
    body-origin height below which the geom could come within the contact margin. Every
    point of a geom lies within ``geom_rbound`` of its centre ``z + (R p)_z``; MuJoCo reports
    a contact when two geoms come closer than their margin; so at ``z + (R p)_z ≥ h`` (a
    millimetre of slack included) no contact with the floor exists (:func:`may_touch`).
    Geoms the contype/conaffinity filter keeps from the floor never touch it (all geoms
    count if the model declares explicit contact pairs). A floor that is not a horizontal
    plane gives one row that always may touch: every airborne substep is then checked in
    Python (correct, only slower).
    """
    level = np.allclose(model.geom_quat[floor], [1.0, 0.0, 0.0, 0.0])
    if model.geom_type[floor] != mujoco.mjtGeom.mjGEOM_PLANE or not level:
        return np.array([[0.0, 0.0, 0.0, np.inf]])
    geoms = np.flatnonzero(model.geom_bodyid == body)
    if model.npair == 0:
        filtered = (model.geom_contype[geoms] & model.geom_conaffinity[floor]) | (
            model.geom_conaffinity[geoms] & model.geom_contype[floor]
        )
        geoms = geoms[filtered != 0]
    floor_z = model.geom_pos[floor, 2]  # a plane's height in the world frame
    margin = model.geom_margin[geoms] + model.geom_margin[floor]
    h = floor_z + model.geom_rbound[geoms] + margin + 1e-3
    return np.column_stack([model.geom_pos[geoms], h])


@numba.njit(cache=False)
def may_touch(z: float, qw: float, qx: float, qy: float, qz: float, feet: np.ndarray) -> bool:
    """Whether some geom of :func:`contact_bounds` could touch the floor with the body origin
    at height ``z`` and attitude ``q`` (normalised here; a bound, so rounding is immaterial
    beside the bound's millimetre of slack)."""
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, zq = qw / n, qx / n, qy / n, qz / n
    r0, r1, r2 = 2 * (x * zq - w * y), 2 * (y * zq + w * x), 1 - 2 * (x * x + y * y)
    for g in range(feet.shape[0]):
        if not z + r0 * feet[g, 0] + r1 * feet[g, 1] + r2 * feet[g, 2] >= feet[g, 3]:
            return True  # (NaN may touch)
    return False
