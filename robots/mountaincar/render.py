"""MountainCar's picture: gymnasium's own drawing of the hill, the car and the flag.

gymnasium's ``MountainCarEnv.render`` draws with pygame on an off-screen surface in
``rgb_array`` mode, so no display is needed; it is used here as it is, on a state set from
outside, at the frame size asked for (the drawing scales with ``screen_width``).
"""

from __future__ import annotations

import importlib.util
import os

import numpy as np

from robots.base import RobotError

PYGAME_MISSING = (
    "drawing MountainCar needs pygame, which gymnasium's classic-control environments draw "
    'with: pip install pygame (or "gymnasium[classic-control]")'
)


class MountainCarRenderer:
    """``frame(state)`` -> ``(height, width, 3)`` ``uint8`` image of one ``(position,
    velocity)`` state, drawn by gymnasium's ``MountainCarEnv.render``.

    Raises
    ------
    RobotError
        pygame is not installed.
    """

    def __init__(self, env_class: type, height: int, width: int) -> None:
        if importlib.util.find_spec("pygame") is None:
            raise RobotError(PYGAME_MISSING)
        # pygame's display module is initialised by gymnasium's render even off-screen:
        # without a display, SDL's dummy driver keeps it from probing for one.
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        self.env = env_class(render_mode="rgb_array")
        self.env.screen_width, self.env.screen_height = width, height

    def frame(self, state: np.ndarray) -> np.ndarray:
        """The image of one state ``(position, velocity)``."""
        self.env.state = np.asarray(state, dtype=np.float64)[:2]
        return np.ascontiguousarray(self.env.render())

    def close(self) -> None:
        self.env.close()
