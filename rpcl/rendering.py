"""Drawing a robot's states: GL probing, the camera, and the renderers of ``rpcl.envs``.

MuJoCo robots are drawn by MuJoCo's own renderer (``mujoco.Renderer``) from the robot's
MJCF: :class:`StateRenderer`. Headless it needs MuJoCo's EGL backend (``MUJOCO_GL=egl``,
which ``import robots`` sets where no display exists). A task that is not drawn from an
MJCF draws itself: its :meth:`robots.Task.state_renderer` returns an object with the same
``frame(state)`` and ``close()`` (MountainCar's is gymnasium's own picture, drawn without
a display). :func:`make_renderer` picks the one a task has; :func:`render_modes` says which
``render_mode`` values work here, which is what ``rpcl.envs.RobotEnv`` lists in its
metadata (so that gymnasium's ``check_env`` passes headless).

The camera: the task's ``render_camera`` attribute where it sets one (the name of a camera in
its MJCF, or a dict of ``lookat``, ``distance``, ``azimuth``, ``elevation`` and
``track_body``), else a camera looking at the model from the side (``-y``) at its centre,
from a distance fitted to its size (``model.stat``); for a robot whose root body slides or
floats along ``x`` (the walker) the camera follows that body.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from robots import RobotError, Task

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
        raise RobotError(
            f"{task.task_id} is not a MuJoCo robot: it has no MJCF to render and no "
            "state_renderer() of its own"
        )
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


def display_available() -> bool:
    """Whether a display is there for a window (``DISPLAY`` or ``WAYLAND_DISPLAY`` set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def draws_itself(task: Task) -> bool:
    """Whether ``task`` draws its own states (:meth:`robots.Task.state_renderer`)."""
    return type(task).state_renderer is not Task.state_renderer


def make_renderer(task: Task, height: int | None = None, width: int | None = None) -> Any:
    """The renderer of ``task``'s states: its own (:meth:`robots.Task.state_renderer`) or
    MuJoCo's (:class:`StateRenderer`); ``frame(state)`` -> ``(H, W, 3)`` ``uint8`` image.

    Raises
    ------
    RenderingUnavailableError
        The task cannot be drawn here (no GL backend; its own renderer's problem).
    robots.RobotError
        A robot with neither an MJCF nor a renderer of its own.
    """
    height = RENDER_SIZE[0] if height is None else height
    width = RENDER_SIZE[1] if width is None else width
    if draws_itself(task):
        try:
            return task.state_renderer(height, width)
        except RobotError as exc:
            raise RenderingUnavailableError(str(exc)) from exc
    return StateRenderer(task, height, width)


def render_modes(task: Task) -> list[str]:
    """The ``render_mode`` values that work for ``task`` here: ``"rgb_array"`` where its
    states can be drawn (a GL backend for a MuJoCo robot; the task's own renderer), and
    ``"human"`` (MuJoCo's viewer window) for a MuJoCo robot where a display exists."""
    if draws_itself(task):
        try:
            make_renderer(task, 16, 16).close()
        except RobotError:
            return []
        return ["rgb_array"]
    if not is_mujoco(task) or rendering_problem() is not None:
        return []
    return ["rgb_array", "human"] if display_available() else ["rgb_array"]


def is_mujoco(task: Task) -> bool:
    """Whether ``task`` is a MuJoCo robot (it has a compiled ``model``)."""
    import mujoco

    return isinstance(getattr(task, "model", None), mujoco.MjModel)
