"""The paper's drone demonstrator: a staged PI controller on the position error.

Section 4.4 of the paper: "the PI controller will first navigate the drone parallel to the
ground when the drone takes off. The movement in z axis is only activated when the drone is
above the acceptable landing area", the circle of 0.25 m radius around the origin. The paper
gives no gains; those below are stated choices. The controller uses only the observation
(position and velocity), as the paper's flight tests did with motion capture.

Discrete variant: the PI output is a desired velocity; the action is the one of the seven
(stay, ±x, ±y, ±z) whose direction best matches it, or *stay* inside a dead band. Continuous
variant: the PI output itself, clipped to the action bounds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.base import Demonstrator
from robots import Task

CLIMB, CRUISE, DESCEND = 0, 1, 2


class DronePI(Demonstrator):
    """Take off, fly level to above the landing circle, then descend; PI on position error.

    Parameters
    ----------
    task
        A ``crazyflie`` task (``discrete`` or ``continuous`` variant).
    kp, ki
        Proportional (1/s) and integral (1/s²) gains of the horizontal position loop.
    cruise_height
        Height of the level flight (m).
    descend_radius
        Horizontal distance to the goal (m) inside which the descent is allowed; inside the
        0.25 m landing circle to leave room for the drift while descending.
    deadband
        Discrete variant: the PI velocity (m/s) below which the drone is told to stay.
    integral_limit
        Anti-windup bound on each component of the integrated error (m·s).
    """

    name = "pi"
    robots = ("crazyflie",)
    variants = ("discrete", "continuous")
    description = "the paper's staged PI demonstrator (take off, level flight, descent)"

    def __init__(
        self,
        task: Task,
        kp: float = 1.0,
        ki: float = 0.1,
        cruise_height: float = 0.4,
        descend_radius: float = 0.15,
        deadband: float = 0.1,
        integral_limit: float = 0.5,
    ) -> None:
        super().__init__(task)
        self.kp, self.ki = kp, ki
        self.cruise_height = cruise_height
        self.descend_radius = descend_radius
        self.deadband = deadband
        self.integral_limit = integral_limit
        self.dt = float(task.control_period)
        self.goal = np.asarray(getattr(task, "goal", (0.0, 0.0, 0.0)), dtype=np.float64)
        self.speed = float(getattr(task, "speed", 0.3))  # discrete actions' speed
        self.reset(np.zeros((0, 6)), np.zeros((0, task.state_dim)))

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        B = len(observation)
        self._phase = np.full(B, CLIMB)
        self._integral = np.zeros((B, 2))

    def velocity_command(self, observation: np.ndarray) -> np.ndarray:
        """Desired world velocity ``(B, 3)`` of the staged PI; advances the phases."""
        pos = observation[:, :3]
        err_xy = self.goal[:2] - pos[:, :2]
        dist = np.linalg.norm(err_xy, axis=1)
        height = pos[:, 2] - self.goal[2]
        self._phase[(self._phase == CLIMB) & (height >= self.cruise_height - 0.05)] = CRUISE
        self._phase[(self._phase == CRUISE) & (dist <= self.descend_radius)] = DESCEND
        flying = self._phase != CLIMB  # no horizontal motion, and no integration, on take-off
        self._integral[flying] += err_xy[flying] * self.dt
        np.clip(self._integral, -self.integral_limit, self.integral_limit, out=self._integral)
        cmd = np.zeros((len(pos), 3))
        cmd[flying, :2] = self.kp * err_xy[flying] + self.ki * self._integral[flying]
        cmd[:, 2] = np.where(
            self._phase == CLIMB,
            self.speed,
            np.where(self._phase == DESCEND, -self.speed, self.kp * (self.cruise_height - height)),
        )
        return cmd

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        if len(observation) != len(self._phase):
            self.reset(observation, state)
        cmd = self.velocity_command(np.asarray(observation, dtype=np.float64))
        spec = self.task.action_spec
        if not spec.discrete:
            return np.clip(cmd, spec.low, spec.high)
        # Discrete: climb and descent first in their phases (the paper's staging), otherwise
        # the horizontal axis with the larger command, if it leaves the dead band.
        B = len(cmd)
        action = np.zeros(B, dtype=np.int64)
        axis = np.argmax(np.abs(cmd[:, :2]), axis=1)  # 0: x, 1: y
        value = cmd[np.arange(B), axis]
        horizontal = np.abs(value) > self.deadband
        action[horizontal] = 1 + 2 * axis[horizontal] + (value[horizontal] < 0)
        vertical = self._phase != CRUISE
        # While descending, correct a horizontal drift that would leave the landing circle.
        drift = (self._phase == DESCEND) & horizontal
        drift &= np.linalg.norm(observation[:, :2] - self.goal[:2], axis=1) > self.descend_radius
        vertical &= ~drift
        action[vertical] = np.where(cmd[vertical, 2] > 0, 5, 6)
        # Level flight: hold the cruise height if it has drifted out of a band.
        low = (self._phase == CRUISE) & (cmd[:, 2] > self.deadband) & ~horizontal
        action[low] = 5
        high = (self._phase == CRUISE) & (cmd[:, 2] < -self.deadband) & ~horizontal
        action[high] = 6
        return action

    def params(self) -> dict[str, Any]:
        return {
            "kp": self.kp,
            "ki": self.ki,
            "cruise_height": self.cruise_height,
            "descend_radius": self.descend_radius,
            "deadband": self.deadband,
            "integral_limit": self.integral_limit,
        }
