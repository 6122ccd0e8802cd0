"""Rendering: ``render_mode="rgb_array"`` on every MuJoCo robot, and ``rpcl eval --video``."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import rpcl  # noqa: F401  (registers the environments)
from robots import testing
from rpcl import envs, rendering
from tests.helpers import PLUGIN_ROBOT

NO_GL = rendering.rendering_problem()
needs_gl = pytest.mark.skipif(NO_GL is not None, reason=f"no GL backend here: {NO_GL}")


@pytest.fixture
def small_frames(monkeypatch: pytest.MonkeyPatch) -> None:
    """Frames of 96 x 128 pixels: a software renderer takes ~40 ms for a full-size one."""
    monkeypatch.setattr(rendering, "RENDER_SIZE", (96, 128))


@needs_gl
@pytest.mark.parametrize(
    "env_id", ["rpcl/CartPole-v0", "rpcl/Walker-v0", "rpcl/Crazyflie-thrust-v0"]
)
def test_rgb_array_frames_show_the_robot(env_id: str, small_frames: None) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        first = env.render()
        assert first.shape == (96, 128, 3) and first.dtype == np.uint8
        assert first.std() > 5  # not a blank image: the robot is drawn
        for _ in range(5):
            env.step(env.action_space.sample())
        assert env.render().shape == first.shape
        assert env.metadata["render_fps"] == round(1 / env.unwrapped.task.control_period)
    finally:
        env.close()


@needs_gl
def test_the_camera_follows_a_walking_robot(small_frames: None) -> None:
    from robots import load_task

    task = load_task("walker")
    camera = rendering.default_camera(task)
    import mujoco

    assert camera.type == mujoco.mjtCamera.mjCAMERA_TRACKING and camera.trackbodyid == 1
    assert rendering.default_camera(load_task("cartpole")).type == mujoco.mjtCamera.mjCAMERA_FREE


def test_render_modes_are_checked() -> None:
    with pytest.raises(ValueError, match="render_mode must be one of"):
        envs.RobotEnv("cartpole", render_mode="ascii")
    with pytest.raises(ValueError, match="not a MuJoCo robot"):
        envs.RobotEnv("mountaincar", render_mode="human")


def test_human_mode_needs_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(rendering.RenderingUnavailableError, match="needs a display"):
        envs.RobotEnv("cartpole", render_mode="human")


@needs_gl
def test_eval_video_writes_one_mp4_per_episode(tmp_path: Path, run_cli, small_frames) -> None:
    import imageio.v2 as imageio

    with testing.temporary_distribution(PLUGIN_ROBOT, tmp_path / "site"):
        out = tmp_path / "videos"
        rc, stdout, err = run_cli(
            "eval", "double-pendulum", "--policy", "lqr", "--episodes", "2", "--video", out
        )
        assert rc == 0, err
    files = sorted(out.glob("*.mp4"))
    assert [f.name for f in files] == [
        "double-pendulum-lqr-0000.mp4",
        "double-pendulum-lqr-0001.mp4",
    ]
    reader = imageio.get_reader(files[0])
    assert reader.get_meta_data()["fps"] == pytest.approx(50.0)
    assert reader.count_frames() == 301  # s_0 .. s_300: every control step of the episode
    assert reader.get_data(0).shape == (96, 128, 3)
    assert "2 MP4" in stdout


def test_eval_video_into_an_unwritable_place_is_a_clear_error(tmp_path: Path, run_cli) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    rc, _, err = run_cli(
        "eval", "cartpole", "--policy", "lqr", "--episodes", "1", "--video", blocker / "videos"
    )
    assert rc == 2 and "--video" in err and "cannot write there" in err


def test_eval_video_without_a_gl_backend_is_a_clear_error(
    tmp_path: Path, run_cli, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(rendering._GL_STATUS, "status", "no OpenGL backend can render here (test)")
    rc, out, err = run_cli(
        "eval", "cartpole", "--policy", "lqr", "--episodes", "1", "--video", tmp_path / "v"
    )
    assert rc == 2 and "no OpenGL backend" in err and out == ""


def test_eval_video_of_mountaincar_is_drawn_without_a_display(
    tmp_path: Path, run_cli, monkeypatch: pytest.MonkeyPatch
) -> None:
    import imageio.v2 as imageio

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, out, err = run_cli(
        "eval", "mountaincar", "--policy", "energy", "--episodes", "1", "--video", tmp_path
    )
    assert rc == 0, err
    [video] = tmp_path.glob("*.mp4")
    reader = imageio.get_reader(video)
    frame = reader.get_data(0)
    assert frame.shape == (*rendering.RENDER_SIZE, 3) and frame.std() > 5
    assert reader.count_frames() > 1 and "1 MP4" in out


def test_mountaincar_rgb_array_is_gymnasiums_picture(monkeypatch: pytest.MonkeyPatch) -> None:
    from gymnasium.envs.classic_control.mountain_car import MountainCarEnv

    monkeypatch.delenv("DISPLAY", raising=False)
    env = gym.make("rpcl/MountainCar-v0", render_mode="rgb_array")
    theirs = MountainCarEnv(render_mode="rgb_array")
    try:
        env.reset(options={"initial_state": [-0.5, 0.01]})
        assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]  # no 'human' headless
        theirs.screen_width, theirs.screen_height = rendering.RENDER_SIZE[::-1]
        theirs.reset()
        theirs.state = np.array([-0.5, 0.01])
        np.testing.assert_array_equal(env.render(), theirs.render())
    finally:
        env.close()
        theirs.close()


def test_a_robot_with_neither_mjcf_nor_renderer_is_a_clear_error(tmp_path: Path) -> None:
    from robots import Task
    from robots.mountaincar.task import MountainCar

    class Undrawable(MountainCar):
        state_renderer = Task.state_renderer

    task = Undrawable()
    assert rendering.render_modes(task) == []  # gymnasium's check_env then draws nothing
    with pytest.raises(ValueError, match="no MJCF to render and no state_renderer"):
        rendering.make_renderer(task)
    env = envs.RobotEnv(task)
    assert env.metadata["render_modes"] == []
