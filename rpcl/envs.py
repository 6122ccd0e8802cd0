"""A gymnasium environment over any registered robot task, and rendering of MuJoCo robots.

``gymnasium.make("rpcl/CartPole-v0")`` (and ``rpcl/CartPole-continuous-v0`` etc.) is this
class with one simulator copy. ``reset(options={"initial_state": s})`` starts from a given
full state, which is how every method is run from the same initial states.

The termination-free versions (``rpcl/CartPole-absorbing-v0`` ...) never terminate: after a
terminal event the state is held (absorbing), each further step returns the task's
``absorbing_reward`` and ``info["absorbed"] = True``, and the episode is truncated at the
time limit.

Rendering: ``gymnasium.make("rpcl/Walker-v0", render_mode="rgb_array")`` returns frames from
``render()``, drawn by MuJoCo's own renderer (``mujoco.Renderer``) from the robot's MJCF;
headless it needs MuJoCo's EGL backend (``MUJOCO_GL=egl``, which ``import robots`` sets where
no display exists). ``render_mode="human"`` opens MuJoCo's passive viewer and needs a
display. :class:`StateRenderer` draws any state of a robot (the video of ``rpcl eval
--video`` replays recorded trajectories through it).

The camera: the task's ``render_camera`` attribute where it sets one (the name of a camera in
its MJCF, or a dict of ``lookat``, ``distance``, ``azimuth``, ``elevation`` and
``track_body``), else a camera looking at the model from the side (``-y``) at its centre,
from a distance fitted to its size (``model.stat``); for a robot whose root body slides or
floats along ``x`` (the walker) the camera follows that body.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np

from robots import ABSORBING_SUFFIX, RobotError, Task, load_task, robot_classes

RENDER_SIZE = (480, 640)  # (height, width) of rendered frames: MP4 needs multiples of 16


class RenderingUnavailableError(RobotError):
    """No OpenGL backend can render here (exit code 2 from ``rpcl``)."""


_GL_STATUS: dict[str, str | None] = {}


def rendering_available() -> bool:
    """Whether MuJoCo can render off-screen in this process (probed once)."""
    return rendering_problem() is None


def rendering_problem() -> str | None:
    """Why MuJoCo cannot render here, or ``None`` if it can (probed once per process)."""
    if "status" not in _GL_STATUS:
        import mujoco

        try:
            model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
            with mujoco.Renderer(model, 16, 16) as renderer:
                renderer.render()
            _GL_STATUS["status"] = None
        except Exception as exc:
            backend = os.environ.get("MUJOCO_GL") or "MuJoCo's default (GLFW)"
            _GL_STATUS["status"] = (
                f"no OpenGL backend can render here (MUJOCO_GL={backend}: "
                f"{type(exc).__name__}: {str(exc).strip()[:200]}); headless machines need "
                "EGL: set MUJOCO_GL=egl before Python imports mujoco, with an EGL driver "
                "installed (e.g. Debian's libegl1 and libgl1-mesa-dri)"
            )
    return _GL_STATUS["status"]


def default_camera(task: Task) -> Any:
    """The camera a robot is drawn with (see the module docstring), a ``mujoco.MjvCamera``."""
    import mujoco

    model = _mujoco_model(task)
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    cam.azimuth, cam.elevation = 90.0, -10.0
    cam.distance = 2.0 * float(model.stat.extent)
    stated = getattr(task, "render_camera", None)
    if isinstance(stated, str):
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        try:
            cam.fixedcamid = model.camera(stated).id
        except KeyError:
            raise RobotError(
                f"{task.name}: render_camera {stated!r} is not a camera of its MJCF"
            ) from None
        return cam
    track = None
    if model.nbody > 1 and model.body_jntnum[1] > 0:
        jnt = model.body_jntadr[1]
        kind = model.jnt_type[jnt]
        free = kind == mujoco.mjtJoint.mjJNT_FREE
        if free or (kind == mujoco.mjtJoint.mjJNT_SLIDE and model.body_jntnum[1] > 1):
            track = 1  # a floating or planar root: follow it, from a distance fitted to it
            cam.distance = max(0.4, 2.5 * _robot_radius(model))
        elif kind == mujoco.mjtJoint.mjJNT_SLIDE and abs(model.jnt_axis[jnt][0]) > 0.5:
            cam.distance = max(cam.distance, 1.2 * float(model.stat.extent) + 3.0)  # the track
    if isinstance(stated, dict):
        for key in ("distance", "azimuth", "elevation"):
            if key in stated:
                setattr(cam, key, float(stated[key]))
        if "lookat" in stated:
            cam.lookat[:] = stated["lookat"]
        if "track_body" in stated:
            track = model.body(stated["track_body"]).id if stated["track_body"] else None
    if track is not None:
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = track
    return cam


def _robot_radius(model: Any) -> float:
    """Radius of the robot's geoms about its root body at the reference pose (m)."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    robot = model.geom_bodyid != 0
    if not robot.any():
        return float(model.stat.extent)
    offsets = np.linalg.norm(data.geom_xpos[robot] - data.xpos[1], axis=1)
    return float(np.max(offsets + model.geom_rbound[robot]))


def _mujoco_model(task: Task) -> Any:
    import mujoco

    model = getattr(task, "model", None)
    if not isinstance(model, mujoco.MjModel):
        raise RobotError(f"{task.task_id} is not a MuJoCo robot: it has no MJCF to render")
    return model


class StateRenderer:
    """Draws states of a MuJoCo robot: ``frame(state)`` -> ``(H, W, 3)`` ``uint8`` image.

    Raises :class:`RenderingUnavailableError` where no GL backend exists and
    :class:`robots.RobotError` for a robot without an MJCF.
    """

    def __init__(self, task: Task, height: int | None = None, width: int | None = None):
        import mujoco

        height = RENDER_SIZE[0] if height is None else height
        width = RENDER_SIZE[1] if width is None else width
        self.task = task
        self.model = _mujoco_model(task)
        problem = rendering_problem()
        if problem is not None:
            raise RenderingUnavailableError(problem)
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        if self.model.nlight == 0:  # a model without lights: a brighter headlight
            self.model.vis.headlight.ambient[:] = 0.4
            self.model.vis.headlight.diffuse[:] = 0.7
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.camera = default_camera(task)

    def frame(self, state: np.ndarray, data: Any = None) -> np.ndarray:
        """The image of one full state (or of ``data`` as it is, when given)."""
        import mujoco

        if data is None:
            data = self.data
            nq = self.model.nq
            data.qpos[:], data.qvel[:] = state[:nq], state[nq:]
            mujoco.mj_forward(self.model, data)
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


class RobotEnv(gym.Env):
    """One copy of a robot task as a ``gymnasium.Env``.

    Parameters
    ----------
    task
        A task id (``"cartpole"``, ``"cartpole-continuous"``) or a built :class:`robots.Task`.
    render_mode
        ``None``, ``"rgb_array"`` (``render()`` returns an ``(H, W, 3)`` image) or ``"human"``
        (MuJoCo's viewer window; needs a display). MuJoCo robots only.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}  # noqa: RUF012

    def __init__(self, task: str | Task, render_mode: str | None = None) -> None:
        self.task = load_task(task) if isinstance(task, str) else task
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise RobotError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.task.control_period)}
        self._renderer: StateRenderer | None = None
        self._viewer: Any = None
        if render_mode == "rgb_array":
            self._renderer = StateRenderer(self.task)
        elif render_mode == "human":
            _mujoco_model(self.task)
            if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                raise RenderingUnavailableError(
                    "render_mode='human' needs a display (DISPLAY is not set); use "
                    "render_mode='rgb_array' headless"
                )
        spec = self.task.action_spec
        if spec.discrete:
            self.action_space = gym.spaces.Discrete(spec.n)
        else:
            self.action_space = gym.spaces.Box(
                np.array(spec.low, dtype=np.float32), np.array(spec.high, dtype=np.float32)
            )
        n = self.task.observation_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.sim = self.task.make_simulator(1)
        self.steps = 0
        self.absorbed = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options and options.get("initial_state") is not None:
            state = self.task.check_states(options["initial_state"])
            if len(state) != 1:
                raise ValueError(f"initial_state must be one state, got {len(state)}")
        else:
            state = self.task.sample_initial_states(self.np_random, 1)
        self.sim.set_state(state)
        self.steps = 0
        self.absorbed = False
        return self._observation(), {"state": state[0].copy()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        act = self.task.check_action(action, 1)
        self.steps += 1
        if self.absorbed:  # termination-free version: the terminal state is held
            truncated = self.steps >= self.task.time_limit
            info = {"score": 0.0, "failed": False, "reached": False, "absorbed": True}
            return self._observation(), float(self.task.absorbing_reward), False, truncated, info
        result = self.task.step(self.sim, act)
        ended = bool(result.failed[0] or result.reached[0])
        self.absorbed = ended and self.task.absorbing
        terminated = ended and not self.task.absorbing
        truncated = not terminated and self.steps >= self.task.time_limit
        info = {
            "score": float(result.score[0]),
            "failed": bool(result.failed[0]),
            "reached": bool(result.reached[0]),
            "absorbed": self.absorbed,
        }
        return self._observation(), float(result.reward[0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (``rgb_array``), or an update of the viewer window (``human``)."""
        if self.render_mode == "rgb_array":
            return self._renderer.frame(None, data=self.sim.data)
        if self.render_mode == "human":
            if self._viewer is None:
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
            self._viewer.sync()
            return None
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        super().close()

    def _observation(self) -> np.ndarray:
        return self.task.observe(self.sim.get_state())[0].astype(np.float64)


def register_envs() -> list[str]:
    """Register ``rpcl/<Robot>[-variant][-version][-absorbing]-v0`` for every robot, variant,
    reward version and termination-free version; return the ids."""
    ids = []
    for name, cls in robot_classes().items():
        for variant in cls.actions:
            suffix = "" if variant == next(iter(cls.actions)) else f"-{variant}"
            rewards = [suffix, *(f"{suffix}-{v}" for v in cls.versions)]
            absorbing = [s + ABSORBING_SUFFIX for s in rewards] if cls.supports_absorbing else []
            for version in rewards + absorbing:
                env_id = f"rpcl/{cls.env_name}{version}-v0"
                if env_id not in gym.registry:
                    gym.register(
                        env_id,
                        entry_point=RobotEnv,
                        kwargs={"task": f"{name}{version}"},
                        disable_env_checker=False,
                    )
                ids.append(env_id)
    return ids
