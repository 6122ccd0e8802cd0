"""A whole-body QP controller for the walker (CasADi), tracking the SIMBICON gait's targets.

Every control period, for every episode, one quadratic programme over the joint
accelerations ``q̈`` (9), the motor torques ``τ`` (6) and the stance foot's planar contact
wrench ``λ = (f_x, f_z, m_y)`` (3), all from the Pinocchio model of walker.xml:

* the equations of motion ``M(q) q̈ + h(q, v) + D v = Sᵀ τ + J_c(q)ᵀ λ`` (``M`` by CRBA,
  ``h`` by RNEA, ``D`` MuJoCo's joint damping, ``J_c`` the stance foot's frame Jacobian);
* the stance foot held: ``J_c q̈ + J̇_c v = 0`` (its classical acceleration, Pinocchio);
* a wrench the floor can give: ``f_z ≥ 0``, ``|f_x| ≤ μ f_z`` (``μ``: the foot's friction in
  the MJCF), and the centre of pressure inside the foot capsule's length;
* the motors' torque ranges (gear × ``ctrlrange``).

The cost is the weighted squared error to the gait's desired accelerations — the SIMBICON
state machine and PD targets of :mod:`controllers.walker_simbicon`, with its CMA-ES-optimised
parameters: torso pitch (weight 10), swing thigh in the world frame, swing knee (1), swing
ankle (0.3), stance knee (1) and stance ankle (0.03) — plus ``10⁻³ Σ (τ_i / gear_i)²``. The
weights were chosen by hand on the first 64 fixed states (a stance-ankle weight of 0.1
gave 6 falls there, 0.03 none). The QP is solved with CasADi's ``conic`` interface (DAQP by
default); a failed solve falls back to the gait's own torques.

An episode starts in double support (both feet flat on the floor), which this single-support
QP does not model: the gait's own torques take the first ``handover_strikes`` steps (foot
strikes), then the QP takes over. Handing over at the first strike, 8 of the 1000 fixed
states walked backwards and fell within 3.5 s; see ``controllers/README.md`` for the figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from controllers.base import Demonstrator
from controllers.mpc import SolveLog
from controllers.walker_gait_artifact import ARTIFACT, load_artifact
from controllers.walker_simbicon import Simbicon
from robots import Task


class WalkerWBC(SolveLog, Demonstrator):
    """Whole-body QP (CasADi) on the Pinocchio model, tracking the SIMBICON gait's targets.

    Parameters
    ----------
    task
        The walker task.
    torque_weight
        Weight of ``Σ (τ_i / gear_i)²`` against the acceleration errors (rad/s²)².
    solver
        CasADi conic plugin (``"qpoases"`` default).
    """

    name = "wbc"
    robots = ("walker",)
    description = "whole-body QP (CasADi) on the Pinocchio model tracking the SIMBICON gait"

    def __init__(
        self,
        task: Task,
        torque_weight: float = 1e-3,
        pitch_weight: float = 10.0,
        stance_ankle_weight: float = 0.03,
        stance_ankle_torque_weight: float = 0.0,
        swing_hip_weight: float = 1.0,
        solver: str = "daqp",
        handover_strikes: int = 3,
    ) -> None:
        super().__init__(task)
        import pinocchio as pin

        self.pin = pin
        self.artifact = load_artifact(task, ARTIFACT)
        self.gait = Simbicon(task, np.asarray(self.artifact["params"], dtype=np.float64))
        kin = self.gait.kin
        self.model, self.data = kin.model, kin.model.createData()
        mj = task.model  # type: ignore[attr-defined]
        self.gear = mj.actuator_gear[:, 0].copy()
        self.tau_low = self.gear * mj.actuator_ctrlrange[:, 0]
        self.tau_high = self.gear * mj.actuator_ctrlrange[:, 1]
        self.damping = np.array(mj.dof_damping, dtype=np.float64)
        # The decision vector is (q̈, τ, λ): nq accelerations, one torque per actuator, the
        # planar contact wrench. Each actuator drives one joint (its transmission's joint).
        self.nq, self.nu = mj.nq, mj.nu
        self.nx = self.nq + self.nu + 3
        self.actuator_of = {int(mj.jnt_qposadr[mj.actuator_trnid[a, 0]]): a for a in range(mj.nu)}
        foot = mj.geom("right_foot").id
        self.mu = float(mj.geom_friction[foot, 0])
        self.foot_half = float(mj.geom_size[foot, 1])  # capsule half-length (m)
        self.foot_radius = float(mj.geom_size[foot, 0])
        self.torque_weight = float(torque_weight)
        self.pitch_weight = float(pitch_weight)
        self.stance_ankle_weight = float(stance_ankle_weight)
        self.stance_ankle_torque_weight = float(stance_ankle_torque_weight)
        self.swing_hip_weight = float(swing_hip_weight)
        self.solver_name = solver
        self.handover_strikes = int(handover_strikes)
        self._build()
        self.reset_solve_log()

    def _build(self) -> None:
        # Constraint rows: 9 dynamics, 3 contact (equalities), then fz >= 0, 2 friction,
        # 2 centre of pressure. Sparsity of the dense pattern (the data change every solve).
        NQ, NX = self.nq, self.nx
        self._n_con = NQ + 3 + 5
        h_sp = ca.Sparsity.dense(NX, NX)
        a_sp = ca.Sparsity.dense(self._n_con, NX)
        opts: dict[str, Any] = {"error_on_fail": False}
        if self.solver_name == "qpoases":
            opts.update(printLevel="none", sparse=False)
        self._qp = ca.conic("walker_wbc", self.solver_name, {"h": h_sp, "a": a_sp}, opts)
        self._S = np.zeros((NQ, self.nu))  # generalised force per unit of each torque
        for joint, a in self.actuator_of.items():
            self._S[joint, a] = 1.0

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        state = np.atleast_2d(state)
        self.gait.reset(state)
        self._batch = len(state)
        # The QP models single support: an episode starts in double support (both feet
        # flat), so the gait's own torques take the first step, until the first foot strike.
        self._single = np.zeros(len(state), dtype=bool)
        self._strikes = np.zeros(len(state), dtype=np.int64)
        self._last_stance = self.gait.stance.copy()

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        state = np.atleast_2d(np.asarray(state, dtype=np.float64))
        if getattr(self, "_batch", None) != len(state):
            self.reset(observation, state)
        fallback = self.gait.act(state)  # advances the state machine, sets its targets
        targets = self.gait.last_targets
        self._strikes += self.gait.stance != self._last_stance
        self._last_stance = self.gait.stance.copy()
        self._single |= self._strikes >= self.handover_strikes
        out = fallback.copy()
        for i in np.flatnonzero(self._single):
            tau = self._solve(state[i], targets, i)
            if tau is not None:
                out[i] = np.clip(tau / self.gear, -1.0, 1.0)
        return out

    def _solve(self, x: np.ndarray, targets: dict[str, np.ndarray], i: int) -> np.ndarray | None:
        pin, model, data = self.pin, self.model, self.data
        NQ, NX, NU = self.nq, self.nx, self.nu
        q, v = x[:NQ], x[NQ:]
        stance = int(targets["stance"][i])
        frame = self.gait.kin.foot_frames[stance]
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.forwardKinematics(model, data, q, v, np.zeros(NQ))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        M = np.array(pin.crba(model, data, q))
        M = np.triu(M) + np.triu(M, 1).T
        h = np.array(pin.rnea(model, data, q, v, np.zeros(NQ))) + self.damping * v
        J = pin.getFrameJacobian(model, data, frame, world)[[0, 2, 4]]
        drift = pin.getFrameClassicalAcceleration(model, data, frame, world)
        jdot_v = np.array([drift.linear[0], drift.linear[2], drift.angular[1]])
        foot = data.oMf[frame]
        height = float(foot.translation[2])  # frame origin above the floor (z = 0)
        # Desired accelerations: which joints, what value, what weight.
        legs = self.gait.legs
        sw, st = legs[1 - stance], legs[stance]
        acc_pitch = float(targets["torso"][i])
        desired = {
            self.gait.pitch: (acc_pitch, self.pitch_weight),
            int(sw[0]): (float(targets["swing"][i, 0]) + acc_pitch, self.swing_hip_weight),
            int(sw[1]): (float(targets["swing"][i, 1]), 1.0),
            int(sw[2]): (float(targets["swing"][i, 2]), 0.3),
            int(st[1]): (float(targets["stance_acc"][i, 0]), 1.0),
            int(st[2]): (float(targets["stance_acc"][i, 1]), self.stance_ankle_weight),
        }
        H = np.zeros((NX, NX))
        g = np.zeros(NX)
        for j, (a, w) in desired.items():
            H[j, j] += w
            g[j] -= w * a
        H[NQ : NQ + NU, NQ : NQ + NU] += self.torque_weight * np.diag(1.0 / self.gear**2)
        ankle = self.actuator_of[int(st[2])]  # the stance ankle's torque: SIMBICON leaves it
        H[NQ + ankle, NQ + ankle] += self.stance_ankle_torque_weight / self.gear[ankle] ** 2
        H[NQ + NU :, NQ + NU :] += 1e-8 * np.eye(3)
        H[:NQ, :NQ] += 1e-6 * np.eye(NQ)
        A = np.zeros((self._n_con, NX))
        lb = np.zeros(self._n_con)
        ub = np.zeros(self._n_con)
        # Dynamics: M q̈ − S τ − Jᵀ λ = −h.
        A[:NQ, :NQ] = M
        A[:NQ, NQ : NQ + NU] = -self._S
        A[:NQ, NQ + NU :] = -J.T
        lb[:NQ] = ub[:NQ] = -h
        # Contact: J q̈ = −J̇ v.
        A[NQ : NQ + 3, :NQ] = J
        lb[NQ : NQ + 3] = ub[NQ : NQ + 3] = -jdot_v
        r = NQ + 3
        fx, fz, my = NQ + NU, NQ + NU + 1, NQ + NU + 2
        A[r, fz] = 1.0
        lb[r], ub[r] = 0.0, np.inf  # fz >= 0
        A[r + 1, [fx, fz]] = (1.0, self.mu)  # fx + mu fz >= 0
        A[r + 2, [fx, fz]] = (-1.0, self.mu)  # -fx + mu fz >= 0
        lb[r + 1 : r + 3], ub[r + 1 : r + 3] = 0.0, np.inf
        # Centre of pressure c (x offset of the contact point from the frame origin, which is
        # `height` above the floor): m_y = -height f_x - c f_z with c in [-L, L]
        # <=> -m_y - height f_x + L f_z >= 0 and m_y + height f_x + L f_z >= 0.
        L = self.foot_half
        A[r + 3, [fx, fz, my]] = (-height, L, -1.0)
        A[r + 4, [fx, fz, my]] = (height, L, 1.0)
        lb[r + 3 : r + 5], ub[r + 3 : r + 5] = 0.0, np.inf
        lbx = np.full(NX, -np.inf)
        ubx = np.full(NX, np.inf)
        lbx[NQ : NQ + NU], ubx[NQ : NQ + NU] = self.tau_low, self.tau_high
        sol = self.timed_solve(self._qp, h=H, g=g, a=A, lba=lb, uba=ub, lbx=lbx, ubx=ubx)
        if sol is None:
            return None
        z = sol["x"]
        self.last_qp = {"x": z, "a": A, "lba": lb, "uba": ub}  # for inspection and tests
        return z[NQ : NQ + NU]

    def params(self) -> dict[str, Any]:
        return {
            "gait_artifact": str(Path(ARTIFACT).name),
            "inputs_hash": self.artifact["inputs_hash"],
            "torque_weight": self.torque_weight,
            "pitch_weight": self.pitch_weight,
            "stance_ankle_weight": self.stance_ankle_weight,
            "stance_ankle_torque_weight": self.stance_ankle_torque_weight,
            "swing_hip_weight": self.swing_hip_weight,
            "solver": self.solver_name,
            "handover_strikes": self.handover_strikes,
        }
