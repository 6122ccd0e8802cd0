"""Model-predictive landing controller for the Crazyflie, at rotor level (``thrust`` variant).

Prediction model: the rigid-body dynamics derived from the Pinocchio model
(:mod:`controllers.drone_model`), linearised about hover and discretised with a zero-order
hold at the task's control period. Every control period a box-constrained QP over a horizon
of ``N`` steps is solved with CasADi's ``conic`` interface: rotor thrusts inside the
actuators' ``ctrlrange``, quadratic cost on the error state and the thrust deviation from
hover, and the discrete Riccati (DARE) cost-to-go as terminal cost, so that the MPC equals
the infinite-horizon LQR whenever no bound is active (Rawlings, Mayne & Diehl 2017, ch. 2).

The QP is condensed (the states eliminated, ``x_k = Φ_k x_0 + Γ_k U``): its Hessian is
constant and converted to a CasADi matrix once; each period only the linear term
``g = F x_0`` changes. Every solve is given a warm start, the previous plan shifted by one step
and its bound multipliers; OSQP (``solver="osqp"``) uses it, while CasADi 3.8's DAQP interface
(the default: exact dual active-set, 0.1–0.3 ms here) starts from scratch regardless. The flight
plan is the paper's demonstrator's (take off, fly level to above the landing circle, then
descend, Section 4.4); the set-point moves along it as a carrot limited to a few decimetres
from the drone, so the linear model is never asked to plan a 1 m step.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from controllers.base import Demonstrator
from controllers.drone_model import DroneModel, error_state
from robots import Task

# Phases of the flight plan.
CLIMB, CRUISE, DESCEND = 0, 1, 2


class DroneMPC(Demonstrator):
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
        self.failures = 0  # QP solves that failed and fell back (over this object's life)
        self.solves = 0
        self.solve_times: list[float] = []  # wall time of every solve (s), for benchmarks
        self.reset(np.zeros((0, 6)), np.zeros((0, 13)))

    # -- the QP ----------------------------------------------------------------------------
    def _build_qp(self) -> None:
        m, N = self.model, self.horizon
        A, B = m.discrete_hover_model()
        nx, nu = B.shape
        # Bryson's rule: Q_ii = 1 / (acceptable error)^2, R = 1 / (acceptable thrust change)^2.
        scale = np.array([0.1, 0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.5, 0.5, 3.0, 3.0, 3.0])
        Q = np.diag(1.0 / scale**2)
        R = np.eye(nu) / (0.5 * (m.thrust_high - m.thrust_low).mean()) ** 2
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
        # Condensed prediction: X = Φ x0 + Γ U with X = (x_1..x_N), U = (u_0..u_{N-1}).
        Phi = np.zeros((N * nx, nx))
        Gamma = np.zeros((N * nx, N * nu))
        powers = [np.eye(nx)]
        for _ in range(N):
            powers.append(A @ powers[-1])
        for k in range(N):
            Phi[k * nx : (k + 1) * nx] = powers[k + 1]
            for j in range(k + 1):
                Gamma[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = powers[k - j] @ B
        Qbar = scipy.linalg.block_diag(*([Q] * (N - 1) + [P]))
        H = Gamma.T @ Qbar @ Gamma + np.kron(np.eye(N), R)
        H = 0.5 * (H + H.T)
        self._F = Gamma.T @ Qbar @ Phi  # g = F x0
        self._H = ca.DM(H)  # dense by nature (condensed); converted once, not every solve
        self._lbx = np.tile(m.thrust_low - m.hover_thrust, N)
        self._ubx = np.tile(m.thrust_high - m.hover_thrust, N)
        self._a = ca.DM(0, N * nu)
        self._empty = ca.DM(0, 1)
        opts: dict[str, Any] = {"error_on_fail": False}
        if self.solver_name == "osqp":
            opts.update(
                warm_start_primal=True,
                warm_start_dual=True,
                osqp={"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True},
            )
        elif self.solver_name == "qpoases":
            opts["printLevel"] = "none"
        self._qp = ca.conic(
            "drone_mpc", self.solver_name, {"h": self._H.sparsity(), "a": self._a.sparsity()}, opts
        )
        self.nx, self.nu = nx, nu
        self.Q, self.R, self.P = Q, R, P

    def solve(self, x0: np.ndarray, row: int = 0) -> np.ndarray:
        """Thrust deviations ``(N, nu)`` from hover for error state ``x0``; never raises.

        Warm start: the previous plan of the same episode shifted by one step (and its
        bound multipliers). A failed solve (solver status, non-finite output or an exception)
        is counted in :attr:`failures` and replaced by the shifted previous plan, or hover.
        """
        import time

        N, nu = self.horizon, self.nu
        args: dict[str, Any] = {
            "h": self._H,
            "g": self._F @ x0,
            "a": self._a,
            "lba": self._empty,
            "uba": self._empty,
            "lbx": self._lbx,
            "ubx": self._ubx,
        }
        shifted = np.vstack([self._plan[row, 1:], np.zeros((1, nu))])
        if self._have_plan[row]:
            args["x0"] = shifted.ravel()
            lam = np.vstack([self._lam[row, 1:], np.zeros((1, nu))])
            args["lam_x0"] = lam.ravel()
        start = time.perf_counter()
        try:
            sol = self._qp(**args)
            ok = bool(self._qp.stats()["success"])
            plan = np.array(sol["x"]).reshape(N, nu)
            lam_x = np.array(sol["lam_x"]).reshape(N, nu)
            ok = ok and bool(np.all(np.isfinite(plan)))
        except Exception:  # a solver crash must never end an evaluation
            ok = False
        self.solve_times.append(time.perf_counter() - start)
        self.solves += 1
        if not ok:
            self.failures += 1
            plan = shifted if self._have_plan[row] else np.zeros((N, nu))
            lam_x = np.zeros((N, nu))
        self._plan[row], self._lam[row], self._have_plan[row] = plan, lam_x, True
        return plan

    # -- the policy ------------------------------------------------------------------------
    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        B = len(state)
        self._phase = np.full(B, CLIMB)
        self._start_xy = np.array(state[:, :2], dtype=np.float64) if B else np.zeros((0, 2))
        self._plan = np.zeros((B, self.horizon, self.model.actuation.shape[1]))
        self._lam = np.zeros_like(self._plan)
        self._have_plan = np.zeros(B, dtype=bool)
        self._last_state = np.full((B, 13), np.nan)  # NaN never equals: the first call solves
        self._last_thrust = np.tile(self.model.hover_thrust, (B, 1))

    def reference(self, state: np.ndarray) -> np.ndarray:
        """Carrot set-points ``(B, 3)`` along the flight plan; advances the phases."""
        pos, vel = state[:, :3], state[:, 7:10]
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
        # Rows whose state has not changed (episodes that ended and are held by the
        # evaluation loop) keep their last command instead of costing a solve.
        unchanged = np.all(state == self._last_state, axis=1)
        thrust = self._last_thrust.copy()
        for i in np.flatnonzero(~unchanged):
            thrust[i] = m.hover_thrust + self.solve(x[i], i)[0]
        thrust = np.clip(thrust, m.thrust_low, m.thrust_high)
        self._last_state, self._last_thrust = np.array(state, dtype=np.float64), thrust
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
