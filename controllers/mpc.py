"""Linear model-predictive control: the QP every MPC here solves, and the generic ``mpc``.

:class:`CondensedQP` is the box-constrained linear MPC problem over a horizon of ``N`` steps,
solved with CasADi's ``conic`` interface: quadratic cost on the error state and the input
deviation, inputs inside a box, and the discrete Riccati (DARE) cost-to-go as terminal cost,
so that the MPC equals the infinite-horizon LQR whenever no bound is active (Rawlings, Mayne
& Diehl 2017, ch. 2). The QP is condensed (the states eliminated, ``x_k = Φ_k x_0 + Γ_k U``):
its Hessian is constant and converted to a CasADi matrix once; each solve only the linear
term ``g = F x_0`` changes. Every solve is given a warm start, the previous plan shifted by
one step and its bound multipliers; OSQP (``solver="osqp"``) uses it, while CasADi 3.8's DAQP
interface (the default: exact dual active-set) starts from scratch regardless.

:class:`MPC` (``mpc``) is that QP on the linear model of any MuJoCo robot with continuous
actions (:func:`controllers.linear.linearize`: the Pinocchio model about the task's operating
point, box constraints from the action bounds and the actuators' ``ctrlrange``), regulating to
the operating point. A robot with a model of its own takes over through
:attr:`MPC.specialisations`: the Crazyflie's landing MPC (:mod:`controllers.drone_mpc`),
which solves the same :class:`CondensedQP` on its free-flyer error model along a flight plan.
"""

from __future__ import annotations

import time
import warnings
from typing import Any, ClassVar

import casadi as ca
import numpy as np
import scipy.linalg

from controllers.base import Demonstrator
from controllers.linear import linearize, regulator_weights
from robots import RobotError, Task

MAX_HORIZON = 1000  # MPC prediction steps: the condensed QP is (N nu)^2; the default is 20


class SolveLog:
    """Solve counts and times of a CasADi ``conic`` QP, shared by every QP controller here.

    :meth:`timed_solve` calls the solver and never raises: a failed solve (the solver's
    status, a non-finite solution or an exception) is counted in :attr:`failures` and
    returns None. :attr:`solve_times` holds the wall time of every solve (s), for
    ``benchmarks.mpc_timing``.
    """

    def reset_solve_log(self) -> None:
        self.solves = 0
        self.failures = 0
        self.solve_times: list[float] = []

    def timed_solve(
        self, solver: Any, outputs: tuple[str, ...] = ("x",), **args: Any
    ) -> dict[str, np.ndarray] | None:
        """``solver(**args)``'s ``outputs`` as flat arrays, or None where the solve failed
        (only ``x`` is checked for finiteness)."""
        start = time.perf_counter()
        try:
            sol = solver(**args)
            ok = bool(solver.stats()["success"])
            out = {k: np.array(sol[k]).ravel() for k in outputs}
            ok = ok and bool(np.all(np.isfinite(out["x"])))
        except Exception:  # a solver crash must never end an evaluation
            ok = False
        self.solve_times.append(time.perf_counter() - start)
        self.solves += 1
        if not ok:
            self.failures += 1
            return None
        return out


class CondensedQP(SolveLog):
    """The condensed box-constrained MPC QP of a discrete linear model, one plan per row.

    Parameters
    ----------
    A, B
        Discrete-time model ``x⁺ = A x + B u`` (error state, input deviation).
    Q, R
        Stage weights on the error state and the input deviation.
    horizon
        Prediction steps ``N``; the terminal cost is the DARE cost-to-go ``P``.
    u_low, u_high
        Bounds of the input deviation, shape ``(nu,)`` (``±inf`` for none).
    solver
        CasADi conic plugin: ``"daqp"`` (default), ``"osqp"``, ``"qpoases"``, ...
    name
        Name of the CasADi function.

    Attributes
    ----------
    failures, solves
        Solves that failed (and fell back) and solves in all, over this object's life.
    solve_times
        Wall time of every solve (s), for benchmarks.
    """

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        horizon: int,
        u_low: np.ndarray,
        u_high: np.ndarray,
        solver: str = "daqp",
        name: str = "mpc",
    ) -> None:
        if not 1 <= horizon <= MAX_HORIZON:
            raise RobotError(f"mpc: the horizon must be in [1, {MAX_HORIZON}] steps, got {horizon}")
        N = self.horizon = int(horizon)
        nx, nu = B.shape
        self.nx, self.nu = nx, nu
        self.solver_name = solver
        try:
            # Weights near the float range (q = 1e308) overflow inside the solver: its
            # NumPy warnings would precede the one-line error, which says it all.
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                P = scipy.linalg.solve_discrete_are(A, B, Q, R)
            if not np.all(np.isfinite(P)):
                raise ValueError("the cost-to-go is not finite")
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise RobotError(f"{name}: the Riccati equation has no solution: {exc}") from None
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
        self._lbx = np.tile(np.asarray(u_low, dtype=np.float64), N)
        self._ubx = np.tile(np.asarray(u_high, dtype=np.float64), N)
        self._a = ca.DM(0, N * nu)
        self._empty = ca.DM(0, 1)
        opts: dict[str, Any] = {"error_on_fail": False}
        if solver == "osqp":
            opts.update(
                warm_start_primal=True,
                warm_start_dual=True,
                osqp={"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True},
            )
        elif solver == "qpoases":
            opts["printLevel"] = "none"
        try:
            self._solver = ca.conic(
                name, solver, {"h": self._H.sparsity(), "a": self._a.sparsity()}, opts
            )
        except RuntimeError as exc:
            raise RobotError(f"mpc: CasADi has no QP solver {solver!r}: {exc}") from None
        self.Q, self.R, self.P = Q, R, P
        self.reset_solve_log()
        self.reset(0)

    def reset(self, batch_size: int) -> None:
        """Forget every row's plan (start of a batch of ``batch_size`` episodes)."""
        self._plan = np.zeros((batch_size, self.horizon, self.nu))
        self._lam = np.zeros_like(self._plan)
        self._have_plan = np.zeros(batch_size, dtype=bool)

    def solve(self, x0: np.ndarray, row: int = 0) -> np.ndarray:
        """Input deviations ``(N, nu)`` for error state ``x0`` of episode ``row``; never raises.

        Warm start: the previous plan of the same row shifted by one step (and its bound
        multipliers). A failed solve (solver status, non-finite output or an exception) is
        counted in :attr:`failures` and replaced by the shifted previous plan, or zeros.
        """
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
        sol = self.timed_solve(self._solver, ("x", "lam_x"), **args)
        if sol is None:
            plan = shifted if self._have_plan[row] else np.zeros((N, nu))
            lam_x = np.zeros((N, nu))
        else:
            plan, lam_x = sol["x"].reshape(N, nu), sol["lam_x"].reshape(N, nu)
        self._plan[row], self._lam[row], self._have_plan[row] = plan, lam_x, True
        return plan


class RecedingHorizon(Demonstrator):
    """A demonstrator that solves its :class:`CondensedQP` (``self.qp``) for every episode
    whose state changed and applies the plan's first input: what ``mpc`` and the drone's
    landing MPC share.

    Rows whose state has not changed (episodes that ended and are held by the evaluation
    loop) keep their last command instead of costing a solve.
    """

    qp: CondensedQP

    def reset_plans(self, state: np.ndarray, hold: np.ndarray) -> None:
        """Forget every plan; until its first solve a row commands ``hold``."""
        B = len(state)
        self.qp.reset(B)
        self._last_state = np.full((B, self.task.state_dim), np.nan)  # NaN: the first call solves
        self._last_input = np.tile(hold, (B, 1))

    def receding_inputs(self, state: np.ndarray, x: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """``u0`` plus the first planned input of error state ``x`` for every row whose
        state changed, the last command (:meth:`remember`) for the others; ``(B, nu)``."""
        unchanged = np.all(state == self._last_state, axis=1)
        u = self._last_input.copy()
        for i in np.flatnonzero(~unchanged):
            u[i] = u0 + self.qp.solve(x[i], i)[0]
        return u

    def remember(self, state: np.ndarray, u: np.ndarray) -> None:
        """The command ``u`` given for ``state``: kept while a row's state stays the same."""
        self._last_state, self._last_input = np.array(state, dtype=np.float64), u

    @property
    def failures(self) -> int:
        """QP solves that failed and fell back (over this object's life)."""
        return self.qp.failures

    @property
    def solves(self) -> int:
        return self.qp.solves

    @property
    def solve_times(self) -> list[float]:
        """Wall time of every solve (s), for benchmarks."""
        return self.qp.solve_times


class MPC(RecedingHorizon):
    """Linear MPC for any MuJoCo robot with continuous actions, from its task spec alone.

    The linear model, operating point, holding command, input bounds and Bryson weights are
    those of ``lqr`` (:func:`controllers.linear.linearize`); the controller solves a
    :class:`CondensedQP` every control period for every episode whose state changed, and
    applies the first input of the plan. With no bound active it equals ``lqr``.

    Parameters
    ----------
    task
        Any continuous-action task :func:`~controllers.linear.linearize` accepts (the
        Crazyflie gets its landing MPC instead, :attr:`specialisations`).
    horizon
        Prediction steps ``N``.
    solver
        CasADi conic plugin (see :class:`CondensedQP`).
    q_weights, r
        Diagonals of ``Q`` and ``R``; default Bryson's rule (as ``lqr``).
    """

    name = "mpc"
    robots = None  # generic
    description = "linear MPC (CasADi QP) on the Pinocchio model, actuator box constraints"
    specialisations: ClassVar[dict[str, str]] = {"crazyflie": "controllers.drone_mpc:DroneMPC"}

    def __init__(
        self,
        task: Task,
        horizon: int = 20,
        solver: str = "daqp",
        q_weights: tuple[float, ...] | None = None,
        r: float | tuple[float, ...] | None = None,
    ) -> None:
        super().__init__(task)
        if task.action_spec.discrete:
            raise RobotError(
                f"mpc drives continuous-action variants; {task.task_id} has discrete actions"
            )
        self.linear = lin = linearize(task)
        self.q_weights, self.r_weights = regulator_weights(task, lin, q_weights, r, "mpc")
        self.qp = CondensedQP(
            lin.Ad,
            lin.Bd,
            np.diag(self.q_weights),
            np.diag(self.r_weights),
            horizon,
            lin.u_low - lin.u0,
            lin.u_high - lin.u0,
            solver=solver,
            name=f"mpc_{task.name}".replace("-", "_"),
        )
        self.reset(np.zeros((0, task.observation_dim)), np.zeros((0, task.state_dim)))

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        self.reset_plans(state, self.linear.u0)

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        if len(state) != len(self._last_input):
            self.reset(observation, state)
        u = self.receding_inputs(state, self.linear.error(state), self.linear.u0)
        self.remember(state, u)
        return self.linear.to_action(u, self.task)

    def params(self) -> dict[str, Any]:
        r = self.r_weights.tolist()
        return {
            "horizon": self.qp.horizon,
            "solver": self.qp.solver_name,
            "Q": self.q_weights.tolist(),
            "R": r[0] if len(r) == 1 else r,
            "operating_point": self.linear.x0.tolist(),
            "holding_input": self.linear.u0.tolist(),
            "control_period": self.linear.dt,
        }
