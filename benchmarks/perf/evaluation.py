"""The paired-evaluation figures: each robot's evaluation against raw batched mj_step."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from benchmarks.perf.common import EVAL_ROBOTS, registered_robots, timed


# -- evaluation ---------------------------------------------------------------------------
def eval_figures(
    episodes: int | dict[str, int] = 1000,
    repeats: int | dict[str, int] = 3,
    robots: Sequence = EVAL_ROBOTS,
) -> dict[str, Any]:
    """Paired-evaluation throughput of each registered robot against raw batched mj_step.

    Calls :func:`benchmarks.eval_throughput.measure` (``repeats`` interleaved runs of the
    evaluation and of the raw simulator on the same replicated model; the best of each).
    ``episodes`` and ``repeats`` may be one number or a number per task id (default 1000
    and 1). The raw limit holds the control at zero: the drones then stand on the floor
    (four foot contacts each) while the evaluated ones fly, so for the drone the "limit"
    is a different regime and the ratio can exceed 1.
    """
    from benchmarks.eval_throughput import measure

    registered = registered_robots()
    out: dict[str, Any] = {"robots": {}, "skipped": []}
    for robot, demonstrator in robots:
        if robot.split("-")[0] not in registered:
            out["skipped"].append(f"{robot}: robot not registered (robots.robot_classes())")
            continue
        n = episodes.get(robot, 1000) if isinstance(episodes, dict) else episodes
        reps = repeats.get(robot, 1) if isinstance(repeats, dict) else repeats
        with timed() as clock:
            fig = measure(robot, n, demonstrator, reps)
        fig["cpu_share"] = clock["cpu_share"]
        fig["eval_over_raw_wall"] = fig["eval_wall_time_s"] / fig["raw_wall_time_s"]
        out["robots"][robot] = fig
    return out
