"""SIMBICON-style walking for the planar walker, with parameters optimised on the model.

The controller is SIMBICON (K. Yin, K. Loken, M. van de Panne, "SIMBICON: Simple Biped
Locomotion Control", ACM SIGGRAPH 2007): a four-state machine per stride pair (for each
stance leg: a timed lift-off state, then a state that lasts until the swing foot strikes),
joint PD control towards per-state targets, the torso's pitch and the swing thigh's angle
controlled in the *world* frame, the stance hip taking the torque that balances the torso,
and the swing hip target corrected by the centre of mass position ``d`` and velocity ``v``
relative to the stance ankle: ``theta_d = theta_d0 + c_d d + c_v v`` (their eq. 1).

What comes from the model (walker.xml through Pinocchio, never typed in):

* a feed-forward term: the static inverse dynamics of the current pose with the stance foot
  as the base, ``tau = g(q) - J_c^T lambda`` with the planar contact wrench ``lambda`` that
  balances the unactuated root rows of the gravity vector (``pin.computeGeneralizedGravity``,
  ``pin.getFrameJacobian``); it holds the swing leg against gravity and carries the body's
  weight through the stance hip and knee, so the PD terms only correct errors;
* the foot heights, ankle positions and centre of mass the state machine and the balance
  feedback read (Pinocchio kinematics, foot capsule geometry from the MJCF);
* joint-limit-bounded target ranges and actuator limits (MJCF joint ranges, gears);
* all targets, gains and feedback coefficients: optimised by CMA-ES (:mod:`controllers.
  walker_cmaes`) on batched MuJoCo rollouts of the same model from training initial states
  (never the evaluation set), for a target speed, survival and low effort. The published
  SIMBICON walking parameters (Yin et al. 2007, Table 1) give the starting point.

The result is cached in ``controllers/artifacts/walker_gait.json`` with the hash of its
inputs (walker.xml bytes, optimisation settings, controller version); rebuild it with
``python -m controllers.walker_gait --rebuild``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Demonstrator
from controllers.walker_cmaes import CMAES
from robots import RobotError, Task

ARTIFACT = Path(__file__).with_name("artifacts") / "walker_gait.json"
ARTIFACT_VERSION = 1
# Bump when the controller's equations change: a cached parameter set is then stale.
CONTROLLER_VERSION = 1

RIGHT, LEFT = 0, 1  # rows of Walker.legs, the (hip, knee, ankle) qpos indices per leg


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


class WalkerModel:
    """The quantities the gait reads from the Pinocchio model, for a batch of states.

    Foot geometry (capsule end points and radius) comes from the MJCF through the task's
    MuJoCo model; kinematics, centre of mass, gravity and contact Jacobians from Pinocchio.
    """

    def __init__(self, task: Task) -> None:
        import mujoco
        import pinocchio as pin

        self.pin = pin
        self.model = task.pinocchio_model()
        self.data = self.model.createData()
        mj = task.model  # type: ignore[attr-defined]
        self.foot_frames = [self.model.getFrameId(f"{side}_foot") for side in ("right", "left")]
        self.ankle_joints = [self.model.getJointId(f"{side}_ankle") for side in ("right", "left")]
        # End points of the foot capsule in its body frame (same for both feet).
        g = mj.geom("right_foot").id
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, mj.geom_quat[g])
        axis = rot.reshape(3, 3)[:, 2] * mj.geom_size[g, 1]
        self.foot_points = np.stack([mj.geom_pos[g] + axis, mj.geom_pos[g] - axis])
        self.foot_radius = float(mj.geom_size[g, 0])
        self.nq = self.model.nq
        self.upper = np.triu(np.ones((self.nq, self.nq), dtype=bool))  # on and above diagonal

    def evaluate(self, state: np.ndarray, stance: np.ndarray) -> dict[str, np.ndarray]:
        """Per row: foot heights ``(B, 2)``, ankle x ``(B, 2)``, CoM x and x-velocity ``(B,)``,
        and the static feed-forward torques ``(B, 9)`` with leg ``stance[i]`` as the base."""
        pin, model, data, NQ = self.pin, self.model, self.data, self.nq
        n = len(state)
        foot_z, ankle_x = np.empty((n, 2)), np.empty((n, 2))
        com_x, com_vx = np.empty(n), np.empty(n)
        gravity = np.empty((n, NQ))
        jacobian = np.empty((n, 3, NQ))
        crba = np.empty((n, NQ, NQ))
        frame_ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i in range(n):
            q, v = state[i, :NQ], state[i, NQ:]
            pin.computeJointJacobians(model, data, q)  # also runs forward kinematics
            pin.updateFramePlacements(model, data)
            for leg in (RIGHT, LEFT):
                placement = data.oMf[self.foot_frames[leg]]
                pts = self.foot_points @ placement.rotation.T + placement.translation
                foot_z[i, leg] = pts[:, 2].min() - self.foot_radius
                ankle_x[i, leg] = data.oMi[self.ankle_joints[leg]].translation[0]
            pin.centerOfMass(model, data, q, v)
            com_x[i], com_vx[i] = data.com[0][0], data.vcom[0][0]
            gravity[i] = pin.computeGeneralizedGravity(model, data, q)
            J = pin.getFrameJacobian(model, data, self.foot_frames[stance[i]], frame_ref)
            jacobian[i] = J[[0, 2, 4]]  # the planar wrench: force x, force z, moment about y
            crba[i] = pin.crba(model, data, q)  # the upper triangle is M
        # Per row as before, batched: LAPACK solves each 3 x 3 system as one call per row
        # would, and the mass matrix is mirrored from CRBA's upper triangle as
        # np.triu(M) + np.triu(M, 1).T did (x + 0.0 for each entry, the same numbers).
        wrench = np.linalg.solve(
            np.swapaxes(jacobian[:, :, :3], 1, 2), gravity[:, :3, None]
        )  # balances the unactuated root
        ff = np.empty((n, NQ))
        for i in range(n):
            ff[i] = gravity[i] - jacobian[i].T @ wrench[i, :, 0]
        mass = np.where(self.upper, crba, np.swapaxes(crba, 1, 2)) + 0.0
        return {
            "foot_z": foot_z,
            "ankle_x": ankle_x,
            "com_x": com_x,
            "com_vx": com_vx,
            "ff": ff,
            "M": mass,
        }


def torso_inertia(model: Any) -> float:
    """Pitch inertia [kg m²] of the torso body about the hip axis, from the Pinocchio model."""
    torso = model.inertias[model.frames[model.getFrameId("torso")].parentJoint]
    lever = torso.lever - model.jointPlacements[model.getJointId("right_hip")].translation
    return float(torso.inertia[1, 1] + torso.mass * (lever[0] ** 2 + lever[2] ** 2))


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


# -- optimisation -----------------------------------------------------------------------------
DEFAULT_SETTINGS: dict[str, Any] = {
    "seed": 0,
    # (training states, generations, initial step size) per stage; each stage restarts
    # CMA-ES from the previous stage's best. Few states make the first stage cheap while
    # most candidates still fall; more states in the second make the gait robust to the
    # initial perturbation (falls happen in the first seconds, when the gait starts).
    "stages": [[4, 40, 0.15], [16, 40, 0.08]],
    "population": 16,
    "horizon_steps": 300,  # 7.5 s rollouts
    "validation_states": 32,  # final choice between the stages' best and CMA-ES's mean
    "target_speed": 0.8,  # m/s; the requirement is >= 0.5 m/s on average
    "fall_penalty": 10.0,
    "speed_weight": 4.0,
    "effort_weight": 0.2,
}


def rollout(
    task: Task, params: np.ndarray, states: np.ndarray, steps: int
) -> dict[str, np.ndarray]:
    """Run every parameter set from every state: ``B = len(params) * len(states)`` copies.

    Returns per (parameter set, state): ``alive_steps``, ``distance`` [m], ``effort``
    (mean ``Σ a²`` per step while alive) and ``score`` (the task's score).
    """
    n_p, n_s = len(params), len(states)
    rows_params = np.repeat(params, n_s, axis=0)
    init = np.tile(states, (n_p, 1))
    sim = task.make_simulator(len(init))
    sim.set_state(init)
    gait = Simbicon(task, rows_params)
    gait.reset(init)
    alive = np.ones(len(init), dtype=bool)
    alive_steps = np.zeros(len(init))
    effort, score = np.zeros(len(init)), np.zeros(len(init))
    x_end = np.zeros(len(init))
    for _ in range(steps):
        state = sim.get_state()
        action = np.where(alive[:, None], gait.act(state), 0.0)
        result = task.step(sim, action)
        score += np.where(alive, result.score, 0.0)
        effort += np.where(alive, np.sum(action**2, axis=1), 0.0)
        alive_steps += alive
        x_end = np.where(alive, sim.qpos[:, task.x], x_end)
        alive &= ~result.failed
    shape = (n_p, n_s)
    return {
        "alive_steps": alive_steps.reshape(shape),
        "distance": (x_end - init[:, task.x]).reshape(shape),
        "effort": (effort / np.maximum(alive_steps, 1)).reshape(shape),
        "score": score.reshape(shape),
    }


def gait_cost(task: Task, metrics: dict[str, np.ndarray], settings: dict[str, Any]) -> np.ndarray:
    """Cost per parameter set: falling (by how early), speed error, effort; mean over states."""
    steps = settings["horizon_steps"]
    alive = metrics["alive_steps"]
    speed = metrics["distance"] / (np.maximum(alive, 1) * task.control_period)
    cost = (
        settings["fall_penalty"] * (1 - alive / steps)
        + settings["speed_weight"] * (speed - settings["target_speed"]) ** 2
        + settings["effort_weight"] * metrics["effort"]
    )
    return cost.mean(axis=1)


def inputs_hash(task: Task, settings: dict[str, Any]) -> str:
    """Hash of what the artifact depends on: the MJCF bytes, the settings, the equations."""
    h = hashlib.sha256()
    h.update(Path(task.model_path).read_bytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(json.dumps([PARAM_NAMES, CONTROLLER_VERSION]).encode())
    return h.hexdigest()[:16]


def optimise(task: Task, settings: dict[str, Any] | None = None, log: Any = None) -> dict[str, Any]:
    """CMA-ES over the gait parameters, in stages; returns the artifact (a JSON-able dict).

    Initial states come from the task's training stream (``task.training_rng``), never from
    the evaluation set.
    """
    settings = {**DEFAULT_SETTINGS, **(settings or {})}
    log = log or (lambda msg: None)
    rng = task.training_rng(settings["seed"])
    start = time.perf_counter()
    best = start_values(task)
    history = []
    for stage, (n_states, generations, sigma) in enumerate(settings["stages"]):
        states = task.sample_initial_states(rng, n_states)
        es = CMAES(to_unit(task, best), sigma, settings["population"], seed=settings["seed"])
        best_cost = np.inf
        candidates = [best]
        for gen in range(generations):
            unit = es.ask()
            if gen == 0:
                unit[0] = es.mean  # evaluate the starting point too
            values = from_unit(task, unit)
            metrics = rollout(task, values, states, settings["horizon_steps"])
            cost = gait_cost(task, metrics, settings)
            es.tell(unit, cost)
            i = int(np.argmin(cost))
            if cost[i] < best_cost:
                best_cost, stage_best = float(cost[i]), values[i]
            alive = metrics["alive_steps"][i].mean() / settings["horizon_steps"]
            seconds = settings["horizon_steps"] * task.control_period
            speed = metrics["distance"][i].mean() / seconds
            history.append(float(cost[i]))
            log(
                f"stage {stage} gen {gen:3d}  cost {cost[i]:.3f} (best {best_cost:.3f})  "
                f"alive {alive:.2f}  speed {speed:.2f} m/s  sigma {es.sigma:.3f}  "
                f"{time.perf_counter() - start:.0f} s"
            )
        candidates = [stage_best, from_unit(task, es.mean)]
        # Keep whichever of the stage's best and the final mean does better on fresh states.
        check = task.sample_initial_states(rng, settings["validation_states"])
        metrics = rollout(task, np.array(candidates), check, settings["horizon_steps"])
        cost = gait_cost(task, metrics, settings)
        best = candidates[int(np.argmin(cost))]
        log(f"stage {stage}: validation cost best {cost[0]:.3f}, mean {cost[1]:.3f}")
    return {
        "artifact_version": ARTIFACT_VERSION,
        "inputs_hash": inputs_hash(task, settings),
        "settings": settings,
        "param_names": list(PARAM_NAMES),
        "params": [float(x) for x in best],
        "validation_cost": float(cost.min()),
        "cost_history": [round(c, 4) for c in history],
        "optimisation_seconds": round(time.perf_counter() - start, 1),
    }


def load_artifact(task: Task, path: Path = ARTIFACT, strict: bool = False) -> dict[str, Any]:
    """Read the cached gait; warn (or, with ``strict``, raise) when its inputs changed."""
    if not path.is_file():
        raise RobotError(
            f"no cached walker gait at {path}; build it with python -m controllers.walker_gait "
            "--rebuild"
        )
    art = json.loads(path.read_text())
    if art.get("artifact_version") != ARTIFACT_VERSION or art.get("param_names") != list(
        PARAM_NAMES
    ):
        raise RobotError(f"{path} is from another version of the gait controller; rebuild it")
    expected = inputs_hash(task, DEFAULT_SETTINGS)
    if art["inputs_hash"] != expected:
        msg = (
            f"{path} was optimised for other inputs (hash {art['inputs_hash']}, now {expected}:"
            " walker.xml, the optimisation settings or the controller changed); rebuild it with"
            " python -m controllers.walker_gait --rebuild"
        )
        if strict:
            raise RobotError(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    return art


class WalkerGait(Demonstrator):
    """SIMBICON walking with CMA-ES-optimised parameters and model feed-forward.

    Parameters
    ----------
    task
        The walker task.
    artifact
        Path of the cached gait (default ``controllers/artifacts/walker_gait.json``).
    strict
        Refuse an artifact whose input hash does not match (default: warn).
    """

    name = "gait"
    robots = ("walker",)
    description = "SIMBICON walking, parameters optimised by CMA-ES on the model"

    def __init__(self, task: Task, artifact: str | Path | None = None, strict: bool = False):
        super().__init__(task)
        self.artifact_path = Path(artifact) if artifact else ARTIFACT
        self.artifact = load_artifact(task, self.artifact_path, strict)
        self.values = np.asarray(self.artifact["params"], dtype=np.float64)
        self.gait = Simbicon(task, self.values)
        self._batch: int | None = None

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        state = np.atleast_2d(state)
        self.gait.reset(state)
        self._batch = len(state)

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        state = np.atleast_2d(np.asarray(state, dtype=np.float64))
        if self._batch != len(state):
            self.reset(observation, state)
        return self.gait.act(state)

    def params(self) -> dict[str, Any]:
        return {
            "artifact": str(self.artifact_path),
            "inputs_hash": self.artifact["inputs_hash"],
            **dict(zip(PARAM_NAMES, self.artifact["params"], strict=True)),
        }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rebuild", action="store_true", help="re-run the optimisation")
    parser.add_argument("--out", type=Path, default=ARTIFACT)
    args = parser.parse_args(argv)
    from robots.walker.task import Walker

    task = Walker()
    if not args.rebuild:
        art = load_artifact(task, args.out)
        print(json.dumps(art, indent=1))
        return 0
    art = optimise(task, log=lambda m: print(m, flush=True))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(art, indent=1) + "\n")
    print(f"wrote {args.out} ({art['optimisation_seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
