"""The SIMBICON controller of the planar walker and its parameters (batched, one set per row).

SIMBICON (K. Yin, K. Loken, M. van de Panne, "SIMBICON: Simple Biped Locomotion Control",
ACM SIGGRAPH 2007): a four-state machine per stride pair (for each stance leg: a timed
lift-off state, then a state that lasts until the swing foot strikes), joint PD control
towards per-state targets, the torso's pitch and the swing thigh's angle controlled in the
*world* frame, the stance hip taking the torque that balances the torso, and the swing hip
target corrected by the centre of mass position ``d`` and velocity ``v`` relative to the
stance ankle: ``theta_d = theta_d0 + c_d d + c_v v`` (their eq. 1). The model's quantities
(feed-forward, kinematics) come from :class:`controllers.walker_model.WalkerModel`; the
parameters' values from the optimisation (:mod:`controllers.walker_gait_search`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.walker_model import LEFT, WalkerModel, torso_inertia
from robots import RobotError, Task

# Bump when the controller's equations change: a cached parameter set is then stale.
CONTROLLER_VERSION = 1


@dataclass(frozen=True)
class Param:
    """One optimised parameter: a name, its search range, and the SIMBICON starting value."""

    name: str
    low: float
    high: float
    start: float
    log: bool = False  # searched on a log scale (gains)
    joint: str | None = None  # a target angle of this joint: range clipped to its limits


PARAMS: tuple[Param, ...] = (
    # State 0 (timed lift-off) and state 1 (until foot strike). Starting values modelled on
    # SIMBICON's walking gait (Yin et al. 2007, Table 1: lift-off 0.3 s, swing hip 0.5 then
    # -0.1, swing knee -1.1 then -0.05, stance knee -0.05 / -0.1, c_v 0.2), in walker.xml's
    # sign conventions; here the swing ankle target is an offset from a flat foot, so its
    # start is smaller. Only the starting point of CMA-ES: the artifact holds the optimum.
    Param("swing_time", 0.12, 0.5, 0.3),
    Param("swing_hip_0", -0.3, 1.2, 0.5),
    Param("swing_knee_0", -2.0, 0.0, -1.1, joint="right_knee"),
    Param("swing_ankle_0", -0.6, 0.6, 0.2),
    Param("stance_knee_0", -0.8, 0.0, -0.05, joint="right_knee"),
    Param("stance_ankle_0", -0.6, 0.6, 0.0, joint="right_ankle"),
    Param("swing_hip_1", -0.5, 1.0, -0.1),
    Param("swing_knee_1", -1.5, 0.0, -0.05, joint="right_knee"),
    Param("swing_ankle_1", -0.6, 0.6, 0.15),
    Param("stance_knee_1", -0.8, 0.0, -0.1, joint="right_knee"),
    Param("stance_ankle_1", -0.6, 0.6, 0.0, joint="right_ankle"),
    Param("torso_pitch", -0.2, 0.4, 0.0),
    Param("c_d", -1.0, 2.0, 0.0),
    Param("c_v", -0.5, 1.0, 0.2),
    # Gains as natural frequency [rad/s] and damping ratio of each joint about its own
    # inertia from the model (see ``Simbicon.__init__``): the torques are held for a 25 ms
    # control period, and a ZOH PD loop stays stable only for omega * dt well below 1.
    Param("omega_torso", 3.0, 20.0, 10.0, log=True),
    Param("zeta_torso", 0.3, 1.0, 0.8),
    Param("omega_hip", 3.0, 20.0, 10.0, log=True),
    Param("omega_knee", 3.0, 20.0, 10.0, log=True),
    Param("omega_ankle", 3.0, 20.0, 8.0, log=True),
    Param("omega_stance_knee", 3.0, 40.0, 10.0, log=True),
    Param("omega_stance_ankle", 3.0, 40.0, 8.0, log=True),
    Param("zeta_legs", 0.3, 1.0, 0.8),
)
PARAM_NAMES = tuple(p.name for p in PARAMS)
INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}


def param_bounds(task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of every parameter; joint targets clipped to the joint's range."""
    low = np.array([p.low for p in PARAMS])
    high = np.array([p.high for p in PARAMS])
    model = task.model  # type: ignore[attr-defined]
    for i, p in enumerate(PARAMS):
        if p.joint is not None:
            jlo, jhi = model.jnt_range[model.joint(p.joint).id]
            low[i], high[i] = max(low[i], jlo), min(high[i], jhi)
    return low, high


def to_unit(task: Task, values: np.ndarray) -> np.ndarray:
    """Parameter values -> CMA-ES coordinates in ``[0, 1]`` (log scale for gains)."""
    low, high = param_bounds(task)
    log = np.array([p.log for p in PARAMS])
    v, lo, hi = (np.where(log, np.log(np.where(log, a, 1.0)), a) for a in (values, low, high))
    return (v - lo) / (hi - lo)


def from_unit(task: Task, unit: np.ndarray) -> np.ndarray:
    """CMA-ES coordinates -> parameter values (inverse of :func:`to_unit`)."""
    low, high = param_bounds(task)
    log = np.array([p.log for p in PARAMS])
    lo, hi = (np.where(log, np.log(np.where(log, a, 1.0)), a) for a in (low, high))
    v = lo + np.clip(unit, 0.0, 1.0) * (hi - lo)
    return np.where(log, np.exp(v), v)


def start_values(task: Task) -> np.ndarray:
    """The starting point of the optimisation (``Param.start``, inside the bounds)."""
    low, high = param_bounds(task)
    return np.clip(np.array([p.start for p in PARAMS]), low, high)


class Simbicon:
    """The batched SIMBICON state machine and its torques; one parameter set per row.

    Parameters
    ----------
    task
        The walker task (for its model, control period and actuator limits).
    params
        Parameter values in the order of ``PARAMS``, shape ``(P,)`` or ``(B, P)``.
    """

    contact_height = 0.01  # m: a swing foot this close to the floor has struck it
    max_state_time = 1.5  # s: a state that lasts longer is ended (a stalled gait)

    def __init__(self, task: Task, params: np.ndarray, kinematics: WalkerModel | None = None):
        self.task = task
        self.params = np.atleast_2d(np.asarray(params, dtype=np.float64))
        if self.params.shape[1] != len(PARAMS):
            raise RobotError(f"gait needs {len(PARAMS)} parameters, got {self.params.shape}")
        self.kin = kinematics or WalkerModel(task)
        mj = task.model  # type: ignore[attr-defined]
        self.gear = mj.actuator_gear[:, 0].copy()
        self.ctrl_low, self.ctrl_high = mj.actuator_ctrlrange.T.copy()
        self.dt = float(task.control_period)
        self.torso_inertia = torso_inertia(self.kin.model)
        self.legs, self.pitch, self.nq = task.legs, task.pitch, mj.nq  # type: ignore[attr-defined]

    def reset(self, state: np.ndarray) -> None:
        """Start every row in state 0 on the left foot (the right leg swings first)."""
        n = len(state)
        if len(self.params) not in (1, n):
            raise RobotError(f"{len(self.params)} parameter sets for a batch of {n}")
        self.state = np.zeros(n, dtype=np.int64)  # 0: lift-off (timed), 1: until strike
        self.stance = np.full(n, LEFT)  # the right leg swings first
        self.timer = np.zeros(n)

    def p(self, name: str) -> np.ndarray:
        """Parameter ``name`` per row, shape ``(B,)`` (or ``(1,)`` when shared)."""
        return self.params[:, INDEX[name]]

    def act(self, state: np.ndarray) -> np.ndarray:
        """Advance the state machine by one control period; controls ``(B, 6)`` in [-1, 1]."""
        n = len(state)
        rows = np.arange(n)
        NQ = self.nq
        q, v = state[:, :NQ], state[:, NQ:]
        swing = 1 - self.stance
        kin = self.kin.evaluate(state, self.stance)

        # State transitions (SIMBICON: state 0 ends after a time, state 1 at foot strike).
        self.timer += self.dt
        lifted = (self.state == 0) & (self.timer >= self.p("swing_time"))
        self.state[lifted] = 1
        struck = (self.state == 1) & (kin["foot_z"][rows, swing] < self.contact_height)
        switch = struck | (self.timer > self.max_state_time)
        self.stance[switch] = swing[switch]
        self.state[switch] = 0
        self.timer[switch] = 0.0
        swing = 1 - self.stance
        if np.any(switch):  # the feed-forward takes the new stance foot as its base
            kin["ff"][switch] = self.kin.evaluate(state[switch], self.stance[switch])["ff"]

        s1 = self.state == 1

        def by_state(name: str) -> np.ndarray:
            return np.where(s1, self.p(f"{name}_1"), self.p(f"{name}_0"))

        sw_j, st_j = self.legs[swing], self.legs[self.stance]  # (B, 3) joint indices
        tau = np.zeros((n, NQ))
        pitch, pitch_rate = q[:, self.pitch], v[:, self.pitch]

        def acc(group: str, zeta: str, error: np.ndarray, rate: np.ndarray) -> np.ndarray:
            """PD law as a desired acceleration: natural frequency and damping ratio."""
            omega = self.p(f"omega_{group}")
            return omega**2 * error - 2 * self.p(zeta) * omega * rate

        # Torso pitch in the world frame, applied by the stance hip (SIMBICON sec. 3), scaled
        # by the torso's inertia about the hip.
        acc_torso = acc("torso", "zeta_torso", self.p("torso_pitch") - pitch, pitch_rate)
        tau_torso = self.torso_inertia * acc_torso

        # Swing leg: thigh angle in the world frame (forward positive) = hip angle - pitch,
        # with the balance feedback on its target; knee joint target; ankle target relative
        # to a foot parallel to the floor (foot pitch = pitch - hip - knee - ankle), so the
        # foot lands flat whatever the leg angles.
        hip, knee, ankle = (sw_j[:, j] for j in range(3))
        d = kin["com_x"] - kin["ankle_x"][rows, self.stance]
        target = by_state("swing_hip") + self.p("c_d") * d + self.p("c_v") * kin["com_vx"]
        flat = pitch - q[rows, hip] - q[rows, knee]
        acc_swing = np.stack(
            [
                acc("hip", "zeta_legs", target - (q[rows, hip] - pitch), v[rows, hip] - pitch_rate),
                acc("knee", "zeta_legs", by_state("swing_knee") - q[rows, knee], v[rows, knee]),
                acc(
                    "ankle",
                    "zeta_legs",
                    flat + by_state("swing_ankle") - q[rows, ankle],
                    v[rows, ankle],
                ),
            ],
            axis=1,
        )
        # Stance knee and ankle: joint targets.
        knee, ankle = st_j[:, 1], st_j[:, 2]
        acc_stance = np.stack(
            [
                acc(
                    "stance_knee",
                    "zeta_legs",
                    by_state("stance_knee") - q[rows, knee],
                    v[rows, knee],
                ),
                acc(
                    "stance_ankle",
                    "zeta_legs",
                    by_state("stance_ankle") - q[rows, ankle],
                    v[rows, ankle],
                ),
            ],
            axis=1,
        )
        # Desired accelerations become torques through the leg's own block of the joint-space
        # mass matrix (Pinocchio CRBA at the current pose): the joints of a leg are strongly
        # coupled (the hip's locked inertia is 20x its free one), and independent PD loops
        # at a 25 ms sample time chatter. This is computed-torque control per leg.
        M = kin["M"]
        M_swing = M[rows[:, None, None], sw_j[:, :, None], sw_j[:, None, :]]
        tau_swing = np.einsum("bij,bj->bi", M_swing, acc_swing)
        st_ka = st_j[:, 1:]
        M_stance = M[rows[:, None, None], st_ka[:, :, None], st_ka[:, None, :]]
        tau[rows[:, None], sw_j] = tau_swing
        tau[rows[:, None], st_ka] = np.einsum("bij,bj->bi", M_stance, acc_stance)
        tau[rows, st_j[:, 0]] = tau_torso - tau_swing[:, 0]

        # Model feed-forward on every joint but the stance ankle, whose torque is the
        # balance the foot placement provides (a flat foot cannot carry an arbitrary moment).
        ff = kin["ff"].copy()
        ff[rows, st_j[:, 2]] = 0.0
        tau += ff
        # The desired accelerations, for controllers that track them otherwise
        # (controllers.walker_wbc): torso pitch, swing (thigh in the world frame, knee,
        # ankle), stance (knee, ankle), and which leg stands.
        self.last_targets = {
            "torso": acc_torso,
            "swing": acc_swing,
            "stance_acc": acc_stance,
            "stance": self.stance.copy(),
        }
        return np.clip(tau[:, 3:] / self.gear, self.ctrl_low, self.ctrl_high)
