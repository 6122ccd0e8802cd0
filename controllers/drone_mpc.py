"""Model-predictive landing controller for the Crazyflie, at rotor level (``thrust`` variant).

The specialisation of the generic ``mpc`` (:class:`controllers.mpc.MPC`) for the Crazyflie:
the same QP, :class:`controllers.mpc.CondensedQP`, on a model of its own. Prediction model:
the rigid-body dynamics derived from the Pinocchio model (:mod:`controllers.drone_model`:
the free-flyer error state the generic hinge/slide linearisation does not cover),
linearised about hover and discretised with a zero-order hold at the task's control period.
Every control period a box-constrained QP over a horizon of ``N`` steps is solved with
CasADi's ``conic`` interface: rotor thrusts inside the actuators' ``ctrlrange``, quadratic
cost on the error state and the thrust deviation from hover, and the discrete Riccati (DARE)
cost-to-go as terminal cost (condensed, warm-started; DAQP by default, 0.1–0.3 ms here). The flight
plan is the paper's demonstrator's (take off, fly level to above the landing circle, then
descend, Section 4.4); the set-point moves along it as a carrot limited to a few decimetres
from the drone, so the linear model is never asked to plan a 1 m step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.drone_model import DroneModel, error_state
from controllers.mpc import CondensedQP, RecedingHorizon
from robots import Task
from robots.crazyflie.simulator import POSITION, VELOCITY, X, Y

# Phases of the flight plan.
CLIMB, CRUISE, DESCEND = 0, 1, 2


class DroneMPC(RecedingHorizon):
    """Linear MPC on rotor thrusts with the paper's take-off / level flight / descent plan.

    Parameters
    ----------
    task
        A ``crazyflie-thrust`` task.
    horizon
        Prediction steps ``N`` (20 steps of 20 ms = 0.4 s, plus the terminal cost-to-go).
    solver
        CasADi conic plugin: ``"daqp"`` (dual active set, exact on this box QP; default),
        ``"osqp"`` (ADMM, uses the warm start), or any other plugin CasADi has.
    cruise_height
        Height of the level flight (m).
    descend_radius
        Horizontal distance to the goal (m) below which the descent starts.
    max_step_xy, max_step_z
        Carrot length: the position error the QP sees is clipped to these (m).
    """

    name = "mpc"
    robots = ("crazyflie",)
    variants = ("thrust",)
    description = "linear MPC (CasADi QP) on rotor thrusts, model from Pinocchio"

    def __init__(
        self,
        task: Task,
        horizon: int = 20,
        solver: str = "daqp",
        cruise_height: float = 0.4,
        descend_radius: float = 0.03,
        max_step_xy: float = 0.3,
        max_step_z: float = 0.15,
        descent_target: float = -0.1,
    ) -> None:
        super().__init__(task)
        self.model = DroneModel.from_task(task)
        self.horizon = horizon
        self.solver_name = solver
        self.cruise_height = cruise_height
        self.descend_radius = descend_radius
        self.max_step_xy = max_step_xy
        self.max_step_z = max_step_z
        self.descent_target = descent_target  # below the floor (z = 0): touchdown is certain
        self.goal = np.asarray(getattr(task, "goal", (0.0, 0.0, 0.0)), dtype=np.float64)
        self._build_qp()
        self.reset(np.zeros((0, task.observation_dim)), np.zeros((0, task.state_dim)))

    # -- the QP ----------------------------------------------------------------------------
    def _build_qp(self) -> None:
        m = self.model
        A, B = m.discrete_hover_model()
        nx, nu = B.shape
        # Bryson's rule: Q_ii = 1 / (acceptable error)^2, R = 1 / (acceptable thrust change)^2.
        scale = np.array([0.1, 0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.5, 0.5, 3.0, 3.0, 3.0])
        Q = np.diag(1.0 / scale**2)
        R = np.eye(nu) / (0.5 * (m.thrust_high - m.thrust_low).mean()) ** 2
        self.qp = CondensedQP(
            A,
            B,
            Q,
            R,
            self.horizon,
            m.thrust_low - m.hover_thrust,
            m.thrust_high - m.hover_thrust,
            solver=self.solver_name,
            name="drone_mpc",
        )
        self.nx, self.nu = nx, nu
        self.Q, self.R, self.P = Q, R, self.qp.P

    # -- the policy ------------------------------------------------------------------------
    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        B = len(state)
        self._phase = np.full(B, CLIMB)
        self._start_xy = np.array(state[:, [X, Y]], dtype=np.float64) if B else np.zeros((0, 2))
        self.reset_plans(state, self.model.hover_thrust)

    def reference(self, state: np.ndarray) -> np.ndarray:
        """Carrot set-points ``(B, 3)`` along the flight plan; advances the phases."""
        pos, vel = state[:, POSITION], state[:, VELOCITY]
        d_goal = np.hypot(*(pos[:, :2] - self.goal[:2]).T)
        speed = np.linalg.norm(vel, axis=1)
        at_height = pos[:, 2] >= self.goal[2] + self.cruise_height - 0.05
        self._phase[(self._phase == CLIMB) & at_height] = CRUISE
        over = (self._phase == CRUISE) & (d_goal <= self.descend_radius) & (speed < 0.1)
        self._phase[over] = DESCEND
        target = np.empty_like(pos)
        climb = self._phase == CLIMB
        target[:, :2] = np.where(climb[:, None], self._start_xy, self.goal[:2])
        target[:, 2] = np.where(
            self._phase == DESCEND,
            self.goal[2] + self.descent_target,
            self.goal[2] + self.cruise_height,
        )
        # Carrot: the error the linear model sees is bounded, horizontally by its norm.
        err = target - pos
        norm_xy = np.linalg.norm(err[:, :2], axis=1, keepdims=True)
        err[:, :2] *= np.minimum(1.0, self.max_step_xy / np.maximum(norm_xy, 1e-12))
        err[:, 2] = np.clip(err[:, 2], -self.max_step_z, self.max_step_z)
        return pos + err

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        if len(state) != len(self._phase):
            self.reset(observation, state)
        ref = self.reference(state)
        x = error_state(state, ref)
        m = self.model
        thrust = self.receding_inputs(state, x, m.hover_thrust)
        thrust = np.clip(thrust, m.thrust_low, m.thrust_high)
        self.remember(state, thrust)
        return (thrust - m.thrust_low) / (m.thrust_high - m.thrust_low)

    def params(self) -> dict[str, Any]:
        return {
            "horizon": self.horizon,
            "solver": self.solver_name,
            "cruise_height": self.cruise_height,
            "descend_radius": self.descend_radius,
            "max_step_xy": self.max_step_xy,
            "max_step_z": self.max_step_z,
            "descent_target": self.descent_target,
            "control_period": self.model.dt,
        }
