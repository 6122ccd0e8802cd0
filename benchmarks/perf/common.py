"""What every perf section shares: the targets, a wall/CPU clock, a table row, the
raw simulator limit."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]  # the repository (holds robots/, rpcl/)
SECTIONS = ("eval", "training", "throughput", "hot_path", "control", "suite", "memory")

# Targets of the harness's own speed.
EVAL_WALL_TARGET_S = 1.5  # cart-pole: 1000 initial states x up to 1000 steps, LQR included
TRAIN_EPISODES_TARGET = 5000
TRAIN_WALL_TARGET_S = 60.0  # 5000 cart-pole RPCL episodes on one core
MPC_SOLVE_TARGET_MS = 2.0
# Training throughput targets: every training control step (the learner's
# and the demonstrator's) against raw one-copy physics, and the paper's budgets in time.
THROUGHPUT_TARGET = 0.25  # of raw one-copy mj_step throughput, crazyflie and walker
PAPER_RUNS = {  # robot: (demonstrator, the paper's E, overrides, wall target in s)
    "crazyflie": ("pi", 279, {}, 60.0),
    "walker": ("gait", 2000, {"reward_steps": 200}, 1200.0),
}
MOUNTAINCAR_EVAL_TARGET_S = 0.5  # 1000 evaluation states, a learned policy included

# (task id, demonstrator) of each paired-evaluation figure.
EVAL_ROBOTS = (("cartpole", "lqr"), ("crazyflie", "pi"), ("walker", "gait"))


# -- small helpers ----------------------------------------------------------------------------
@contextlib.contextmanager
def timed() -> Iterator[dict[str, float]]:
    """Wall and CPU time of a block; ``cpu_share`` < 1 means the process waited for a core."""
    out: dict[str, float] = {}
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        yield out
    finally:
        out["wall_s"] = time.perf_counter() - w0
        out["cpu_s"] = time.process_time() - c0
        out["cpu_share"] = out["cpu_s"] / out["wall_s"] if out["wall_s"] > 0 else float("nan")


def registered_robots() -> set[str]:
    from robots import robot_classes

    return set(robot_classes())


def figure_row(
    figure: str,
    value: float | None,
    unit: str,
    limit: str,
    ratio: float | None,
    target: str,
    met: bool | None,
    note: str = "",
) -> dict[str, Any]:
    return {
        "figure": figure,
        "value": value,
        "unit": unit,
        "limit": limit,
        "ratio": ratio,
        "target": target,
        "met": met,
        "note": note,
    }


def vm_status(field: str, pid: str = "self") -> int | None:
    """A ``/proc/<pid>/status`` field in kB (``VmHWM``, ``VmRSS``); None where absent."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


# -- raw simulator limits -----------------------------------------------------------------
def raw_single_throughput(task: Any, control_steps: int, reset_every: int = 200) -> dict[str, Any]:
    """One copy, ``mj_step(model, data, frame_skip)`` per control step, zero control.

    The state is set back to a training initial state every ``reset_every`` steps (as
    episodes would), so the copy stays in the regime training sees. The reset is a plain
    write of ``qpos``/``qvel`` (no ``mj_forward``) and is inside the timing: it costs about
    one array assignment per ``reset_every`` steps.
    """
    import mujoco

    sim = task.make_simulator(1)
    s0 = task.sample_initial_states(task.training_rng(0), 1)
    sim.set_state(s0)
    model, data, nsub = sim.model, sim.data, task.frame_skip
    nq = sim.nq
    qpos0, qvel0 = s0[0, :nq].copy(), s0[0, nq:].copy()
    data.ctrl[:] = 0.0
    start, cpu = time.perf_counter(), time.process_time()
    for i in range(control_steps):
        if i % reset_every == 0:
            data.qpos[:] = qpos0
            data.qvel[:] = qvel0
        mujoco.mj_step(model, data, nsub)
    wall = time.perf_counter() - start
    cpu = max(time.process_time() - cpu, 1e-9)
    return {
        "control_steps": control_steps,
        "frame_skip": nsub,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "steps_per_s": control_steps / wall,
        "cpu_steps_per_s": control_steps / cpu,
        "us_per_step": 1e6 * wall / control_steps,
    }
