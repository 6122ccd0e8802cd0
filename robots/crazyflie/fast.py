"""The crazyflie's one-copy control period, compiled (for training throughput).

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
possible: the kernel returns early after a substep where the airborne drone's body origin
is below :func:`contact_height`, the lowest height at which no geom of the drone can reach
the floor's contact margin. In flight, one call does the ten substeps.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from functools import cache

import mujoco
import numba
import numpy as np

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
def kernel() -> Callable:
    """The compiled control period (built and compiled once per process, ~1 s)."""
    rotation = numba.njit(cache=False)(_attitude._rotation_columns)
    attitude = _compiled(_attitude.attitude_thrusts, _rotation_columns=rotation)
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
        contact_z: float,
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
            if airborne and z < contact_z:
                return k, airborne  # the caller reads the contacts of substep k
        return substeps, airborne

    return period


@cache
def outcome() -> Callable:
    """:func:`robots.crazyflie.reward.outcome` compiled for floats: the one copy's success,
    failure and environment reward from the same source as the batch's."""
    rotation = numba.njit(cache=False)(_attitude._rotation_columns)
    glide = numba.njit(cache=False)(_reward.glide_distance)
    return _compiled(_reward.outcome, _rotation_columns=rotation, glide_distance=glide)


def contact_height(model: mujoco.MjModel, body: int, floor: int) -> float:
    """Body-origin height below which some geom of ``body`` could touch geom ``floor``.

    Every point of geom ``g`` lies within ``|geom_pos_g| + geom_rbound_g`` of the body
    origin, whatever the attitude; MuJoCo reports a contact when two geoms come closer than
    their margin. Above the returned height (plus a millimetre of slack) no contact exists.
    A floor that is not a horizontal plane gives ``inf``: every airborne substep is then
    checked in Python (correct, only slower).
    """
    level = np.allclose(model.geom_quat[floor], [1.0, 0.0, 0.0, 0.0])
    if model.geom_type[floor] != mujoco.mjtGeom.mjGEOM_PLANE or not level:
        return float("inf")
    geoms = np.flatnonzero(model.geom_bodyid == body)
    reach = np.linalg.norm(model.geom_pos[geoms], axis=1) + model.geom_rbound[geoms]
    margin = model.geom_margin[geoms].max() + model.geom_margin[floor]
    floor_z = model.geom_pos[floor, 2]  # a plane's height in the world frame
    return float(floor_z + reach.max() + margin + 1e-3)
