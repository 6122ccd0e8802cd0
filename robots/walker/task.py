"""The planar walker of the DeepMind Control Suite, as the project's BipedalWalker analogue.

The model is dm-control's own ``suite/walker.xml`` (Tassa et al. 2018, "DeepMind Control
Suite", arXiv:1801.00690), loaded from the installed package and never copied: a torso on
x/z slides and a pitch hinge, two legs with hip, knee and ankle hinges, six torque motors
(gears 100/50/20 N·m, controls in [-1, 1]), timestep 2.5 ms. The edits this task makes to it,
in code with MuJoCo's model-editing API (:meth:`Walker.load_spec`), are visual only:

* the two textures (a 800x800 cube-map skybox and a 300x300 floor checker, 11.8 MB of texture
  memory together) are removed and the floor material keeps its colour: a batch of 1000
  copies would otherwise hold 11.8 GB of textures;
* in a batch (:meth:`Walker.batch_spec`) only the first copy keeps its floor. A MuJoCo
  plane is infinite for collision, so ``B`` floors at ``z = 0`` would give every foot ``B``
  coincident contacts and change the contact dynamics with ``B``.

Neither edit touches masses, inertias, joints, actuators or contact parameters of the robot,
so the Pinocchio model is built from the unedited file (a test checks the two engines agree).

Everything below is the *task*: the observation, the action map, the seeded initial states,
termination and the score; the physics stays in the MJCF.
"""

from __future__ import annotations

import importlib.util
import math
from functools import cached_property
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robots.base import ActionSpec, RobotError, StepResult
from robots.mujoco_task import (
    MujocoSimulator,
    MujocoTask,
    joint_addresses,
    load_spec,
    replicate_on_one_floor,
)


def dm_control_walker_xml() -> Path:
    """Path of ``walker.xml`` inside the installed dm-control package.

    Found with ``importlib.util.find_spec`` so that ``dm_control.suite`` (which imports the
    rendering stack) is not imported just to locate a file.
    """
    spec = importlib.util.find_spec("dm_control.suite")
    if spec is None or not spec.submodule_search_locations:
        raise RobotError("the walker needs the dm-control package (pip install dm-control)")
    return Path(next(iter(spec.submodule_search_locations))) / "walker.xml"


# The joints of walker.xml in its qpos order (qvel has the same order; Walker checks it):
# the state's names. Code finds a joint's place by name (Walker.qpos_of, Walker.qvel_of).
JOINTS = (
    "rootz",
    "rootx",
    "rooty",
    "right_hip",
    "right_knee",
    "right_ankle",
    "left_hip",
    "left_knee",
    "left_ankle",
)
LEG_JOINTS = JOINTS[3:]
ACTUATORS = LEG_JOINTS  # walker.xml names each motor after its joint
LEG_PARTS = ("hip", "knee", "ankle")
SIDES = ("right", "left")


class Walker(MujocoTask):
    """Walk forward (+x) as far as possible with little torque, without falling, for 25 s.

    State (18): ``qpos`` then ``qvel`` of walker.xml, in the order of ``JOINTS``: torso
    height offset ``rootz`` (torso height minus its 1.3 m reference), ``rootx``, torso pitch
    ``rooty`` (positive leaning forward), then right hip, knee, ankle and left hip, knee,
    ankle angles (hip positive swings the leg forward; knee in [-150°, 0], 0 straight).

    Observation (17): ``torso_height`` [m], ``torso_pitch`` [rad], ``torso_vx``,
    ``torso_vz`` [m/s], ``torso_pitch_rate`` [rad/s], the six leg joint angles [rad], the six
    leg joint velocities [rad/s]. The forward position ``x`` is left out (the task is
    invariant to it), as BipedalWalker's 24 features leave it out; the reward net's input
    is then observation + action = 17 + 6 = 23 (BipedalWalker: 24 + 4).

    Action ``continuous`` (6): motor controls in [-1, 1] (right hip, knee, ankle, left hip,
    knee, ankle), i.e. torques of up to 100, 50, 20 N·m (the model's gears).

    Control period: 10 physics steps of 2.5 ms = 25 ms, dm-control's walker control period.
    Episodes last 1000 control steps (25 s).

    Initial states: the model's reference pose (upright, both legs straight, feet flat on
    the floor) with independent uniform perturbations, all seeded: torso pitch, hips and
    ankles in ±0.05 rad, knees in [-0.1, 0] rad (0 is the knee's limit), every velocity in
    ±0.05 (m/s or rad/s); ``rootx = 0`` and ``rootz`` is then set so that the lowest point
    of the robot just touches the floor (no initial penetration, no drop).

    Failure: the torso centre drops below ``min_height`` = 0.9 m (1.3 m standing), or
    ``|pitch|`` exceeds ``max_pitch`` = 0.8 rad, or the state becomes non-finite.

    Score (and environment reward) per control step: forward progress of the torso
    ``Δx`` [m] minus ``effort_weight * Σ a_i² * control_period`` with ``effort_weight`` =
    0.2 m/s per unit of squared normalised torque. An episode's score is then forward
    distance [m] minus the effort cost [m]; success is lasting 1000 steps without falling.

    Environment-reward version ``walker-fallcost`` (the same robot, actions, score and
    initial states): the step that falls also pays ``-fall_cost`` = −100 (BipedalWalker's
    charge for a fall), so diving forward is no longer the best a short episode can do. Its
    optimum: a run that does not fall earns its score; one that falls earns its score minus
    100, so the best run is the best non-falling run unless some falling run scores over
    100 m more within 25 s (a sustained > 4 m/s; the ``gait`` demonstrator walks ~15 m). Only
    the environment-reward rows use it; RPCL never sees either reward, and every method is
    ranked by the score.

    Termination-free version ``walker-absorbing`` (and ``walker-fallcost-absorbing``): a fall
    holds the fallen walker in its state until step 1000, earning that state's reward (a
    learned g(s_T); the environment's 0: no progress, no effort). Under the standard rule a
    learned reward that is negative on the learner's states makes falling at once its
    optimum, and a positive one is a survival bonus; held, a fall keeps g(s_T) for the rest of
    the horizon, so only g's shape can make falling worse than walking. The score is the
    standard task's.
    """

    name = "walker"
    env_name = "Walker"
    description = "dm-control planar walker: forward distance minus effort in 25 s, no fall"
    model_path = dm_control_walker_xml()
    frame_skip = 10  # 10 x 2.5 ms = 25 ms, dm-control walker's control period
    required_joints = JOINTS
    required_actuators = ACTUATORS
    state_names = tuple(f"q_{j}" for j in JOINTS) + tuple(f"v_{j}" for j in JOINTS)
    observation_names = (
        "torso_height",
        "torso_pitch",
        "torso_vx",
        "torso_vz",
        "torso_pitch_rate",
        *(f"{j}_angle" for j in LEG_JOINTS),
        *(f"{j}_velocity" for j in LEG_JOINTS),
    )
    actions = {  # noqa: RUF012
        "continuous": ActionSpec("continuous", low=(-1.0,) * 6, high=(1.0,) * 6),
    }
    versions = {"fallcost": "the environment reward charges a fall 100 (the score unchanged)"}  # noqa: RUF012
    supports_absorbing = True  # `<task>-absorbing`: see README.md
    time_limit = 1000
    survival = True
    higher_is_better = True
    score_name = "forward distance minus effort (m)"
    # Copies in a batch sit 2 m apart along y. The robot's geoms have conaffinity 0, so
    # copies could not collide anyway; the spacing keeps their bounding boxes apart (cheaper
    # broad phase) and the picture readable. Offsets along y are perpendicular to both root
    # slides (x, z) and parallel to the pitch axis, so qpos needs no per-copy offset.
    copy_spacing = (0.0, 2.0, 0.0)

    min_height = 0.9  # m, torso centre; 1.3 m when standing
    max_pitch = 0.8  # rad
    effort_weight = 0.2  # m/s per unit of Σ a² (normalised torques)
    fall_cost = 100.0  # the fallcost version's charge for a fall (BipedalWalker's 100)
    perturbation = 0.05  # half-width of the uniform initial perturbations
    knee_perturbation = 0.1  # knees start in [-0.1, 0] rad

    def __init__(self, variant: str | None = None, model_path: str | Path | None = None):
        super().__init__(variant, model_path)
        addresses = {j: joint_addresses(self.model, j) for j in JOINTS}
        #: qpos address (and index in the state) of each joint, by name
        self.qpos_of = {j: q.start for j, (q, _) in addresses.items()}
        #: qvel address of each joint (its index in the state is ``nq +`` it)
        self.qvel_of = {j: v.start for j, (_, v) in addresses.items()}
        if list(self.qpos_of.values()) != list(range(self.model.nq)) or list(
            self.qvel_of.values()
        ) != list(range(self.model.nv)):
            raise RobotError(f"{self.model_path}: the joints are not in the order {JOINTS}")
        #: qpos addresses of (hip, knee, ankle), right leg then left: shape (2, 3)
        self.legs = np.array([[self.qpos_of[f"{s}_{p}"] for p in LEG_PARTS] for s in SIDES])
        self.height, self.x, self.pitch = (self.qpos_of[j] for j in ("rootz", "rootx", "rooty"))
        leg_v = [self.model.nq + self.qvel_of[j] for j in LEG_JOINTS]
        root_v = [self.model.nq + self.qvel_of[j] for j in ("rootx", "rootz", "rooty")]
        self._observed_velocities = np.array(root_v)  # torso vx, vz, pitch rate
        self._legs_q = np.array([self.qpos_of[j] for j in LEG_JOINTS])
        self._legs_v = np.array(leg_v)

    # -- model ------------------------------------------------------------------------
    def load_spec(self) -> mujoco.MjSpec:
        """walker.xml without its textures (visual only; 11.8 MB per copy otherwise)."""
        spec = load_spec(self.model_path)
        for material in spec.materials:
            material.textures = [""] * len(material.textures)
        for texture in list(spec.textures):
            spec.delete(texture)
        return spec

    @cached_property
    def torso_reference_height(self) -> float:
        """Height of the torso frame at ``rootz = 0`` (1.3 m in walker.xml)."""
        return float(self.model.body("torso").pos[2])

    def batch_spec(self, batch_size: int) -> mujoco.MjSpec:
        """``batch_size`` walkers sharing the first one's floor (:func:`replicate_on_one_floor`):
        walker.xml is dm-control's file, robot and floor in one, so the copies drop its floor
        geom."""
        robot = self.load_spec()
        robot.delete(robot.geom("floor"))
        return replicate_on_one_floor(
            self.load_spec(), robot, batch_size, self.copy_spacing, prefix="robots_"
        )

    def pinocchio_model(self) -> Any:
        """Pinocchio's model of the unedited walker.xml: :meth:`load_spec` edits visuals only."""
        return super().pinocchio_model()

    # -- initial states ---------------------------------------------------------------
    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        w, wk = self.perturbation, self.knee_perturbation
        qpos = np.zeros((n, self.model.nq))
        qpos[:, self.pitch] = rng.uniform(-w, w, n)
        for hip, knee, ankle in self.legs:
            qpos[:, hip] = rng.uniform(-w, w, n)
            qpos[:, knee] = rng.uniform(-wk, 0.0, n)
            qpos[:, ankle] = rng.uniform(-w, w, n)
        qvel = rng.uniform(-w, w, (n, self.model.nv))
        qpos[:, self.height] = -self.lowest_point(qpos)
        return np.concatenate([qpos, qvel], axis=1)

    def lowest_point(self, qpos: np.ndarray) -> np.ndarray:
        """Lowest z of the robot's capsules at each ``qpos`` row (floor at z = 0)."""
        data, robot, half_length, radius = self._capsules
        low = np.empty(len(qpos))
        for i, row in enumerate(qpos):
            data.qpos[:] = row
            mujoco.mj_kinematics(self.model, data)
            # A capsule's lowest point: its centre, less the half-length along its axis's
            # vertical component (xmat[2, 2]) and the radius.
            z = data.geom_xpos[robot, 2] - np.abs(data.geom_xmat[robot, 8]) * half_length - radius
            low[i] = z.min()
        return low

    @cached_property
    def _capsules(self) -> tuple[mujoco.MjData, np.ndarray, np.ndarray, np.ndarray]:
        """What :meth:`lowest_point` reads, made once per task: a scratch MjData
        (mj_kinematics reads only qpos), the robot's geoms, their half-lengths and radii.
        A reset of one copy drew its state through ~1.5 ms of a new MjData and per-geom
        Python before."""
        m = self.model
        robot = np.flatnonzero(m.geom_bodyid != 0)
        return mujoco.MjData(m), robot, m.geom_size[robot, 1].copy(), m.geom_size[robot, 0].copy()

    # -- observation, step --------------------------------------------------------------
    def observe(self, state: np.ndarray) -> np.ndarray:
        state = np.asarray(state, dtype=np.float64).reshape(-1, self.state_dim)
        return np.concatenate(
            [
                state[:, [self.height]] + self.torso_reference_height,
                state[:, [self.pitch]],
                state[:, self._observed_velocities],
                state[:, self._legs_q],
                state[:, self._legs_v],
            ],
            axis=1,
        )

    def fails(self, height: Any, pitch: Any, diverged: Any) -> Any:
        """The failure rule, on one copy's floats or a batch's arrays (the class docstring
        gives the limits): the torso below ``min_height`` (``height`` is ``rootz``, its
        offset from :attr:`torso_reference_height`), pitched beyond ``max_pitch``, or the
        state no longer finite (``diverged``)."""
        return (
            (height + self.torso_reference_height < self.min_height)
            | (abs(pitch) > self.max_pitch)
            | diverged
        )

    def fallen(self, state: np.ndarray) -> np.ndarray:
        """:meth:`fails` on a batch of states, shape ``(B,)``."""
        diverged = ~np.all(np.isfinite(state), axis=1)
        return self.fails(state[:, self.height], state[:, self.pitch], diverged)

    def step_one(self, sim: MujocoSimulator, action: np.ndarray) -> tuple[float, float, bool, bool]:
        """:meth:`step` of one copy (training roll-outs): the same score and failure rule
        (:meth:`fails`) on floats, without the batch's state copy and :class:`StepResult`."""
        if sim.batch_size != 1:
            return super().step_one(sim, action)
        action = np.asarray(action, dtype=np.float64).reshape(1, 6)
        x_before = sim.qpos[0, self.x]
        sim.advance(action, self.frame_skip)
        qpos, qvel = sim.qpos.tolist()[0], sim.qvel.tolist()[0]
        effort = self.effort_weight * np.sum(action**2, axis=1)[0] * self.control_period
        score = float((qpos[self.x] - x_before) - effort)
        diverged = not all(map(math.isfinite, qpos + qvel))
        failed = self.fails(qpos[self.height], qpos[self.pitch], diverged)
        score = score if math.isfinite(score) else 0.0
        return float(self.env_reward(score, failed)), score, failed, False

    def observe_one(self, sim: MujocoSimulator) -> np.ndarray:
        """:meth:`observe` of the one copy from ``qpos``/``qvel`` (its offset is zero)."""
        q, v = sim.qpos[0], sim.qvel[0]
        nq = self.model.nq
        return np.array(
            [
                [
                    float(q[self.height]) + self.torso_reference_height,
                    q[self.pitch],
                    *v[self._observed_velocities - nq],
                    *q[self._legs_q],
                    *v[self._legs_v - nq],
                ]
            ]
        )

    def step(self, sim: MujocoSimulator, action: np.ndarray) -> StepResult:
        action = np.asarray(action, dtype=np.float64).reshape(sim.batch_size, 6)
        x_before = sim.qpos[:, self.x].copy()
        sim.advance(action, self.frame_skip)
        progress = sim.qpos[:, self.x] - x_before
        score = progress - self.effort_weight * np.sum(action**2, axis=1) * self.control_period
        failed = self.fallen(sim.get_state())
        score = np.where(np.isfinite(score), score, 0.0)
        return StepResult(
            reward=self.env_reward(score, failed),
            score=score,
            failed=failed,
            reached=np.zeros_like(failed),
        )

    def env_reward(self, score: float | np.ndarray, failed: bool | np.ndarray):
        """The environment reward of a step (one copy's floats or a batch's arrays): its
        score, less ``fall_cost`` on the step that falls under the ``fallcost`` version."""
        return score - self.fall_cost * failed if self.version == "fallcost" else score
