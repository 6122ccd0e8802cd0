"""The walker gait's parameters optimised by CMA-ES on batched MuJoCo roll-outs of the model.

``python -m controllers.walker_gait_search --rebuild`` runs the optimisation (stages of
CMA-ES, :mod:`controllers.walker_cmaes`, from the published SIMBICON parameters, Yin et al.
2007, Table 1) from training initial states (never the evaluation set), for a target speed,
survival and low effort, and writes the artifact (:mod:`controllers.walker_gait_artifact`);
without ``--rebuild`` it prints the cached one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from controllers.walker_cmaes import CMAES
from controllers.walker_gait_artifact import (
    ARTIFACT,
    ARTIFACT_VERSION,
    DEFAULT_SETTINGS,
    inputs_hash,
    load_artifact,
)
from controllers.walker_simbicon import PARAM_NAMES, Simbicon, from_unit, start_values, to_unit
from robots import Task


def rollout(
    task: Task, params: np.ndarray, states: np.ndarray, steps: int
) -> dict[str, np.ndarray]:
    """Run every parameter set from every state: ``B = len(params) * len(states)`` copies.

    Returns per (parameter set, state): ``alive_steps``, ``distance`` [m], ``effort``
    (mean ``Σ a²`` per step while alive) and ``score`` (the task's score).
    """
    n_p, n_s = len(params), len(states)
    rows_params = np.repeat(params, n_s, axis=0)
    init = np.tile(states, (n_p, 1))
    sim = task.make_simulator(len(init))
    sim.set_state(init)
    gait = Simbicon(task, rows_params)
    gait.reset(init)
    alive = np.ones(len(init), dtype=bool)
    alive_steps = np.zeros(len(init))
    effort, score = np.zeros(len(init)), np.zeros(len(init))
    x_end = np.zeros(len(init))
    for _ in range(steps):
        state = sim.get_state()
        action = np.where(alive[:, None], gait.act(state), 0.0)
        result = task.step(sim, action)
        score += np.where(alive, result.score, 0.0)
        effort += np.where(alive, np.sum(action**2, axis=1), 0.0)
        alive_steps += alive
        x_end = np.where(alive, sim.qpos[:, task.x], x_end)
        alive &= ~result.failed
    shape = (n_p, n_s)
    return {
        "alive_steps": alive_steps.reshape(shape),
        "distance": (x_end - init[:, task.x]).reshape(shape),
        "effort": (effort / np.maximum(alive_steps, 1)).reshape(shape),
        "score": score.reshape(shape),
    }


def gait_cost(task: Task, metrics: dict[str, np.ndarray], settings: dict[str, Any]) -> np.ndarray:
    """Cost per parameter set: falling (by how early), speed error, effort; mean over states."""
    steps = settings["horizon_steps"]
    alive = metrics["alive_steps"]
    speed = metrics["distance"] / (np.maximum(alive, 1) * task.control_period)
    cost = (
        settings["fall_penalty"] * (1 - alive / steps)
        + settings["speed_weight"] * (speed - settings["target_speed"]) ** 2
        + settings["effort_weight"] * metrics["effort"]
    )
    return cost.mean(axis=1)


def optimise(task: Task, settings: dict[str, Any] | None = None, log: Any = None) -> dict[str, Any]:
    """CMA-ES over the gait parameters, in stages; returns the artifact (a JSON-able dict).

    Initial states come from the task's training stream (``task.training_rng``), never from
    the evaluation set.
    """
    settings = {**DEFAULT_SETTINGS, **(settings or {})}
    log = log or (lambda msg: None)
    rng = task.training_rng(settings["seed"])
    start = time.perf_counter()
    best = start_values(task)
    history = []
    for stage, (n_states, generations, sigma) in enumerate(settings["stages"]):
        states = task.sample_initial_states(rng, n_states)
        es = CMAES(to_unit(task, best), sigma, settings["population"], seed=settings["seed"])
        best_cost = np.inf
        candidates = [best]
        for gen in range(generations):
            unit = es.ask()
            if gen == 0:
                unit[0] = es.mean  # evaluate the starting point too
            values = from_unit(task, unit)
            metrics = rollout(task, values, states, settings["horizon_steps"])
            cost = gait_cost(task, metrics, settings)
            es.tell(unit, cost)
            i = int(np.argmin(cost))
            if cost[i] < best_cost:
                best_cost, stage_best = float(cost[i]), values[i]
            alive = metrics["alive_steps"][i].mean() / settings["horizon_steps"]
            seconds = settings["horizon_steps"] * task.control_period
            speed = metrics["distance"][i].mean() / seconds
            history.append(float(cost[i]))
            log(
                f"stage {stage} gen {gen:3d}  cost {cost[i]:.3f} (best {best_cost:.3f})  "
                f"alive {alive:.2f}  speed {speed:.2f} m/s  sigma {es.sigma:.3f}  "
                f"{time.perf_counter() - start:.0f} s"
            )
        candidates = [stage_best, from_unit(task, es.mean)]
        # Keep whichever of the stage's best and the final mean does better on fresh states.
        check = task.sample_initial_states(rng, settings["validation_states"])
        metrics = rollout(task, np.array(candidates), check, settings["horizon_steps"])
        cost = gait_cost(task, metrics, settings)
        best = candidates[int(np.argmin(cost))]
        log(f"stage {stage}: validation cost best {cost[0]:.3f}, mean {cost[1]:.3f}")
    return {
        "artifact_version": ARTIFACT_VERSION,
        "inputs_hash": inputs_hash(task, settings),
        "settings": settings,
        "param_names": list(PARAM_NAMES),
        "params": [float(x) for x in best],
        "validation_cost": float(cost.min()),
        "cost_history": [round(c, 4) for c in history],
        "optimisation_seconds": round(time.perf_counter() - start, 1),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rebuild", action="store_true", help="re-run the optimisation")
    parser.add_argument("--out", type=Path, default=ARTIFACT)
    args = parser.parse_args(argv)
    from robots.walker.task import Walker

    task = Walker()
    if not args.rebuild:
        art = load_artifact(task, args.out)
        print(json.dumps(art, indent=1))
        return 0
    art = optimise(task, log=lambda m: print(m, flush=True))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(art, indent=1) + "\n")
    print(f"wrote {args.out} ({art['optimisation_seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
