"""The linear model of any MuJoCo robot about an operating point, from its task spec alone.

What the generic ``lqr`` and ``mpc`` demonstrators are built on. Given a task
(:class:`robots.mujoco_task.MujocoTask`):

1. **Operating point.** The task's ``operating_point`` attribute (a full state, MuJoCo order)
   if it sets one; otherwise the centre of its initial-state distribution: the midpoint of
   each state component's range over the fixed evaluation set, snapped to a grid of 1 % of
   that range (the midpoint of 1000 uniform draws lies within 0.1 % of the true centre, so a
   centre such as ``0`` or ``-1.2`` comes out exactly).
2. **Input.** What the controller commands, and how it becomes actuator controls
   (``ctrl``). A continuous variant commands the action; the task's ``control(action)``
   method, where it has one, maps actions to controls and must be affine (checked), and a
   task without one must have one action component per actuator (the action *is* the
   control). A discrete variant is linearised in ``ctrl`` and the controller picks the
   action whose control (``task.control``, required) is nearest.
3. **Holding command.** The input that holds the robot still at the operating point, solved
   from the model: the actuators' generalised forces must balance gravity and the joint
   springs (``τ(u₀) = g(q₀) + K (q₀ − q_spring)``; zero for the cart-pole). A point with a
   non-zero velocity, or one the actuators cannot hold (an unactuated joint under load, a
   command outside the control range), is refused with a message that names the joint.
4. **Linearisation** of the Pinocchio model of the same MJCF with its analytical derivatives
   (``pin.computeABADerivatives``) plus MuJoCo's joint damping and stiffness, which
   Pinocchio's ABA leaves out: ``ẋ = A (x − x₀) + B (u − u₀)`` with
   ``A = [[0, I], [∂q̈/∂q − M⁻¹K, ∂q̈/∂v − M⁻¹D]]`` and ``B = [[0], [M⁻¹ S]]``, where ``S`` is
   the generalised force per unit input, measured on the MuJoCo model (gear, transmission).
5. **Discretisation** at the control period (zero-order hold, python-control ``c2d``), and a
   stabilisability test (PBH) on the result: a mode on or outside the unit circle that the
   inputs cannot move is refused, naming the state component it lives on.

Limits: hinge and slide joints (``nq == nv``), direct motor actuators (no activation
dynamics, fixed gain, no bias), no joint friction loss. Anything else is refused with a
message saying which joint or actuator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import mujoco
import numpy as np
import pinocchio as pin

from robots import RobotError, Task

# The MuJoCo joint types the generic linearisation handles (one qpos and one qvel each).
_SCALAR_JOINTS = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}


@dataclass
class LinearModel:
    """A robot linearised about an operating point, in the controller's input units.

    Attributes
    ----------
    task_id
        The task it was derived from.
    x0
        Operating point: full state ``(q, v)`` in MuJoCo order, shape ``(2 nv,)``.
    u0
        Holding input (action units for a continuous variant, ``ctrl`` for a discrete one).
    A, B
        Continuous-time model ``ẋ = A δx + B δu``.
    Ad, Bd
        Zero-order-hold discretisation at the control period ``dt``.
    dt
        The task's control period (s).
    u_low, u_high
        Bounds of the input: the action box intersected with the actuators' ``ctrlrange``
        (``±inf`` where neither bounds it).
    input_map
        ``(c0, M)``: actuator controls ``ctrl = c0 + M u`` of an input ``u``.
    discrete_controls
        For a discrete variant, the ``ctrl`` of each action ``(n, nu)``; ``None`` otherwise.
    state_names
        Names of the state components (the task's).
    """

    task_id: str
    x0: np.ndarray
    u0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    dt: float
    u_low: np.ndarray
    u_high: np.ndarray
    input_map: tuple[np.ndarray, np.ndarray]
    discrete_controls: np.ndarray | None = None
    state_names: tuple[str, ...] = field(default_factory=tuple)

    @property
    def nx(self) -> int:
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        return self.B.shape[1]

    def error(self, state: np.ndarray) -> np.ndarray:
        """Deviation ``x − x₀`` of a batch of states ``(B, nx)``."""
        return np.asarray(state, dtype=np.float64) - self.x0

    def to_action(self, u: np.ndarray, task: Task) -> np.ndarray:
        """Actions of a batch of inputs ``(B, nu)``, clipped to the input bounds.

        Continuous: the input itself, shape ``(B, dim)``. Discrete: the action whose
        control is nearest to ``ctrl = u`` (ties go to the later action: for the cart-pole,
        ``u = 0`` pushes right, the paper's rule), shape ``(B,)``.
        """
        u = np.clip(u, self.u_low, self.u_high)
        if self.discrete_controls is None:
            return u.reshape(len(u), *task.action_spec.shape)
        table = self.discrete_controls[::-1]  # reversed: argmin's first hit is the last action
        dist = np.linalg.norm(u[:, None, :] - table[None, :, :], axis=2)
        return (len(table) - 1 - np.argmin(dist, axis=1)).astype(np.int64)


def operating_point(task: Task) -> np.ndarray:
    """The state to linearise about: ``task.operating_point``, or the centre of the
    initial-state distribution (see the module docstring)."""
    stated = getattr(task, "operating_point", None)
    if stated is not None:
        x0 = np.asarray(stated, dtype=np.float64).ravel()
        if x0.shape != (task.state_dim,):
            raise RobotError(
                f"{task.name}: operating_point has {x0.size} components, the state has "
                f"{task.state_dim} {task.state_names}"
            )
        return x0
    states = task.evaluation_states()
    lo, hi = states.min(axis=0), states.max(axis=0)
    centre, spread = 0.5 * (lo + hi), hi - lo
    grid = np.where(spread > 0, spread / 100.0, 1.0)
    snapped = np.where(spread > 0, np.round(centre / grid) * grid, centre)
    return np.round(snapped, 12) + 0.0  # + 0.0: no -0.0


def _input_map(task: Task) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(c0, M, discrete_controls)``: ``ctrl = c0 + M u`` for the controller's input ``u``."""
    nu = task.model.nu
    spec = task.action_spec
    control_fn = getattr(task, "control", None)
    if spec.discrete:
        if control_fn is None:
            raise RobotError(
                f"{task.task_id}: a discrete variant needs task.control(action) -> ctrl to "
                "say what each action does to the actuators"
            )
        table = np.asarray(control_fn(np.arange(spec.n)), dtype=np.float64).reshape(spec.n, -1)
        if table.shape[1] != nu:
            raise RobotError(
                f"{task.task_id}: task.control gives {table.shape[1]} controls per action, "
                f"model.xml has {nu} actuators"
            )
        return np.zeros(nu), np.eye(nu), table
    dim = spec.shape[0]
    if control_fn is None:
        if dim != nu:
            raise RobotError(
                f"{task.task_id}: the action has {dim} components and model.xml has {nu} "
                "actuators; without task.control(action) -> ctrl the action must be the "
                "actuator controls"
            )
        return np.zeros(nu), np.eye(nu), None

    def ctrl(a: np.ndarray) -> np.ndarray:
        return np.asarray(control_fn(a), dtype=np.float64).reshape(len(a), nu)

    c0 = ctrl(np.zeros((1, dim)))[0]
    M = (ctrl(np.eye(dim)) - c0).T  # (nu, dim)
    probe = np.asarray(spec.low) + 0.37 * (np.asarray(spec.high) - np.asarray(spec.low))
    if not np.allclose(ctrl(probe[None])[0], c0 + M @ probe, rtol=1e-9, atol=1e-12):
        raise RobotError(
            f"{task.task_id}: task.control(action) is not affine in the action; the generic "
            "linear controllers need ctrl = c0 + M·action"
        )
    return c0, M, None


def _check_supported(task: Task) -> None:
    model = task.model
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in _SCALAR_JOINTS:
            kind = mujoco.mjtJoint(model.jnt_type[j]).name.removeprefix("mjJNT_").lower()
            raise RobotError(
                f"{task.task_id}: joint {model.joint(j).name!r} is a {kind} joint; the generic "
                "linearisation handles hinge and slide joints only"
            )
    for k in range(model.nu):
        direct = (
            model.actuator_dyntype[k] == mujoco.mjtDyn.mjDYN_NONE
            and model.actuator_gaintype[k] == mujoco.mjtGain.mjGAIN_FIXED
            and model.actuator_biastype[k] == mujoco.mjtBias.mjBIAS_NONE
        )
        if not direct:
            raise RobotError(
                f"{task.task_id}: actuator {model.actuator(k).name!r} is not a direct motor "
                "(it has activation dynamics, a variable gain or a bias); the generic "
                "linearisation handles <motor> actuators only"
            )
    if np.any(model.dof_frictionloss != 0):
        j = model.dof_jntid[np.flatnonzero(model.dof_frictionloss)[0]]
        raise RobotError(
            f"{task.task_id}: joint {model.joint(j).name!r} has frictionloss, which has no "
            "linearisation"
        )


def _actuation(model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """Generalised force per unit of each actuator's control at ``q``, ``(nv, nu)``."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    cols = []
    for k in range(model.nu):
        data.ctrl[:] = 0.0
        data.ctrl[k] = 1.0
        mujoco.mj_forward(model, data)
        cols.append(data.qfrc_actuator.copy())
    return np.array(cols).T if cols else np.zeros((model.nv, 0))


def linearize(task: Task) -> LinearModel:
    """Linearise ``task``'s robot about its operating point (see the module docstring).

    Raises
    ------
    RobotError
        Not a MuJoCo robot, an unsupported joint or actuator, an operating point that is not
        an equilibrium the actuators can hold, or an unstabilisable linearisation; the
        message says which.
    """
    model = getattr(task, "model", None)
    if not isinstance(model, mujoco.MjModel):
        raise RobotError(f"{task.task_id}: not a MuJoCo robot; the generic model needs an MJCF")
    _check_supported(task)
    nv = model.nv
    x0 = operating_point(task)
    q0, v0 = x0[:nv], x0[nv:]
    joint_of_dof = [model.joint(model.dof_jntid[i]).name for i in range(nv)]
    if np.any(v0 != 0):
        i = int(np.flatnonzero(v0)[0])
        raise RobotError(
            f"{task.task_id}: the operating point is not an equilibrium: velocity "
            f"{task.state_names[nv + i]!r} (joint {joint_of_dof[i]!r}) is {v0[i]:g}; set "
            "task.operating_point to a state at rest"
        )
    pmodel = task.pinocchio_model()
    if pmodel is None or pmodel.nq != model.nq or pmodel.nv != nv:
        raise RobotError(f"{task.task_id}: the Pinocchio model does not match the MuJoCo model")
    pdata = pmodel.createData()
    # The two engines must agree at q0 before Pinocchio's derivatives stand for MuJoCo.
    mdata = mujoco.MjData(model)
    mdata.qpos[:] = q0
    mujoco.mj_forward(model, mdata)
    M_mj = np.zeros((nv, nv))
    mujoco.mj_fullM(model, mdata, M_mj)  # MuJoCo 4 signature (m, d, dst)
    M_pin = np.array(pin.crba(pmodel, pdata, q0))
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    if not np.allclose(M_pin, M_mj, rtol=1e-8, atol=1e-10):
        raise RobotError(
            f"{task.task_id}: Pinocchio's and MuJoCo's mass matrices differ at the operating "
            "point; the generic linearisation needs the two engines to agree (see "
            "robots.testing.check_engines_agree)"
        )
    # Passive joint forces MuJoCo applies and Pinocchio's ABA does not: τ_p = −K(q − q_s) − D v.
    stiffness = np.array([model.jnt_stiffness[model.dof_jntid[i]] for i in range(nv)])
    spring = np.array([model.qpos_spring[model.jnt_qposadr[model.dof_jntid[i]]] for i in range(nv)])
    damping = np.array(model.dof_damping, dtype=np.float64)
    tau_eq = np.array(pin.rnea(pmodel, pdata, q0, v0, np.zeros(nv))) + stiffness * (q0 - spring)
    # Input map and holding command.
    c0, Mmap, table = _input_map(task)
    S_ctrl = _actuation(model, q0)
    S = S_ctrl @ Mmap  # generalised force per unit input
    u0, *_ = np.linalg.lstsq(S, tau_eq - S_ctrl @ c0, rcond=None)
    residual = S @ u0 + S_ctrl @ c0 - tau_eq
    tol = 1e-9 + 1e-7 * np.abs(tau_eq).max()
    if np.any(np.abs(residual) > tol):
        i = int(np.argmax(np.abs(residual)))
        raise RobotError(
            f"{task.task_id}: the operating point is not an equilibrium the actuators can "
            f"hold: joint {joint_of_dof[i]!r} needs a generalised force of {tau_eq[i]:.6g} "
            f"that no actuator command gives (residual {residual[i]:.3g}); set "
            "task.operating_point to an equilibrium"
        )
    u_low, u_high = _input_bounds(task, c0, Mmap, table)
    if np.any(u0 < u_low - 1e-12) or np.any(u0 > u_high + 1e-12):
        raise RobotError(
            f"{task.task_id}: holding the operating point needs the command {u0.round(6)}, "
            f"outside the actuators' range [{u_low}, {u_high}]"
        )
    # Linearisation.
    pin.computeABADerivatives(pmodel, pdata, q0, v0, tau_eq)
    Minv = np.array(pdata.Minv)
    Minv = np.triu(Minv) + np.triu(Minv, 1).T  # Pinocchio fills the upper triangle only
    ddq_dq = np.array(pdata.ddq_dq) - Minv * stiffness[None, :]
    ddq_dv = np.array(pdata.ddq_dv) - Minv * damping[None, :]
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [ddq_dq, ddq_dv]])
    B = np.vstack([np.zeros((nv, S.shape[1])), Minv @ S])
    dt = float(task.control_period)
    n = 2 * nv
    sys_d = control.c2d(control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1]))), dt)
    Ad, Bd = np.asarray(sys_d.A), np.asarray(sys_d.B)
    _check_stabilisable(task, Ad, Bd)
    return LinearModel(
        task_id=task.task_id,
        x0=x0,
        u0=u0,
        A=A,
        B=B,
        Ad=Ad,
        Bd=Bd,
        dt=dt,
        u_low=u_low,
        u_high=u_high,
        input_map=(c0, Mmap),
        discrete_controls=table,
        state_names=tuple(task.state_names),
    )


def _input_bounds(
    task: Task, c0: np.ndarray, Mmap: np.ndarray, table: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Input box: the action box intersected with ``ctrlrange`` (for a diagonal map)."""
    model = task.model
    limited = model.actuator_ctrllimited.astype(bool)
    c_lo = np.where(limited, model.actuator_ctrlrange[:, 0], -np.inf)
    c_hi = np.where(limited, model.actuator_ctrlrange[:, 1], np.inf)
    if table is not None:  # discrete: the input is ctrl; bounded by what the actions reach
        return np.maximum(c_lo, table.min(axis=0)), np.minimum(c_hi, table.max(axis=0))
    spec = task.action_spec
    lo, hi = np.array(spec.low, dtype=np.float64), np.array(spec.high, dtype=np.float64)
    if Mmap.shape[0] == Mmap.shape[1] and np.allclose(Mmap, np.diag(np.diag(Mmap))):
        m = np.diag(Mmap)
        with np.errstate(divide="ignore", invalid="ignore"):
            a1, a2 = (c_lo - c0) / m, (c_hi - c0) / m
        ok = m != 0
        lo = np.where(ok, np.maximum(lo, np.minimum(a1, a2)), lo)
        hi = np.where(ok, np.minimum(hi, np.maximum(a1, a2)), hi)
    return lo, hi


def _check_stabilisable(task: Task, Ad: np.ndarray, Bd: np.ndarray) -> None:
    """PBH test: every mode on or outside the unit circle must be reachable by the inputs."""
    n = Ad.shape[0]
    eig, vecs = np.linalg.eig(Ad)
    order = np.argsort(-np.abs(eig))  # the most unstable mode first
    eig, vecs = eig[order], vecs[:, order]
    scale = max(1.0, np.abs(Ad).max(), np.abs(Bd).max())
    for lam, vec in zip(eig, vecs.T, strict=True):
        if abs(lam) < 1.0 - 1e-9:
            continue
        pbh = np.hstack([Ad - lam * np.eye(n), Bd])
        s = np.linalg.svd(pbh, compute_uv=False)
        if s[-1] < 1e-10 * scale:
            nv = n // 2
            dof = int(np.argmax(np.abs(vec[:nv]) + np.abs(vec[nv:])))
            joint = task.model.joint(task.model.dof_jntid[dof]).name
            raise RobotError(
                f"{task.task_id}: the linearisation is not stabilisable: the mode with "
                f"eigenvalue {complex(lam):.4g} (mostly joint {joint!r}) cannot be moved by "
                "the actuators; no linear controller can balance this operating point"
            )


def state_limits(task: Task) -> np.ndarray:
    """Largest acceptable deviation of each state component, for Bryson's rule.

    From the task's own statements, in this order: ``task.state_limits`` (one value per
    state component, ``None`` for unstated), else ``observation_scale`` of the observation
    feature with the same name as the state component; ``nan`` where nothing is stated.
    """
    n = task.state_dim
    stated = getattr(task, "state_limits", None)
    if stated is not None:
        if len(stated) != n:
            raise RobotError(
                f"{task.name}: state_limits has {len(stated)} entries, the state has {n}"
            )
        out = np.array([np.nan if s is None else float(s) for s in stated])
    else:
        out = np.full(n, np.nan)
        if task.observation_scale is not None:
            scale = dict(zip(task.observation_names, task.observation_scale, strict=True))
            out = np.array([scale.get(name, np.nan) for name in task.state_names], dtype=float)
    if np.any(out[np.isfinite(out)] <= 0):
        raise RobotError(f"{task.name}: state limits must be positive")
    return out


def bryson_weights(task: Task, lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal ``Q`` and ``R`` weights by Bryson's rule, identity where no limit is stated.

    ``Q_ii = 1 / x_i,max²`` from :func:`state_limits`; ``R_jj = 1 / u_j,max²`` with
    ``u_j,max`` the half-width of the input's range (1 for an unbounded input).
    """
    limits = state_limits(task)
    q = np.where(np.isfinite(limits), 1.0 / np.where(np.isfinite(limits), limits, 1.0) ** 2, 1.0)
    half = 0.5 * (lin.u_high - lin.u_low)
    r = np.where(
        np.isfinite(half) & (half > 0), 1.0 / np.where(np.isfinite(half), half, 1.0) ** 2, 1.0
    )
    return q, r


def regulator_weights(
    task: Task,
    lin: LinearModel,
    q_weights: tuple[float, ...] | None,
    r: float | tuple[float, ...] | None,
    who: str,
) -> tuple[np.ndarray, np.ndarray]:
    """The diagonals of ``Q`` and ``R`` a regulator on ``lin`` uses: the ones given, or
    Bryson's rule (:func:`bryson_weights`) for those not given.

    Parameters
    ----------
    task, lin
        The task and its linear model.
    q_weights
        One weight per state component (MuJoCo order), or None.
    r
        One weight for every input, one per input, or None.
    who
        The demonstrator's name, for the message.

    Returns
    -------
    tuple of numpy.ndarray
        ``(q, r)``, shapes ``(nx,)`` and ``(nu,)``.

    Raises
    ------
    RobotError
        Not ``nx`` non-negative Q weights, or an R weight that is not positive.
    """
    q_default, r_default = bryson_weights(task, lin)
    q = q_default if q_weights is None else np.asarray(q_weights, dtype=np.float64)
    rr = r_default if r is None else np.broadcast_to(np.asarray(r, dtype=np.float64), (lin.nu,))
    if q.shape != (lin.nx,) or np.any(q < 0) or np.any(rr <= 0):
        raise RobotError(
            f"{who}: need {lin.nx} non-negative Q weights (one per state component "
            f"{task.state_names}) and R > 0 ({lin.nu} input(s))"
        )
    return q, np.array(rr)


__all__ = [
    "LinearModel",
    "bryson_weights",
    "linearize",
    "operating_point",
    "regulator_weights",
    "state_limits",
]
