"""Figures of the paper's robot experiments: the drone's landings and learned reward
(Figs. 4 and 5) and a walker filmstrip (Fig. 6, as a stick figure from simulated states).

``python -m benchmarks.robot_figures --out DIR [--drone-run RUN] [--walker-run RUN]``
evaluates the demonstrators (and a learned checkpoint, when given) on the first
``--episodes`` states of the fixed evaluation set and writes PNG and PDF figures plus a
``landing.md`` table of mean landing positions and spreads, as the paper reports them.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.plotting import pyplot, reward_grid, save_figure
from benchmarks.tabular import markdown_table
from rpcl.evaluation import EvaluationResult, evaluate
from rpcl.files import write_atomic

DRONE_HEIGHTS = (0.01, 0.2, 0.8)  # the heights of the paper's Fig. 4


def landing_table(task: Any, results: dict[str, EvaluationResult]) -> str:
    """Markdown: mean landing position, per-axis std, spread and success per policy."""
    header = ["policy", "episodes", "success", "mean landing (x, y) m", "std (x, y) m", "spread m"]
    rows = []
    for name, res in results.items():
        s = task.landing_summary(res.final_states)
        mx, my = s["mean_xy"]
        sx, sy = s["std_xy"]
        rows.append(
            [
                name,
                res.n_episodes,
                f"{np.mean(res.success):.1%}",
                f"({mx:+.3f}, {my:+.3f})",
                f"({sx:.3f}, {sy:.3f})",
                f"{s['spread']:.3f}",
            ]
        )
    return markdown_table(header, rows) + "\n"


def landing_scatter(task: Any, results: dict[str, EvaluationResult], folder: Path) -> list[Path]:
    """Landing markers of every policy with the 0.25 m circle (the paper's Fig. 5)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    circle = plt.Circle((0, 0), task.landing_radius, fill=False, ls="--", color="k")
    ax.add_patch(circle)
    for name, res in results.items():
        xy = task.landing_positions(res.final_states)
        ax.scatter(xy[:, 0], xy[:, 1], s=10, alpha=0.6, label=name)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Landing positions (circle: 0.25 m)")
    ax.legend()
    return save_figure(fig, folder, "drone_landings")


def reward_plane_peaks(
    checkpoint: Path,
    task: Any,
    heights: tuple[float, ...] = DRONE_HEIGHTS,
    n: int = 241,
) -> list[dict[str, float]]:
    """Where the learned reward peaks on the horizontal plane at each height.

    ``g`` before its bounding tanh (the same argmax, without the ties of a saturated
    ``g``), velocities 0, on an ``n x n`` grid over the whole flight box (the task's
    ``box_half_width`` around the goal): wider than the figure, since a reward learned
    from fly-through demonstrations can peak past the goal. Returns one row per height:
    the peak's ``x``, ``y``, its raw ``g`` and its horizontal ``distance`` to the goal
    (the goal is a peak within the 0.25 m landing radius). The grid step,
    ``2 box_half_width / (n - 1)`` (2.5 cm by default), bounds the peak's error.
    """
    gx, gy = float(task.goal[0]), float(task.goal[1])
    half_width = float(task.box_half_width)
    rows = []
    for z in heights:
        spec = {
            "x": "x",
            "y": "y",
            "x_range": [gx - half_width, gx + half_width],
            "y_range": [gy - half_width, gy + half_width],
            "fixed": {"z": z},
        }
        X, Y, Z = reward_grid(checkpoint, task, spec, n=n, raw=True)
        i = np.unravel_index(int(np.argmax(Z)), Z.shape)
        x, y = float(X[i]), float(Y[i])
        rows.append(
            {"z": z, "x": x, "y": y, "g_raw": float(Z[i]), "distance": math.hypot(x - gx, y - gy)}
        )
    return rows


def peak_table(task: Any, peaks: list[dict[str, float]]) -> str:
    """Markdown: the learned reward's peak per height, and whether it is inside the circle."""
    header = ["height m", "peak (x, y) m", "g before tanh", "distance to goal m", "in circle"]
    rows = [
        [
            f"{p['z']:g}",
            f"({p['x']:+.3f}, {p['y']:+.3f})",
            f"{p['g_raw']:.3g}",
            f"{p['distance']:.3f}",
            "yes" if p["distance"] <= task.landing_radius else "no",
        ]
        for p in peaks
    ]
    return markdown_table(header, rows) + "\n"


def drone_reward_planes(checkpoint: Path, task: Any, folder: Path) -> list[Path]:
    """The learned reward over the horizontal plane at three heights (the paper's Fig. 4),
    each plane's peak (:func:`reward_plane_peaks`) marked where it lies inside the plot."""
    plt = pyplot()
    peaks = reward_plane_peaks(checkpoint, task)
    fig, axes = plt.subplots(1, len(DRONE_HEIGHTS), figsize=(4 * len(DRONE_HEIGHTS), 3.6))
    for ax, z, peak in zip(axes, DRONE_HEIGHTS, peaks, strict=True):
        spec = {
            "x": "x",
            "y": "y",
            "x_range": [-1.6, 0.4],
            "y_range": [-0.8, 0.8],
            "fixed": {"z": z},
        }
        X, Y, Z = reward_grid(checkpoint, task, spec, raw=True)
        mesh = ax.pcolormesh(X, Y, Z, shading="auto")
        ax.plot([0], [0], "w+")
        ax.plot([peak["x"]], [peak["y"]], "rx")  # outside the axes' limits where it is
        ax.set_xlim(spec["x_range"])
        ax.set_ylim(spec["y_range"])
        ax.set_title(f"height = {z} m, peak {peak['distance']:.2f} m from the goal")
        ax.set_xlabel("x (m)")
        fig.colorbar(mesh, ax=ax)
    axes[0].set_ylabel("y (m)")
    fig.suptitle("learned reward g (before the bounding tanh), velocities 0")
    return save_figure(fig, folder, "drone_reward_planes")


def walker_filmstrip(
    task: Any, trajectory: np.ndarray, folder: Path, frames: int = 6
) -> list[Path]:
    """Stick figures of the walker at evenly spaced states of one trajectory (Fig. 6)."""
    import mujoco

    plt = pyplot()
    model = task.model
    data = mujoco.MjData(model)
    picks = np.linspace(0, len(trajectory) - 1, frames).astype(int)
    fig, ax = plt.subplots(figsize=(2.2 * frames, 2.6))
    for k, i in enumerate(picks):
        data.qpos[:] = trajectory[i, : model.nq]
        mujoco.mj_kinematics(model, data)
        shift = k * 1.2 - data.qpos[0]  # lay the frames side by side
        for b in range(2, model.nbody):  # bodies below the world and its first child
            p = model.body_parentid[b]
            xs = [data.xpos[p, 0] + shift, data.xpos[b, 0] + shift]
            zs = [data.xpos[p, 2], data.xpos[b, 2]]
            ax.plot(xs, zs, "k-", lw=2)
        ax.text(k * 1.2, -0.15, f"t={i * task.control_period:.1f}s", ha="center", fontsize=8)
    ax.axhline(0, color="0.5", lw=1)
    ax.set_aspect("equal")
    ax.axis("off")
    return save_figure(fig, folder, "walker_filmstrip")


def robot_filmstrip(
    task: Any,
    episodes: dict[str, np.ndarray],
    folder: Path,
    frames: int = 6,
    size: tuple[int, int] = (180, 240),
) -> list[Path]:
    """MuJoCo-rendered frames of each policy's episode, one row per policy (same start).

    ``episodes`` maps a policy's name to its trajectory ``s_0..s_T``; each row shows
    ``frames`` evenly spaced states of it (the robot's camera,
    :func:`rpcl.rendering.default_camera`).
    Raises :class:`rpcl.rendering.RenderingUnavailableError` where no GL backend exists.
    """
    from rpcl.rendering import StateRenderer

    plt = pyplot()
    renderer = StateRenderer(task, *size)
    try:
        fig, axes = plt.subplots(
            len(episodes), frames, figsize=(1.9 * frames, 1.6 * len(episodes)), squeeze=False
        )
        for r, (label, trajectory) in enumerate(episodes.items()):
            picks = np.linspace(0, len(trajectory) - 1, frames).astype(int)
            for c, i in enumerate(picks):
                ax = axes[r, c]
                ax.imshow(renderer.frame(trajectory[i]))
                ax.set_xticks([])
                ax.set_yticks([])
                ax.set_title(f"t={i * task.control_period:.1f}s", fontsize=7)
            axes[r, 0].set_ylabel(label, fontsize=9)
        fig.suptitle(f"{task.task_id}: the same fixed initial state", fontsize=9)
    finally:
        renderer.close()
    return save_figure(fig, folder, f"{task.task_id}_filmstrip_rendered")


def rpcl_filmstrips(runs: dict[str, Path], folder: Path, frames: int = 6) -> dict[str, list[Path]]:
    """For each run directory (robot -> run), a rendered filmstrip of the run's final policy
    beside the demonstrator it learned from, both from the first fixed evaluation state.
    Robots without an MJCF are left out."""
    from controllers import load_demonstrator
    from robots import load_task
    from rpcl.checkpoint import load_policy

    written: dict[str, list[Path]] = {}
    for robot, run in runs.items():
        meta = json.loads((Path(run) / "config.json").read_text())
        task = load_task(meta["robot"])
        if getattr(task, "model_path", None) is None:
            continue
        episodes: dict[str, np.ndarray] = {}
        demonstrator = meta.get("demonstrator")
        if demonstrator:
            policy = load_demonstrator(demonstrator, task)
            res = evaluate(task, policy, 1, policy_name=demonstrator, record=True)
            episodes[demonstrator] = res.trajectories[0]
        res = evaluate(task, load_policy(Path(run), task), 1, policy_name="rpcl", record=True)
        episodes["rpcl"] = res.trajectories[0]
        written[f"{robot}_filmstrip_rendered"] = robot_filmstrip(task, episodes, folder, frames)
    return written


def make_robot_figures(
    out: Path, drone_run: Path | None = None, walker_run: Path | None = None, episodes: int = 100
) -> dict[str, Any]:
    """Write the drone and walker figures into ``out``; return what was written."""
    from controllers import load_demonstrator
    from robots import load_task, robot_classes, task_ids
    from rpcl.checkpoint import load_policy

    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Any] = {}
    if "crazyflie" in robot_classes():
        task = load_task("crazyflie")
        results = {}
        for name, tid in (("pi", "crazyflie"), ("mpc", "crazyflie-thrust")):
            if tid in task_ids():  # each demonstrator on its own action variant, same states
                variant = load_task(tid)
                results[name] = evaluate(
                    variant, load_demonstrator(name, variant), episodes, policy_name=name
                )
        if drone_run is not None:
            results["rpcl"] = evaluate(
                task, load_policy(drone_run, task), episodes, policy_name="rpcl"
            )
            checkpoint = Path(drone_run) / "checkpoint.pt"
            written["drone_reward_planes"] = drone_reward_planes(checkpoint, task, out)
            peaks = peak_table(task, reward_plane_peaks(checkpoint, task))
            write_atomic(out / "reward_peak.md", peaks)
            written["reward_peak_table"] = peaks
        written["drone_landings"] = landing_scatter(task, results, out)
        table = landing_table(task, results)
        write_atomic(out / "landing.md", table)
        written["landing_table"] = table
        written["drone_summary"] = {k: r.summary()["score_mean"] for k, r in results.items()}
    if "walker" in robot_classes() and walker_run is not None:
        task = load_task("walker")
        res = evaluate(task, load_policy(walker_run, task), 1, policy_name="rpcl", record=True)
        written["walker_filmstrip"] = walker_filmstrip(task, res.trajectories[0], out)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.robot_figures")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--drone-run", type=Path, default=None)
    parser.add_argument("--walker-run", type=Path, default=None)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args(argv)
    written = make_robot_figures(args.out, args.drone_run, args.walker_run, args.episodes)
    print(written.get("landing_table", ""))
    print(written.get("reward_peak_table", ""))
    print(
        json.dumps(
            {k: v for k, v in written.items() if not k.endswith("_table")}, default=str, indent=1
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
