"""LQR demonstrators for the cart-pole.

:class:`CartPoleLQR` is derived from the robot's model: the Pinocchio model read from
``robots/cartpole/model.xml`` is linearised about the upright equilibrium with analytical
derivatives (``pin.computeABADerivatives``), discretised at the control period, and the gain
computed by python-control's ``dlqr``. :class:`PaperCartPoleLQR` is the fixed gain printed
in the paper (Section 4.1), kept as its own demonstrator because it leaves headroom.
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np
import pinocchio as pin

from controllers.base import Demonstrator
from robots import RobotError, Task


def linearize_upright(task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``(A, B)`` of the cart-pole about ``q = v = 0``, state ``(q, v)``.

    ``B`` maps one unit of actuator control (``ctrl``) to state derivatives: the actuator's
    gear (from the MuJoCo model of the same MJCF) times ``M^-1``.
    """
    model = task.pinocchio_model()
    data = model.createData()
    q, v, tau = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    pin.computeABADerivatives(model, data, q, v, tau)
    minv = np.array(data.Minv)
    minv = np.triu(minv) + np.triu(minv, 1).T  # Pinocchio fills the upper triangle only
    gear = task.model.actuator_gear[:, 0]
    # Actuator transmission: generalized force per unit control, one column per actuator.
    tau_per_ctrl = np.zeros((model.nv, task.model.nu))
    for k in range(task.model.nu):
        tau_per_ctrl[task.model.jnt_dofadr[task.model.actuator_trnid[k, 0]], k] = gear[k]
    nv = model.nv
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [data.ddq_dq, data.ddq_dv]])
    B = np.vstack([np.zeros((nv, task.model.nu)), minv @ tau_per_ctrl])
    return A, B


class CartPoleLQR(Demonstrator):
    """Discrete-time LQR on the linearised model, ``u = -K x`` with ``x = (x, θ, ẋ, θ̇)``.

    Weights by Bryson's rule from the task's own limits: ``Q_ii = 1 / x_i,max²`` with the
    failure thresholds for position (2.4 m) and angle (12°), 1 m/s and 1 rad/s for the
    velocities; ``R = 1 / u_max² = 1`` (one unit of control is the full 10 N). The discrete
    variant pushes right when ``u >= 0`` and left otherwise (the paper's rule); the
    continuous variant saturates ``u`` at the actuator limit.
    """

    name = "lqr"
    robots = ("cartpole",)
    description = "LQR on the linearised Pinocchio model (python-control dlqr)"

    def __init__(self, task: Task, q_weights: tuple[float, ...] | None = None, r: float = 1.0):
        super().__init__(task)
        if q_weights is None:
            q_weights = (
                1 / task.x_threshold**2,
                1 / task.theta_threshold**2,
                1.0,
                1.0,
            )
        if len(q_weights) != 4 or min(q_weights) < 0 or r <= 0:
            raise RobotError("lqr: need four non-negative Q weights and R > 0")
        self.q_weights, self.r = tuple(float(w) for w in q_weights), float(r)
        A, B = linearize_upright(task)
        sys_d = control.c2d(control.ss(A, B, np.eye(4), np.zeros((4, 1))), task.control_period)
        self.Ad, self.Bd = np.asarray(sys_d.A), np.asarray(sys_d.B)
        K, _, _ = control.dlqr(self.Ad, self.Bd, np.diag(self.q_weights), np.array([[self.r]]))
        self.K = np.asarray(K)  # (1, 4), acting on the state (x, θ, ẋ, θ̇)
        self.u_max = float(task.model.actuator_ctrlrange[0, 1])

    def control(self, state: np.ndarray) -> np.ndarray:
        """The unsaturated LQR control ``u = -K x`` for a batch of states, shape ``(B,)``."""
        return -(state @ self.K.T)[:, 0]

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        u = self.control(state)
        if self.task.action_spec.discrete:
            return (u >= 0).astype(np.int64)
        return np.clip(u, -self.u_max, self.u_max)[:, None]

    def params(self) -> dict[str, Any]:
        return {"Q": list(self.q_weights), "R": self.r, "K": self.K.ravel().tolist()}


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
