"""The quadrotor's prediction model for the drone controllers, derived from the Pinocchio model.

The PyPI Pinocchio wheel has no ``pinocchio.casadi``, so the rigid-body dynamics are written
symbolically in CasADi from the Pinocchio model's own data: its spatial inertia (mass, centre
of mass, rotational inertia) and gravity, in the Pinocchio free-flyer convention (linear and
angular velocity both in the body frame). The rotor actuation (positions, thrust axes, yaw
torque per newton) is read from the MJCF actuators of the MuJoCo model. Nothing is typed by
hand; ``tests/controllers/test_drone_controllers.py`` checks :func:`casadi_aba` against
``pin.aba`` and the linearisation against ``pin.computeABADerivatives``.

For one free body the articulated-body algorithm reduces to Newton–Euler in the body frame
(Featherstone 2008, ch. 2): ``a = I⁻¹ (τ − v ×* I v) + (Rᵀ g, 0)``, with ``I`` the 6×6 spatial
inertia at the joint frame and ``×*`` the spatial force cross product.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin
import scipy.linalg

from robots import RobotError, Task


@dataclass(frozen=True)
class DroneModel:
    """Everything a drone controller needs, read from the task's MuJoCo and Pinocchio models.

    Attributes
    ----------
    spatial_inertia
        6×6 spatial inertia of the body at the free-joint frame (Pinocchio order: linear,
        angular).
    mass
        Total mass (kg), from the Pinocchio model.
    gravity
        Gravity acceleration in the world frame (m/s²), from the Pinocchio model.
    actuation
        6×4 body-frame wrench (force, torque about the body origin) per newton of each rotor.
    thrust_low, thrust_high
        Rotor thrust bounds (N), the actuators' ``ctrlrange``.
    hover_thrust
        Rotor thrusts (N) that hold the level drone still.
    dt
        The task's control period (s).
    """

    spatial_inertia: np.ndarray
    mass: float
    gravity: np.ndarray
    actuation: np.ndarray
    thrust_low: np.ndarray
    thrust_high: np.ndarray
    hover_thrust: np.ndarray
    dt: float

    @classmethod
    def from_task(cls, task: Task) -> DroneModel:
        """Read the model of ``task`` (a :class:`robots.crazyflie.task.Crazyflie`)."""
        from robots.crazyflie.rotors import rotor_wrenches

        pin_model = task.pinocchio_model()
        if pin_model is None or pin_model.nv != 6:
            raise RobotError(f"{task.name}: the drone model needs one free-floating body")
        body = pin_model.inertias[1]
        actuation = rotor_wrenches(task.model)  # body-frame (force, torque) per newton
        # Hover: the rotor thrusts whose wrench balances gravity at the neutral configuration.
        data = pin_model.createData()
        q0, v0 = pin.neutral(pin_model), np.zeros(6)
        tau_g = pin.rnea(pin_model, data, q0, v0, v0)
        hover, *_ = np.linalg.lstsq(actuation, tau_g, rcond=None)
        if not np.allclose(actuation @ hover, tau_g, atol=1e-12):
            raise RobotError(f"{task.name}: the rotors cannot balance gravity")
        return cls(
            spatial_inertia=np.array(body.matrix()),
            mass=float(body.mass),
            gravity=np.array(pin_model.gravity.linear),
            actuation=actuation,
            thrust_low=task.model.actuator_ctrlrange[:, 0].copy(),
            thrust_high=task.model.actuator_ctrlrange[:, 1].copy(),
            hover_thrust=hover,
            dt=float(task.control_period),
        )

    # -- symbolic dynamics -----------------------------------------------------------------
    def casadi_aba(self) -> ca.Function:
        """``a = aba(R, v, tau)``: free-body forward dynamics in Pinocchio's convention.

        ``R`` (3×3, body to world), ``v`` = (linear, angular) body-frame velocity, ``tau`` the
        body-frame wrench (force, torque); returns the 6 components of ``dv/dt``.
        """
        R = ca.SX.sym("R", 3, 3)
        v = ca.SX.sym("v", 6)
        tau = ca.SX.sym("tau", 6)
        inertia = ca.DM(self.spatial_inertia)
        h = ca.mtimes(inertia, v)  # spatial momentum
        lin, ang = v[:3], v[3:]
        bias = ca.vertcat(ca.cross(ang, h[:3]), ca.cross(lin, h[:3]) + ca.cross(ang, h[3:]))
        g_body = ca.mtimes(R.T, ca.DM(self.gravity))
        acc = ca.solve(inertia, tau - bias) + ca.vertcat(g_body, ca.DM.zeros(3))
        return ca.Function("aba", [R, v, tau], [acc], ["R", "v", "tau"], ["a"])

    def casadi_dynamics(self) -> ca.Function:
        """Continuous dynamics ``xdot = f(x, u)`` of the 12-state error model.

        ``x = (p, θ, v, ω)``: world position, rotation vector of the attitude (``R = exp θ``),
        body-frame linear and angular velocity; ``u`` = the four rotor thrusts (N). The
        rotation-vector kinematics are taken to first order (``θ̇ = ω``), exact at ``θ = 0``
        where the model is linearised.
        """
        x = ca.SX.sym("x", 12)
        u = ca.SX.sym("u", self.actuation.shape[1])
        theta, v = x[3:6], x[6:12]
        R = _rodrigues(theta)
        tau = ca.mtimes(ca.DM(self.actuation), u)
        acc = self.casadi_aba()(R, v, tau)
        xdot = ca.vertcat(ca.mtimes(R, v[:3]), v[3:], acc)
        return ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])

    def linearise_hover(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``(A, B)`` of :meth:`casadi_dynamics` at hover (``x = 0``, ``u = hover``)."""
        f = self.casadi_dynamics()
        x, u = ca.SX.sym("x", 12), ca.SX.sym("u", self.actuation.shape[1])
        jac = ca.Function(
            "hover_jacobians", [x, u], [ca.jacobian(f(x, u), x), ca.jacobian(f(x, u), u)]
        )
        A, B = jac(np.zeros(12), self.hover_thrust)
        return np.array(A), np.array(B)

    def discrete_hover_model(self) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order-hold discretisation of :meth:`linearise_hover` at the control period."""
        A, B = self.linearise_hover()
        n, m = B.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = A, B
        phi = scipy.linalg.expm(block * self.dt)
        return phi[:n, :n], phi[:n, n:]


def _rodrigues(theta: ca.SX) -> ca.SX:
    """``exp([θ]×)`` symbolically, with a series form near zero for a smooth Jacobian."""
    angle2 = ca.dot(theta, theta)
    angle = ca.sqrt(angle2 + 1e-300)
    small = angle2 < 1e-8
    a = ca.if_else(small, 1 - angle2 / 6, ca.sin(angle) / angle)
    b = ca.if_else(small, 0.5 - angle2 / 24, (1 - ca.cos(angle)) / (angle2 + 1e-300))
    K = ca.skew(theta)
    return ca.DM.eye(3) + a * K + b * ca.mtimes(K, K)


def error_state(state: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """12-state error ``(p − p_ref, θ, v_body, ω)`` of MuJoCo states ``(B, 13)``.

    MuJoCo's free joint gives the linear velocity in the world frame; the model's is in the
    body frame (Pinocchio's convention), hence ``v_body = Rᵀ v_world``.
    """
    from robots.crazyflie.attitude import quat_to_rot
    from robots.crazyflie.simulator import ANGULAR_VELOCITY, POSITION, QUATERNION, VELOCITY

    R = quat_to_rot(state[:, QUATERNION])
    theta = np.array([pin.log3(r) for r in R])
    v_body = np.einsum("bji,bj->bi", R, state[:, VELOCITY])
    omega = state[:, ANGULAR_VELOCITY]
    return np.concatenate([state[:, POSITION] - reference, theta, v_body, omega], axis=1)
