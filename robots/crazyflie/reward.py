"""The crazyflie's end-of-period tests and environment reward, written once.

:func:`outcome` decides, at the end of one control period, whether the drone landed
(``reached``), failed, and what environment reward the period earns. It is plain arithmetic
on columns, as :mod:`robots.crazyflie.attitude` is: the batch step evaluates it on arrays,
the one-copy step on floats through its numba twin (:func:`robots.crazyflie.fast.outcome`),
so all step paths compute the same numbers bit for bit from one source.

The reward is read from a *rule*, a float vector indexed by the constants below, built by
:meth:`robots.crazyflie.task.Crazyflie.reward_rule` from the task's version
(``crazyflie``: the first reward; ``crazyflie-shaped``: README.md, "Environment reward
versions"):

``r = -distance_cost · |p' - goal| - time_cost + landing_bonus · reached
      - crash_cost · crashed - touchdown_cost · (touched outside the circle)
      + shaping_gain · (Φ(p') - Φ(p))``

with ``Φ(p) = -glide_distance(p)`` a potential (Ng, Harada & Russell 1999, with γ = 1 in the
shaping term), ``p``, ``p'`` the positions before and after the period, and ``crashed`` a
failure other than a touchdown (tipped over, out of the box, a non-finite state).
"""

from __future__ import annotations

import numpy as np

from robots.crazyflie.attitude import Column, _rotation_columns

# Indices of the rule vector: the geometry of success and failure, then the reward.
GOAL_X, GOAL_Y, GOAL_Z, LANDING_RADIUS, COS_MAX_TILT, BOX_HALF_WIDTH, BOX_CEILING = range(7)
DISTANCE_COST, TIME_COST, LANDING_BONUS, CRASH_COST, TOUCHDOWN_COST = range(7, 12)
SHAPING_GAIN, GLIDE_HEIGHT, GLIDE_RADIUS, HEIGHT_WEIGHT, TAKEOFF_WEIGHT = range(12, 17)
RULE_SIZE = 17


def glide_distance(x: Column, y: Column, z: Column, airborne: Column, rule: np.ndarray) -> Column:
    """How far a drone at ``(x, y, z)`` is from landing along the glide path to the goal (m).

    ``d + height_weight · |z - h(d)| + takeoff_weight · (1 - airborne)``: ``d`` the horizontal
    distance to the goal, ``h(d) = glide_height · min(1, d / glide_radius)`` the path's height,
    level at ``glide_height`` beyond ``glide_radius`` and descending in a straight line to the
    goal inside it; ``airborne``: the drone has risen above the take-off height (a touchdown
    counts only then). Zero only on the floor at the goal after a take-off.
    """
    dx, dy = x - rule[GOAL_X], y - rule[GOAL_Y]
    d = np.sqrt(dx * dx + dy * dy)
    path = rule[GLIDE_HEIGHT] * np.minimum(1.0, d / rule[GLIDE_RADIUS])
    grounded = rule[TAKEOFF_WEIGHT] * (1.0 - airborne)
    return d + rule[HEIGHT_WEIGHT] * np.abs(z - rule[GOAL_Z] - path) + grounded


def outcome(
    x: Column, y: Column, z: Column,
    qw: Column, qx: Column, qy: Column, qz: Column,
    touched: Column, airborne: Column, finite: Column,
    x0: Column, y0: Column, z0: Column, airborne0: Column,
    rule: np.ndarray,
) -> tuple[Column, Column, Column]:  # fmt: skip
    """``(reward, failed, reached)`` of one control period.

    Parameters
    ----------
    x, y, z, qw, qx, qy, qz
        The drone's position and attitude quaternion at the end of the period. The batch
        passes ``nan_to_num`` of the position (its distances stay numbers) and marks
        non-finite rows in ``finite``; such a row fails whatever the other tests say.
    touched
        A foot touched the floor during the period after the drone had risen above the
        take-off height.
    airborne, airborne0
        The drone has risen above the take-off height, at the end and at the start of the
        period (read by the shaping term only).
    finite
        The state at the end of the period is finite.
    x0, y0, z0
        The position at the start of the period (read by the shaping term only).
    rule
        The success geometry and reward coefficients (the module's indices).

    Success: a touchdown inside the landing circle, upright, finite. Failure: any other
    touchdown, a tilt beyond the limit, leaving the box, a non-finite state.
    """
    tipped = _rotation_columns(qw, qx, qy, qz)[8] < rule[COS_MAX_TILT]  # R22: body z up
    out = np.logical_or(
        np.maximum(np.abs(x), np.abs(y)) > rule[BOX_HALF_WIDTH], z > rule[BOX_CEILING]
    )
    inside = np.hypot(x, y) <= rule[LANDING_RADIUS]
    reached = np.logical_and(
        np.logical_and(touched, inside), np.logical_and(np.logical_not(tipped), finite)
    )
    not_reached = np.logical_not(reached)
    crashed = np.logical_and(
        not_reached, np.logical_or(np.logical_or(tipped, out), np.logical_not(finite))
    )
    missed = np.logical_and(np.logical_and(not_reached, touched), np.logical_not(crashed))
    failed = np.logical_or(crashed, missed)
    dx, dy, dz = x - rule[GOAL_X], y - rule[GOAL_Y], z - rule[GOAL_Z]
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)  # the order of NumPy's norm over (x, y, z)
    reward = -rule[DISTANCE_COST] * dist + rule[LANDING_BONUS] * reached
    reward = reward - rule[CRASH_COST] * crashed - rule[TOUCHDOWN_COST] * missed
    if rule[TIME_COST] != 0.0:
        reward = reward - rule[TIME_COST]
    if rule[SHAPING_GAIN] != 0.0:  # F = Φ(p') - Φ(p) with Φ = -glide_distance
        before = glide_distance(x0, y0, z0, airborne0, rule)
        after = glide_distance(x, y, z, airborne, rule)
        reward = reward + rule[SHAPING_GAIN] * (before - after)
    return reward, failed, reached
