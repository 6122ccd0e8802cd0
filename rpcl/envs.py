"""A gymnasium environment over any registered robot task.

``gymnasium.make("rpcl/CartPole-v0")`` (and ``rpcl/CartPole-continuous-v0`` etc.) is this
class with one simulator copy. ``reset(options={"initial_state": s})`` starts from a given
full state, which is how every method is run from the same initial states.

The termination-free versions (``rpcl/CartPole-absorbing-v0`` ...) never terminate: after a
terminal event the state is held (absorbing), each further step returns the task's
``absorbing_reward`` and ``info["absorbed"] = True``, and the episode is truncated at the
time limit.

Rendering: ``gymnasium.make("rpcl/Walker-v0", render_mode="rgb_array")`` returns frames from
``render()`` (:mod:`rpcl.rendering`: MuJoCo's renderer from the robot's MJCF, headless through
EGL; MountainCar's own picture). ``render_mode="human"`` opens MuJoCo's passive viewer and
needs a display. An environment's ``metadata["render_modes"]`` lists the modes that work
here (:func:`rpcl.rendering.render_modes`): ``"human"`` only where a display exists, nothing
where no GL backend does, so gymnasium's ``check_env`` with its defaults passes headless.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from robots import (
    ABSORBING_SUFFIX,
    RobotError,
    RobotWarning,
    Task,
    load_task,
    robot_classes,
    robot_problems,
)
from rpcl.rendering import (
    RenderingUnavailableError,
    StateRenderer,
    display_available,
    is_mujoco,
    make_renderer,
    render_modes,
)

_WARNED: dict = {}  # the registry of the left-out warning: once per process


class RobotEnv(gym.Env):
    """One copy of a robot task as a ``gymnasium.Env``.

    Parameters
    ----------
    task
        A task id (``"cartpole"``, ``"cartpole-continuous"``) or a built :class:`robots.Task`.
    render_mode
        ``None``, ``"rgb_array"`` (``render()`` returns an ``(H, W, 3)`` image) or ``"human"``
        (MuJoCo's viewer window; needs a display; MuJoCo robots only).

    The class's ``metadata`` lists every mode; an instance's lists those that work here for
    its task (:func:`rpcl.rendering.render_modes`).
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
        self.metadata = {
            "render_modes": render_modes(self.task),
            "render_fps": round(1.0 / self.task.control_period),
        }
        self._renderer: Any = None
        self._viewer: Any = None
        if render_mode == "rgb_array":
            self._renderer = make_renderer(self.task)
        elif render_mode == "human":
            if not is_mujoco(self.task):
                raise RobotError(
                    f"render_mode='human' opens MuJoCo's viewer: {self.task.task_id} is not a "
                    "MuJoCo robot; use render_mode='rgb_array'"
                )
            if not display_available():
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
        low, high = self.task.observation_bounds or ((-np.inf,) * n, (np.inf,) * n)
        self.observation_space = gym.spaces.Box(
            np.array(low, dtype=np.float64), np.array(high, dtype=np.float64), dtype=np.float64
        )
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
            if isinstance(self._renderer, StateRenderer):
                return self._renderer.frame(None, data=self.sim.data)
            return self._renderer.frame(self.sim.get_state()[0])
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
    reward version and termination-free version; return the ids.

    A robot the plug-in checks leave out is not registered; one :class:`robots.RobotWarning`
    line (once per process) names such robots and where their problems are listed, so that
    ``import rpcl`` neither fails nor repeats each problem."""
    left_out = sorted(robot_problems())
    if left_out:
        warnings.warn_explicit(
            f"{len(left_out)} registered robot(s) left out: {', '.join(left_out)}; "
            "`rpcl robots` names each problem and its fix",
            RobotWarning,
            "rpcl.robots",
            0,
            module="rpcl.envs",
            registry=_WARNED,
        )
    ids = []
    for name, cls in robot_classes(warn=False).items():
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
