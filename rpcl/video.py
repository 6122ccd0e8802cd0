"""Videos of recorded episodes: one MP4 per episode, every control step a frame.

``rpcl eval --video DIR`` checks the directory and the renderer before any work
(:func:`video_renderer`) and encodes the recorded trajectories afterwards
(:func:`write_videos`), drawing each state with the task's renderer
(:func:`rpcl.rendering.make_renderer`).
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robots import Task
from rpcl.progress import Progress
from rpcl.rendering import make_renderer


class VideoUnavailableError(RuntimeError):
    """The video encoder (imageio-ffmpeg) is not installed (exit code 1 from ``rpcl``)."""


def video_renderer(task: Task, directory: str | Path) -> Any:
    """Check ``--video DIR`` before any work: a writable directory, the encoder, and a
    renderer of ``task`` (returned).

    Raises
    ------
    ValueError
        ``directory`` cannot be written.
    VideoUnavailableError
        imageio-ffmpeg is not installed.
    robots.RobotError
        The task cannot be drawn here (:func:`rpcl.rendering.make_renderer`).
    """
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".rpcl-video-check"):
            pass
    except OSError as exc:
        reason = exc.strerror or exc
        raise ValueError(f"--video {directory}: cannot write there ({reason})") from None
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise VideoUnavailableError(
            "--video needs imageio and imageio-ffmpeg (pip install imageio imageio-ffmpeg)"
        ) from None
    return make_renderer(task)


def video_paths(task: Task, directory: Path, policy: str, n: int) -> list[Path]:
    """``<task>-<policy>-<index>.mp4`` in ``directory`` for ``n`` episodes."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in Path(policy).name)
    return [directory / f"{task.task_id}-{safe}-{i:04d}.mp4" for i in range(n)]


def write_videos(
    task: Task,
    renderer: Any,
    trajectories: Sequence[np.ndarray],
    directory: Path,
    policy: str,
) -> list[Path]:
    """One MP4 per episode (:func:`video_paths`), every control step a frame, at the
    task's control rate; progress over all frames on stderr (:class:`rpcl.progress.Progress`).
    Closes ``renderer``."""
    import imageio.v2 as imageio

    fps = 1.0 / task.control_period
    paths = video_paths(task, directory, policy, len(trajectories))
    frames = sum(len(states) for states in trajectories)
    done = 0
    try:
        with Progress(f"video {task.task_id}", frames, unit="frames") as progress:
            for i, (path, states) in enumerate(zip(paths, trajectories, strict=True)):
                with imageio.get_writer(
                    path,
                    fps=fps,
                    codec="libx264",
                    quality=7,
                    macro_block_size=16,
                    ffmpeg_log_level="error",
                ) as writer:
                    for state in states:
                        writer.append_data(renderer.frame(state))
                        done += 1
                        progress.update(done, note=f"episode {i + 1}/{len(paths)}")
    finally:
        renderer.close()
    return paths
