"""Crazyflie landing, the paper's indoor drone test (Section 4.4) in simulation.

The drone starts on the floor at ``(-1.2 ± 0.1, 0.2 ± 0.1, 0)`` m and must take off, fly to the
origin and touch down inside the 0.25 m landing circle. The physics (mass, inertia, rotor
geometry, thrust range, yaw-torque ratio) is in ``model.xml``; this file holds only the task:
what is observed, how actions become rotor thrusts, where episodes start and end, the score.

Action variants
---------------
``discrete`` (default)
    The paper's seven actions, velocity set-points of :attr:`Crazyflie.speed` m/s: 0 stay,
    1 +x, 2 -x, 3 +y, 4 -y, 5 +z, 6 -z.
``continuous``
    A velocity set-point ``(vx, vy, vz)`` in m/s, each in ``[-max_speed, max_speed]``.
``thrust``
    Four rotor commands in ``[0, 1]``, fractions of each actuator's thrust range (for
    controllers that act at rotor level, such as the MPC demonstrator).

In the two velocity variants the set-point is tracked by an inner loop that runs at the
physics rate inside :meth:`Crazyflie.step` and sees the full state, as the Crazyflie's own
on-board controller does for a velocity command: a velocity P loop gives the desired thrust
vector, a geometric attitude controller on SO(3) (Lee, Leok & McClamroch 2010) gives the body
torques, and the rotor mixer (built from the MJCF actuators) turns thrust and torques into the
four rotor thrusts. Mass and inertia come from the Pinocchio model of the same MJCF.
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

from robots.base import ActionSpec, RobotError, StepResult
from robots.crazyflie import reward
from robots.crazyflie.attitude import attitude_thrusts
from robots.crazyflie.rotors import rotor_wrench_matrix
from robots.crazyflie.simulator import (
    ANGULAR_DOF,
    ANGULAR_VELOCITY,
    LINEAR_DOF,
    MODEL_XML,
    OBSERVED,
    POSITION,
    QUATERNION,
    VELOCITY,
    CrazyflieSimulator,
    X,
    Y,
    Z,
    free_joint_layout,
)
from robots.mujoco_task import (
    MujocoTask,
    compile_spec,
    load_scene,
    load_spec,
    replicate_on_one_floor,
)

# The paper's seven discrete actions as unit velocity directions (world frame).
DISCRETE_DIRECTIONS = np.array(
    [[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
    dtype=np.float64,
)
ACTION_NAMES = ("stay", "+x", "-x", "+y", "-y", "+z", "-z")


class Crazyflie(MujocoTask):
    """Take off, fly to the origin and land inside the 0.25 m circle (paper, Section 4.4).

    Score: the distance from the origin to where the episode ended, lower is better. For a
    touchdown that is the horizontal landing error; an episode that ends in the air (flew out
    of the box, tipped over, time limit) is scored by its 3-D distance to the goal, so hovering
    above the circle is never scored as a landing. Success (``reached``): touchdown after
    take-off with the horizontal position inside the circle and the drone upright.

    Environment reward: ``crazyflie`` keeps its first definition (``reward_coefficients``);
    ``crazyflie-shaped`` (``use_version("shaped")``) is the second, whose optimum is the
    earliest landing (README.md, "Environment reward versions"). Both are
    :func:`robots.crazyflie.reward.outcome`.
    """

    name = "crazyflie"
    env_name = "Crazyflie"
    description = "Crazyflie 2.x quadrotor: take off and land inside a 0.25 m circle at the origin"
    model_path = MODEL_XML
    scene_path = Path(__file__).with_name("scene.xml")  # model.xml over the floor: simulated
    frame_skip = 10  # 10 x 2 ms = 20 ms control period (50 Hz); see README.md
    required_joints = ("root",)
    required_actuators = ("m1", "m2", "m3", "m4")
    observation_names = ("x", "y", "z", "vx", "vy", "vz")
    # MuJoCo order: qpos (position, quaternion w x y z), then qvel (linear velocity in the world
    # frame, angular velocity in the body frame: MuJoCo's free-joint convention).
    state_names = (
        "x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz",
    )  # fmt: skip
    speed = 0.3  # m/s, the velocity of one discrete action (a slow indoor flight)
    max_speed = 0.5  # m/s, bound of each continuous set-point component
    actions: ClassVar[dict[str, ActionSpec]] = {
        "discrete": ActionSpec("discrete", n=7),
        "continuous": ActionSpec("continuous", low=(-0.5,) * 3, high=(0.5,) * 3),
        "thrust": ActionSpec("thrust", low=(0.0,) * 4, high=(1.0,) * 4),
    }
    time_limit = 1000  # control steps: 20 s
    survival = False
    higher_is_better = False
    score_name = "landing distance to origin (m)"
    score_cap = None
    supports_absorbing = True  # `<task>-absorbing`: see README.md

    # The environment reward (README.md, "Environment reward versions"; only AC with the environment
    # reward and the evaluation's returns see it): the coefficients of reward.outcome.
    # `crazyflie` keeps the first one: -0.01 x the distance to the goal every step, +10 for a
    # landing inside the circle, -10 for a failure.
    reward_coefficients: ClassVar[dict[str, float]] = {
        "distance_cost": 0.01, "landing_bonus": 10.0, "crash_cost": 10.0, "touchdown_cost": 10.0,
    }  # fmt: skip
    versions: ClassVar[dict[str, str]] = {
        "shaped": "environment reward: +300 a landing, -0.01 a step, a potential on the "
        "distance to a landing along a glide path; optimum: the earliest landing (README.md)",
    }
    # What each version changes in reward_coefficients.
    version_rewards: ClassVar[dict[str, dict[str, float]]] = {
        "shaped": {
            "distance_cost": 0.0,
            "time_cost": 0.01,
            "landing_bonus": 300.0,
            "shaping_gain": 5.0,
            "touchdown_cost": 0.0,
            "glide_height": 0.2,
            "glide_radius": 0.2,
            "height_weight": 2.0,
            "takeoff_weight": 0.5,
        },
    }

    def probe_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The reward diagnostics' probe box: the flight region from the start (x ≈ −1.2 m)
        to the goal, 0-1 m high, at velocities up to the set-point bound."""
        v = self.max_speed
        return np.array([-1.5, -0.5, 0.0, -v, -v, -v]), np.array([0.5, 0.5, 1.0, v, v, v])

    # Copies 10 m apart along y never meet: the flight box below is 6 m wide.
    copy_spacing = (0.0, 10.0, 0.0)

    # Task geometry (paper Section 4.4 and choices stated in README.md).
    start_center = (-1.2, 0.2)
    start_half_width = 0.1
    goal = (0.0, 0.0, 0.0)
    landing_radius = 0.25
    takeoff_height = 0.05  # m above the standing height before a contact counts as touchdown
    box_half_width = 3.0  # |x|, |y| beyond this: flew out
    box_ceiling = 2.5  # z beyond this: flew out
    max_tilt = np.deg2rad(60.0)  # body z axis further than this from vertical: tipped over

    # Inner velocity/attitude loop (task choices, not physics; see README.md).
    velocity_gain = np.array([3.0, 3.0, 4.0])  # 1/s, velocity error -> acceleration
    max_tilt_command = np.deg2rad(20.0)  # bound on the commanded tilt
    attitude_frequency = 30.0  # rad/s, natural frequency of the attitude loop
    attitude_damping = 0.8

    def __init__(self, variant: str | None = None, model_path: str | Path | None = None):
        super().__init__(variant, model_path)
        pin_model = self.pinocchio_model()
        inertia = pin_model.inertias[1]
        self.mass = float(inertia.mass)
        self.inertia = np.array(inertia.inertia)  # about the centre of mass, body frame
        self.com = np.array(inertia.lever)
        self.gravity = float(-pin_model.gravity.linear[2])
        self.mixer = rotor_wrench_matrix(self.model)  # rotor thrusts -> (F_z, tau)
        self.unmix = np.linalg.inv(self.mixer)
        self.thrust_low = self.model.actuator_ctrlrange[:, 0].copy()
        self.thrust_high = self.model.actuator_ctrlrange[:, 1].copy()
        if np.any(np.abs(self.com) > 1e-9):
            raise RobotError("the inner loop assumes the body origin is the centre of mass")
        if free_joint_layout(self.model) != (POSITION, QUATERNION, VELOCITY, ANGULAR_VELOCITY):
            raise RobotError(f"{self.model_path}: the state must begin with the free joint 'root'")

    # -- batches ------------------------------------------------------------------------
    def copy_offsets(self, batch_size: int) -> np.ndarray:
        offset = np.zeros((batch_size, self.model.nq))
        offset[:, POSITION] = np.arange(batch_size)[:, None] * np.asarray(self.copy_spacing)
        return offset

    def load_spec(self) -> mujoco.MjSpec:
        """The simulated world: ``scene.xml`` with the task's ``model_path`` as its drone."""
        return load_scene(self.scene_path, self.model_path)

    def batch_spec(self, batch_size: int) -> mujoco.MjSpec:
        """``batch_size`` drones over the scene's one floor (:func:`replicate_on_one_floor`),
        rotors driven as body forces.

        No actuators: see :class:`CrazyflieSimulator` (the ``O(B²)`` site transmission);
        their wrench is applied by :meth:`CrazyflieSimulator.apply_thrust`.
        """
        scene, drone = self.load_spec(), load_spec(self.model_path)
        for spec in (scene, drone):
            for actuator in list(spec.actuators):
                spec.delete(actuator)
        return replicate_on_one_floor(scene, drone, batch_size, self.copy_spacing, "batch_")

    def make_simulator(self, batch_size: int) -> CrazyflieSimulator:
        if batch_size == 1:
            model, single = self.model, self.model
        else:
            model, single = self.batch_model(batch_size), self._model_without_rotors
        sim = CrazyflieSimulator(model, single, batch_size, self.takeoff_height, self.model)
        sim.offset[:] = self.copy_offsets(batch_size)
        # Copy i's free-joint reference position must be exactly its offset, else states of
        # different copies would not mean the same thing.
        qpos0 = model.qpos0.reshape(batch_size, self.model.nq)
        if not np.allclose(qpos0 - self.model.qpos0, sim.offset, atol=1e-12):
            raise RobotError("replicated crazyflie copies are not where copy_offsets says")
        return sim

    @cached_property
    def _model_without_rotors(self) -> mujoco.MjModel:
        spec = self.load_spec()
        for actuator in list(spec.actuators):
            spec.delete(actuator)
        return compile_spec(spec, str(self.model_path))

    # -- initial states -----------------------------------------------------------------
    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Standing level on the floor, at rest, uniform in the paper's start square."""
        states = np.zeros((n, self.state_dim))
        w = self.start_half_width
        states[:, X] = rng.uniform(self.start_center[0] - w, self.start_center[0] + w, n)
        states[:, Y] = rng.uniform(self.start_center[1] - w, self.start_center[1] + w, n)
        states[:, QUATERNION.start] = 1.0  # identity quaternion (w, x, y, z)
        return states

    def check_states(self, states: Any) -> np.ndarray:
        arr = super().check_states(states)
        norm = np.linalg.norm(arr[:, QUATERNION], axis=1)
        if np.any(np.abs(norm - 1.0) > 1e-6):
            raise RobotError(f"{self.name}: quaternion (qw, qx, qy, qz) must have unit norm")
        return arr

    def observe(self, state: np.ndarray) -> np.ndarray:
        return state[:, OBSERVED]

    # -- control --------------------------------------------------------------------------
    def velocity_setpoint(self, action: np.ndarray) -> np.ndarray:
        """World-frame velocity set-points ``(B, 3)`` of a batch of discrete/continuous actions."""
        if self.action_spec.discrete:
            return self.speed * DISCRETE_DIRECTIONS[action]
        return np.asarray(action, dtype=np.float64).reshape(-1, 3)

    def rotor_thrusts(self, v_ref: np.ndarray, quat: np.ndarray, vel: np.ndarray,
                      omega: np.ndarray) -> np.ndarray:  # fmt: skip
        """Inner loop: rotor thrusts ``(B, 4)`` in N that track velocity set-points ``v_ref``.

        Parameters
        ----------
        v_ref, vel
            Desired and current world-frame linear velocity, ``(B, 3)``.
        quat
            Attitude quaternions ``(w, x, y, z)``, ``(B, 4)``.
        omega
            Body-frame angular velocity, ``(B, 3)``.
        """
        v_ref, vel, omega = (np.asarray(a, dtype=np.float64) for a in (v_ref, vel, omega))
        quat = np.asarray(quat, dtype=np.float64)
        thrusts = attitude_thrusts(
            *v_ref.T, *quat.T, *vel.T, *omega.T,
            self.inner_gains, self.inertia, self.unmix, self.thrust_low, self.thrust_high,
        )  # fmt: skip
        return np.stack(thrusts, axis=1)

    @cached_property
    def inner_gains(self) -> np.ndarray:
        """``(k_x, k_y, k_z, a_max, mass, gravity, min_force_z, wn², 2ζwn)`` of the inner loop.

        ``a_max = g tan(max_tilt_command)`` bounds the horizontal acceleration (the tilt);
        ``min_force_z = 0.1 m g`` keeps the commanded force pointing up.
        """
        wn, zeta = self.attitude_frequency, self.attitude_damping
        return np.array(
            [
                *self.velocity_gain,
                self.gravity * np.tan(self.max_tilt_command),
                self.mass,
                self.gravity,
                0.1 * self.mass * self.gravity,
                wn**2,
                2 * zeta * wn,
            ]
        )

    def thrust_from_action(self, action: np.ndarray) -> np.ndarray:
        """Rotor thrusts ``(B, 4)`` in N of normalised ``thrust``-variant commands."""
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(-1, 4), 0.0, 1.0)
        return self.thrust_low + u * (self.thrust_high - self.thrust_low)

    def step(self, sim: CrazyflieSimulator, action: np.ndarray) -> StepResult:
        B = sim.batch_size
        if B == 1 and sim.native and self.compiled:
            reward, _, failed, reached = self.step_one(sim, action)
            return StepResult(
                reward=np.array([reward]),
                score=np.zeros(1),
                failed=np.array([failed]),
                reached=np.array([reached]),
            )
        before, airborne = sim.get_state()[:, POSITION], sim.airborne.copy()
        tracking = self.variant != "thrust"
        if tracking:
            v_ref = self.velocity_setpoint(action)
        else:
            thrust = self.thrust_from_action(action)
        if self.compiled and not sim.native:
            touched = self._batch_period(sim, v_ref if tracking else None,
                                         None if tracking else thrust)  # fmt: skip
            return self._outcome(sim, touched, before, airborne)
        # The NumPy loop: the reference the compiled periods are tested against (fast.py).
        touched = np.zeros(B, dtype=bool)
        for _ in range(self.frame_skip):
            if tracking:  # the inner loop runs at the physics rate
                q, v = sim.qpos, sim.qvel
                thrust = self.rotor_thrusts(
                    v_ref, q[:, QUATERNION], v[:, LINEAR_DOF], v[:, ANGULAR_DOF]
                )
            sim.apply_thrust(thrust)  # a body force in a batch: re-applied each substep
            mujoco.mj_step(sim.model, sim.data)
            z = sim.qpos[:, Z] - sim.offset[:, Z]
            sim.airborne |= z > self.takeoff_height
            touched |= sim.airborne & sim.on_floor()
        return self._outcome(sim, touched, before, airborne)

    def step_one(
        self, sim: CrazyflieSimulator, action: np.ndarray
    ) -> tuple[float, float, bool, bool]:
        """:meth:`step` of the one copy through the compiled control period (fast.py)."""
        if not (sim.batch_size == 1 and sim.native and self.compiled):
            return super().step_one(sim, action)
        before, airborne = sim.flat_qpos[POSITION].tolist(), bool(sim.airborne[0])
        if self.variant == "thrust":
            sim.apply_thrust(self.thrust_from_action(action))  # the motors' ctrl, held
            touched = self._one_copy_period(sim, None)
        else:
            touched = self._one_copy_period(sim, self.velocity_setpoint(action)[0])
        qpos, qvel = sim.flat_qpos.tolist(), sim.flat_qvel.tolist()
        if not all(map(math.isfinite, qpos + qvel)):  # the batch code's nan_to_num
            r = self._outcome(sim, np.array([touched]), np.array([before]), np.array([airborne]))
            return float(r.reward[0]), 0.0, bool(r.failed[0]), bool(r.reached[0])
        reward_, failed, reached = self._compiled_outcome(
            *qpos[:7], touched, bool(sim.airborne[0]), True, *before, airborne, self.reward_rule
        )
        return float(reward_), 0.0, bool(failed), bool(reached)

    def observe_one(self, sim: CrazyflieSimulator) -> np.ndarray:
        """The one copy's ``(x, y, z, vx, vy, vz)``, read from ``qpos``/``qvel`` (offset 0)."""
        x, y, z = sim.flat_qpos[POSITION].tolist()
        vx, vy, vz = sim.flat_qvel[LINEAR_DOF].tolist()
        return np.array([[x, y, z, vx, vy, vz]])

    def _outcome(
        self, sim: CrazyflieSimulator, touched: np.ndarray, before: np.ndarray,
        airborne: np.ndarray,
    ) -> StepResult:  # fmt: skip
        """End-of-period tests of a batch and its environment reward (:func:`reward.outcome`);
        ``before`` and ``airborne`` hold the positions ``(B, 3)`` and take-off flags at the
        start of the period."""
        state = sim.get_state()
        finite = np.all(np.isfinite(state), axis=1)
        x, y, z = np.nan_to_num(state[:, POSITION]).T
        qw, qx, qy, qz = state[:, QUATERNION].T
        reward_, failed, reached = reward.outcome(
            x,
            y,
            z,
            qw,
            qx,
            qy,
            qz,
            touched,
            sim.airborne,
            finite,
            *before.T,
            airborne,
            self.reward_rule,
        )
        return StepResult(
            reward=reward_, score=np.zeros(sim.batch_size), failed=failed, reached=reached
        )

    def use_version(self, version: str) -> Crazyflie:
        super().use_version(version)
        self.__dict__.pop("reward_rule", None)  # the rule is read from the version
        return self

    @cached_property
    def reward_rule(self) -> np.ndarray:
        """The success geometry and environment reward of this version, as the vector
        :func:`reward.outcome` reads (its indices are :mod:`robots.crazyflie.reward`'s)."""
        rule = np.zeros(reward.RULE_SIZE)
        rule[[reward.GOAL_X, reward.GOAL_Y, reward.GOAL_Z]] = self.goal
        rule[reward.LANDING_RADIUS] = self.landing_radius
        rule[reward.COS_MAX_TILT] = np.cos(self.max_tilt)
        rule[reward.BOX_HALF_WIDTH] = self.box_half_width
        rule[reward.BOX_CEILING] = self.box_ceiling
        coefficients = {**self.reward_coefficients, **self.version_rewards.get(self.version, {})}
        for field, value in coefficients.items():
            rule[getattr(reward, field.upper())] = value
        return rule

    # The control period runs compiled (robots/crazyflie/fast.py), for the one copy and for a
    # batch: the same numbers as the loop in step(), without ~150 NumPy calls per substep.
    # False forces the loop.
    compiled: ClassVar[bool] = True

    @cached_property
    def contact_bounds(self) -> np.ndarray:
        """The drone's floor-contact bounds of the compiled periods (fast.contact_bounds)."""
        from robots.crazyflie import fast

        floor = int(
            np.flatnonzero((self.model.geom_bodyid == 0) & (self.model.geom_contype > 0))[0]
        )
        body = int(self.model.geom_bodyid[np.flatnonzero(self.model.geom_bodyid > 0)[0]])
        return fast.contact_bounds(self.model, body, floor)

    def _one_copy_period(self, sim: CrazyflieSimulator, v_ref: np.ndarray | None) -> np.ndarray:
        """One control period of the one copy, compiled; returns ``touched`` as ``(1,)``.

        The kernel runs the substeps and stops early only after a substep at which the
        airborne drone may touch the floor (fast.may_touch); that substep's contacts are read
        here (:meth:`CrazyflieSimulator.on_floor`), exactly as the loop in :meth:`step`.
        """
        period = self._period_kernel
        data = sim.data
        tracking = v_ref is not None
        v = np.ascontiguousarray(v_ref, dtype=np.float64) if tracking else self._no_setpoint
        airborne, touched, k = bool(sim.airborne[0]), False, 0
        while True:
            k, airborne = period(
                sim.model._address, data._address, sim.flat_qpos, sim.flat_qvel, sim.flat_ctrl,
                v, tracking, self.inner_gains, self.inertia, self.unmix,
                self.thrust_low, self.thrust_high, k, self.frame_skip,
                self.takeoff_height, self.contact_bounds, airborne,
            )  # fmt: skip
            if k >= self.frame_skip:
                break
            sim.airborne[0] = airborne
            touched = touched or bool(sim.on_floor()[0])
            k += 1
        sim.airborne[0] = airborne
        return touched

    def _batch_period(
        self, sim: CrazyflieSimulator, v_ref: np.ndarray | None, thrust: np.ndarray | None
    ) -> np.ndarray:
        """One control period of a batch, compiled; returns ``touched`` ``(B,)``.

        As :meth:`_one_copy_period`: the kernel stops only after a substep at which some
        airborne drone may touch the floor, and the contacts are read here.
        """
        B, tracking = sim.batch_size, v_ref is not None
        v = np.ascontiguousarray(v_ref, dtype=np.float64) if tracking else np.zeros((B, 3))
        u = np.zeros((B, 4)) if tracking else np.ascontiguousarray(thrust, dtype=np.float64)
        touched, k = np.zeros(B, dtype=bool), 0
        while True:
            k = self._batch_kernel(
                sim.model._address, sim.data._address, sim.qpos, sim.qvel,
                sim.data.xfrc_applied, sim.bodies, sim.offset, sim.airborne, v, u,
                tracking, self.inner_gains, self.inertia, self.unmix,
                self.thrust_low, self.thrust_high, sim.wrench, sim.com, k, self.frame_skip,
                self.takeoff_height, self.contact_bounds,
            )  # fmt: skip
            if k >= self.frame_skip:
                return touched
            touched |= sim.airborne & sim.on_floor()
            k += 1

    @cached_property
    def _period_kernel(self) -> Any:
        from robots.crazyflie import fast  # numba compiles it on first use (~1-4 s)

        return fast.kernel()

    @cached_property
    def _batch_kernel(self) -> Any:
        from robots.crazyflie import fast

        return fast.batch_kernel()

    @cached_property
    def _compiled_outcome(self) -> Any:
        from robots.crazyflie import fast

        return fast.outcome()

    _no_setpoint = np.zeros(3)

    # -- score and reporting ------------------------------------------------------------------
    def terminal_score(self, state: np.ndarray, reached: np.ndarray) -> np.ndarray:
        """Distance to the goal where the episode ended: horizontal if the drone is down."""
        pos = np.asarray(state, dtype=np.float64)[:, POSITION] - np.asarray(self.goal)
        down = pos[:, 2] <= self.takeoff_height
        height = np.where(down, 0.0, pos[:, 2])
        return np.sqrt(pos[:, 0] ** 2 + pos[:, 1] ** 2 + height**2)

    def landing_positions(self, final_states: np.ndarray) -> np.ndarray:
        """Horizontal positions ``(B, 2)`` of a batch of final states (the landing markers)."""
        return np.asarray(final_states, dtype=np.float64)[:, [X, Y]]

    def landing_summary(self, final_states: np.ndarray) -> dict[str, Any]:
        """Mean landing position and spread, as the paper reports them (Section 4.4).

        ``spread`` is the root-mean-square distance of the landing points from their mean;
        ``std_xy`` the per-axis standard deviations.
        """
        xy = self.landing_positions(final_states)
        mean = xy.mean(axis=0)
        return {
            "mean_xy": mean.tolist(),
            "std_xy": xy.std(axis=0).tolist(),
            "spread": float(np.sqrt(np.mean(np.sum((xy - mean) ** 2, axis=1)))),
            "mean_distance": float(np.hypot(xy[:, 0], xy[:, 1]).mean()),
        }

    def describe(self) -> dict[str, Any]:
        info = super().describe()
        info.update(
            start=f"uniform ({self.start_center[0]} ± {self.start_half_width}, "
            f"{self.start_center[1]} ± {self.start_half_width}, 0) m, level, at rest",
            goal=list(self.goal),
            landing_radius_m=self.landing_radius,
        )
        if self.action_spec.discrete:
            info["action_names"] = list(ACTION_NAMES)
            info["action_speed_m_s"] = self.speed
        return info
