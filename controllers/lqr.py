"""LQR demonstrators.

:class:`LQR` (``lqr``) drives any MuJoCo robot from its task spec alone: the Pinocchio model
of its MJCF is linearised about the task's operating point with analytical derivatives
(``pin.computeABADerivatives``, :mod:`controllers.linear`), discretised at the control
period, and the gain computed by python-control's ``dlqr``. :class:`PaperCartPoleLQR` is
the fixed gain printed in the paper (Section 4.1), kept as its own demonstrator because it
leaves headroom.
"""

from __future__ import annotations

import warnings
from typing import Any

import control
import numpy as np

from controllers.base import Demonstrator
from controllers.linear import linearize, regulator_weights
from robots import RobotError, Task


class LQR(Demonstrator):
    """Discrete-time LQR for any MuJoCo robot, derived from its task spec alone.

    The model is :func:`controllers.linear.linearize` of the task: the Pinocchio model
    linearised about the operating point (by default the centre of the initial-state
    distribution), with the actuator command that holds it there, discretised at the control
    period. The control is ``u = u₀ − K (x − x₀)``, clipped to the actuators' range;
    a discrete variant takes the action whose control is nearest to ``u`` (for the cart-pole:
    push right when ``u ≥ 0``, the paper's rule).

    Weights by Bryson's rule from the task's own limits (:func:`controllers.linear.bryson_weights`):
    for the cart-pole the failure thresholds for position (2.4 m) and angle (12°), 1 m/s and
    1 rad/s for the velocities (its ``observation_scale``), ``R = 1 / u_max² = 1``.

    Parameters
    ----------
    task
        Any task :func:`~controllers.linear.linearize` accepts.
    q_weights
        Diagonal of ``Q`` (one per state component, MuJoCo order); default Bryson's rule.
    r
        Diagonal of ``R``: one number for every input, or one per input; default Bryson's rule.
    """

    name = "lqr"
    robots = None  # generic
    description = "LQR on the Pinocchio model linearised at the operating point (python-control)"

    def __init__(
        self,
        task: Task,
        q_weights: tuple[float, ...] | None = None,
        r: float | tuple[float, ...] | None = None,
    ) -> None:
        super().__init__(task)
        self.linear = lin = linearize(task)
        self.q_weights, self.r_weights = regulator_weights(task, lin, q_weights, r, "lqr")
        self.Ad, self.Bd = lin.Ad, lin.Bd
        try:
            Q, R = np.diag(self.q_weights), np.diag(self.r_weights)
            # Weights near the float range (q = 1e308) overflow inside the solver: its
            # NumPy warnings would precede the one-line error below, which says it all.
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                K, _, _ = control.dlqr(self.Ad, self.Bd, Q, R)
            if not np.all(np.isfinite(K)):
                raise ValueError("the gain is not finite")
        except Exception as exc:  # e.g. a Q that leaves an unstable mode unobserved
            raise RobotError(
                f"lqr: {task.task_id}: the Riccati equation has no solution: {exc}"
            ) from None
        self.K = np.asarray(K)  # (nu, nx) on the state deviation, MuJoCo order

    def control(self, state: np.ndarray) -> np.ndarray:
        """The unsaturated LQR input ``u₀ − K (x − x₀)`` for a batch of states, ``(B, nu)``."""
        return self.linear.u0 - self.linear.error(state) @ self.K.T

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        return self.linear.to_action(self.control(state), self.task)

    def params(self) -> dict[str, Any]:
        r = self.r_weights.tolist()
        return {
            "Q": self.q_weights.tolist(),
            "R": r[0] if len(r) == 1 else r,
            "K": self.K.ravel().tolist(),
            "operating_point": self.linear.x0.tolist(),
            "holding_input": self.linear.u0.tolist(),
        }


class PaperCartPoleLQR(Demonstrator):
    """The paper's printed gain: push right when ``K·s >= 0``, ``s = (x, ẋ, θ, θ̇)``.

    ``K = [-0.9299, -2.0221, 32.3251, 11.0069]`` (Section 4.1). The paper defines it for the
    discrete cart-pole only, so the continuous variant is refused rather than guessed.
    """

    name = "lqr-paper"
    robots = ("cartpole",)
    variants = ("discrete",)
    description = "the paper's printed LQR gain (discrete pushes)"
    K = np.array([-0.9299, -2.0221, 32.3251, 11.0069])

    def __init__(self, task: Task) -> None:
        super().__init__(task)
        if not task.action_spec.discrete:
            raise RobotError("lqr-paper is defined for the discrete cart-pole only")

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        return (observation @ self.K >= 0).astype(np.int64)

    def params(self) -> dict[str, Any]:
        return {"K": self.K.tolist()}
