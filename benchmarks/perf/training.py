"""The cart-pole training figures: steps per second against raw physics, and a profile."""

from __future__ import annotations

import cProfile
import os
import pstats
import tempfile
from pathlib import Path
from typing import Any

from benchmarks.perf.common import (
    ROOT,
    TRAIN_EPISODES_TARGET,
    TRAIN_WALL_TARGET_S,
    raw_single_throughput,
    timed,
)

# -- training -----------------------------------------------------------------------------
# Function groups of the training profile. Each group is a set of *root* functions whose
# inclusive (cumulative) time is summed; roots of one group never call each other or a
# root of another group, so nothing is counted twice. Bookkeeping is the rest.
_PHYSICS = {("~", "<built-in method mujoco._functions.mj_step>"),
            ("~", "<built-in method mujoco._functions.mj_forward>")}  # fmt: skip


def _profile_groups(stats: pstats.Stats, compiled_physics_s: float = 0.0) -> dict[str, Any]:
    """Split a training profile into physics, acting, learning and bookkeeping.

    * physics: ``mujoco.mj_step`` and ``mujoco.mj_forward`` (C functions: their time is
      their own), plus the physics inside the compiled roll-outs (below);
    * acting: inclusive time of ``NumpyActor.sample``/``greedy``/``to_env`` (the learner's
      policy forward and sampling), of the demonstrator's ``act`` (any ``act`` defined under
      ``controllers/``), and the own time of the ``act`` lambdas of ``rpcl/actor_critic.py``;
      plus the rest of the compiled roll-outs;
    * the compiled roll-outs (``rpcl.fast``'s ``episode``: physics, the policy's forward pass
      and sampling and the task's step in one call that cProfile cannot see into) are split
      by an estimate: their physics is the learner's environment steps times the raw
      one-copy ``mj_step`` CPU time per control step (at most the call's own time), the
      rest is counted as acting;
    * learning: inclusive time of ``ActorCritic.policy_step`` (rewards of the roll-out,
      returns, actor and critic losses, backward, optimiser steps, the NumPy actor refresh)
      and of ``RPCL._phi_step`` (the reward network's eq. 8 step);
    * bookkeeping: everything else (the episode loop, ``Task.step`` minus ``mj_step``,
      observations, state copies, trajectory assembly, demonstration roll-out overhead,
      initial-state draws, CSV log, checkpoints and snapshots, the rest of ``train_run``).
    """
    raw = stats.stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in raw.values())  # own times add up to the profiled time

    def where(func: tuple[str, int, str]) -> tuple[str, str]:
        filename, _, name = func
        return filename.replace(os.sep, "/"), name

    physics = acting = learning = env = compiled = 0.0
    for func, (_cc, _nc, tt, ct, _callers) in raw.items():
        filename, name = where(func)
        if (filename, name) in _PHYSICS:
            physics += tt
        elif filename.endswith("rpcl/fast.py") and name == "episode":
            compiled += tt
        elif filename.endswith("rpcl/networks.py") and name in ("sample", "greedy", "to_env"):
            acting += ct
        elif "/controllers/" in filename and name == "act":
            acting += ct
        elif filename.endswith("rpcl/actor_critic.py") and name == "<lambda>":
            acting += tt
        elif filename.endswith("rpcl/actor_critic.py") and name == "policy_step":
            learning += ct
        elif filename.endswith("rpcl/learner.py") and name == "_phi_step":
            learning += ct
        elif filename.startswith(str(ROOT / "robots")) and name in (
            "step", "observe", "step_one", "observe_one"
        ):  # fmt: skip
            env += ct
        elif filename.endswith("robots/mujoco_task.py") and name in ("get_state", "set_state"):
            env += ct
    inside = min(compiled, compiled_physics_s)  # the compiled roll-outs' physics (estimate)
    physics += inside
    acting += compiled - inside
    bookkeeping = total - physics - acting - learning
    share = (lambda x: x / total) if total > 0 else (lambda x: float("nan"))
    return {
        "profiled_s": total,
        "physics_s": physics,
        "acting_s": acting,
        "learning_s": learning,
        "bookkeeping_s": bookkeeping,
        "physics_share": share(physics),
        "acting_share": share(acting),
        "learning_share": share(learning),
        "bookkeeping_share": share(bookkeeping),
        # Inside bookkeeping: the task wrapper around the simulator (step/observe/state copies
        # minus the physics inside them).
        "env_wrapper_share": share(max(0.0, env - (physics - inside))),
        "compiled_rollout_s": compiled,
        "compiled_physics_estimate_s": inside,
        "attribution": _profile_groups.__doc__.split("\n\n", 1)[1].strip(),
    }


def _top_functions(stats: pstats.Stats, n: int = 15) -> list[dict[str, Any]]:
    raw = stats.stats  # type: ignore[attr-defined]
    rows = sorted(raw.items(), key=lambda kv: kv[1][2], reverse=True)[:n]
    out = []
    for (filename, line, name), (_cc, nc, tt, ct, _) in rows:
        short = filename.replace(str(ROOT) + os.sep, "")
        if "site-packages" in short:
            short = short.split("site-packages" + os.sep, 1)[1]
        out.append({"function": f"{short}:{line}({name})", "calls": nc, "own_s": tt, "cum_s": ct})
    return out


def _train(episodes: int, out: Path, seed: int) -> dict[str, Any]:
    from rpcl.train import train_run

    return train_run(
        "cartpole",
        method="rpcl",
        demonstrator="lqr-paper",
        seed=seed,
        episodes=episodes,
        out=out,
        progress=False,
    )


def training_figures(
    episodes: int = TRAIN_EPISODES_TARGET,
    profile_episodes: int | None = None,
    raw_steps: int = 100_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Time a cart-pole RPCL run, profile an identical one, and compare with raw mj_step.

    The timed run is unprofiled; a second run of ``profile_episodes`` (default
    ``episodes``) under cProfile gives the shares. cProfile's cost per Python call inflates
    groups made of many small calls (acting, bookkeeping) against C time (physics): the
    shares are an upper bound for the Python parts. The raw single-copy rate is measured
    before and after the timed run, and the faster of the two is the limit.
    """
    import warnings

    import controllers  # noqa: F401  (imports outside the timings)
    import rpcl.train  # noqa: F401
    from robots import load_task

    task = load_task("cartpole")
    raw_before = raw_single_throughput(task, raw_steps)
    with tempfile.TemporaryDirectory(prefix="rpcl-perf-train-") as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _train(2, Path(tmp) / "warm", seed)  # warm-up: lazy imports, demonstrator set-up
            with timed() as clock:
                summary = _train(episodes, Path(tmp) / "timed", seed)
            raw_after = raw_single_throughput(task, raw_steps)
            n_prof = episodes if profile_episodes is None else profile_episodes
            profiler = cProfile.Profile()
            profiler.enable()
            with timed() as prof_clock:
                prof_summary = _train(n_prof, Path(tmp) / "profiled", seed)
            profiler.disable()
    stats = pstats.Stats(profiler)
    raw = max(raw_before, raw_after, key=lambda r: r["steps_per_s"])
    raw_cpu = max(raw_before["cpu_steps_per_s"], raw_after["cpu_steps_per_s"])
    wall, cpu = clock["wall_s"], clock["cpu_s"]
    steps = int(summary["env_steps"])
    rate = steps / wall
    ran = int(summary["episodes"])
    per_episode = wall / max(1, ran)
    per_step = wall / max(1, steps)
    figures: dict[str, Any] = {
        "episodes": ran,
        "env_steps": steps,
        "mean_episode_length": steps / max(1, ran),
        "demonstrations": summary.get("demonstrations"),
        "wall_time_s": wall,
        "cpu_time_s": clock["cpu_s"],
        "cpu_share": clock["cpu_share"],
        "steps_per_s": rate,
        "frame_skip": task.frame_skip,
        "raw_single_steps_per_s": raw["steps_per_s"],
        "raw_single_us_per_step": raw["us_per_step"],
        "raw_before_steps_per_s": raw_before["steps_per_s"],
        "raw_after_steps_per_s": raw_after["steps_per_s"],
        "ratio_to_raw": rate / raw["steps_per_s"],
        # CPU time is what the run itself consumed; on a shared machine it is the better
        # estimate of the wall time on a dedicated core.
        "cpu_steps_per_s": steps / cpu,
        "raw_single_cpu_steps_per_s": raw_cpu,
        "cpu_ratio_to_raw": (steps / cpu) / raw_cpu,
        "us_per_step": 1e6 * per_step,
        "target_episodes": TRAIN_EPISODES_TARGET,
        "target_wall_s": TRAIN_WALL_TARGET_S,
        "profile": {
            "episodes": int(prof_summary["episodes"]),
            "env_steps": int(prof_summary["env_steps"]),
            "wall_time_s": prof_clock["wall_s"],
            "slowdown_vs_unprofiled": prof_clock["wall_s"]
            / max(wall, 1e-9)
            * ran
            / max(1, int(prof_summary["episodes"])),
            **_profile_groups(stats, int(prof_summary["env_steps"]) / raw_cpu),
            "top_functions": _top_functions(stats),
        },
    }
    if ran >= TRAIN_EPISODES_TARGET:
        figures["wall_for_target_s"] = wall * TRAIN_EPISODES_TARGET / ran
        figures["cpu_for_target_s"] = cpu * TRAIN_EPISODES_TARGET / ran
        figures["wall_for_target_kind"] = "measured"
    else:
        # Extrapolated, and labelled so: linear in episodes (a lower bound while episodes
        # still lengthen as the policy improves), and every further episode at the full
        # 1000 steps at the measured cost per step (an upper bound).
        figures["wall_for_target_s"] = per_episode * TRAIN_EPISODES_TARGET
        figures["cpu_for_target_s"] = cpu / max(1, ran) * TRAIN_EPISODES_TARGET
        figures["wall_for_target_kind"] = f"extrapolated linearly from {ran} episodes"
        more = (TRAIN_EPISODES_TARGET - ran) * task.time_limit
        figures["wall_for_target_upper_s"] = wall + more * per_step
        figures["cpu_for_target_upper_s"] = cpu + more * cpu / max(1, steps)
    return figures
