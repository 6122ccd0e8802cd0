"""Can a standard learner land the drone on a version's environment reward? (issue 26)

Trains one learner on the environment reward of a crazyflie version and scores its greedy
policy on validation states (``Task.validation_states``, never the evaluation set) at given
episode counts, as ``benchmarks.cell.validation_score`` scores a cell:

* ``ac``: this project's actor-critic (``rpcl train TASK --method ac-env``), scored at its
  snapshots and final policy;
* ``ppo``, ``dqn``: stable-baselines3 with its defaults and one torch thread, driven
  directly on the version's gymnasium environment (``gymnasium.make(task.gym_id)``), scored
  when the episode count reaches each of ``--at``.

One JSON line per scored point is appended to ``--out`` (learner, task, seed, episodes, env
steps, landing rate, mean landing distance, wall time). The target of issue 26: >= 90 % of
50 validation states landed within 279 episodes.

    python -m benchmarks.drone_learnability --learner ppo --seed 0 --at 279,1000
    python -m benchmarks.drone_learnability --learner ac --seed 0 --at 279
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

TARGET = 0.9  # landing rate on the validation states
VALIDATION = 50


def score(task: Any, policy: Any, n: int = VALIDATION) -> dict[str, float]:
    """Greedy landing rate and mean landing distance on ``n`` validation states."""
    from benchmarks.cell import validation_score

    v = validation_score(task, policy, n)
    return {"landed": v["success_rate"], "distance_m": v["score_mean"]}


class SB3Policy:
    """A stable-baselines3 model as the batched greedy policy ``rollout`` calls."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32)
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action)

    def reset(self, *args: Any) -> None:
        """Stateless."""


def run_sb3(learner: str, task_id: str, seed: int, at: list[int], out: Path) -> None:
    """Train SB3 ``learner`` (defaults) and score it when the episode count reaches ``at``."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from robots import load_task
    from rpcl.envs import register_envs

    torch.set_num_threads(1)
    register_envs()
    task = load_task(task_id)
    env = gym.make(task.gym_id)
    model = {"ppo": PPO, "dqn": DQN}[learner]("MlpPolicy", env, seed=seed, verbose=0)
    start = time.perf_counter()

    class Milestones(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.episodes, self.pending = 0, sorted(at)

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals["dones"]))
            while self.pending and self.episodes >= self.pending[0]:
                point = {
                    "learner": learner, "task": task_id, "seed": seed,
                    "episodes": self.episodes, "env_steps": self.num_timesteps,
                    **score(task, SB3Policy(self.model)),
                    "wall_s": round(time.perf_counter() - start, 1),
                }  # fmt: skip
                _append(out, point)
                self.pending.pop(0)
            return bool(self.pending)

    # The budget's upper bound (every episode to the time limit): DQN's exploration schedule
    # is a fraction of it; training stops at the last milestone, usually before.
    model.learn(total_timesteps=max(at) * task.time_limit, callback=Milestones())


def run_ac(task_id: str, seed: int, at: list[int], out: Path, runs: Path, sets: list[str]) -> None:
    """``rpcl train TASK --method ac-env`` to ``max(at)`` episodes, scored at the snapshot (or
    final policy) of each episode count in ``at`` that it saved."""
    from robots import load_task
    from rpcl.checkpoint import load_policy

    episodes = max(at)
    variant = "-".join(s.replace("=", "") for s in sets) or "defaults"
    run_dir = runs / f"ac-{task_id}-s{seed}-e{episodes}" / variant
    cmd = ["rpcl", "train", task_id, "--method", "ac-env", "--seed", str(seed)]
    cmd += ["--episodes", str(episodes), "--out", str(run_dir)]
    for s in sets:
        cmd += ["--set", s]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
    wall = round(time.perf_counter() - start, 1)
    task = load_task(task_id)
    curve = np.genfromtxt(run_dir / "curve.csv", delimiter=",", names=True)
    for e in sorted(at):
        path = run_dir / "snapshots" / f"episode-{e:06d}.pt"
        if e == episodes:
            path = run_dir
        if not path.exists():
            print(f"no snapshot at episode {e} in {run_dir}", file=sys.stderr)
            continue
        steps = int(curve["env_steps"][curve["episode"] <= e][-1]) if "env_steps" in (
            curve.dtype.names or ()
        ) else None  # fmt: skip
        point = {
            "learner": "ac", "task": task_id, "seed": seed, "set": sets, "episodes": e,
            "env_steps": steps, **score(task, load_policy(path, task)), "wall_s": wall,
        }  # fmt: skip
        _append(out, point)


class Scripted:
    """Discrete-action drone policies whose returns show a reward's optimum (README.md):
    ``hover`` climbs to 0.2 m and stays; ``skim`` flies to the goal below the take-off height
    (1-3 cm) and stays there; ``stay`` never moves."""

    def __init__(self, kind: str) -> None:
        self.kind = kind

    def reset(self, *args: Any) -> None:
        """Stateless."""

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        x, y, z = observation[:, 0], observation[:, 1], observation[:, 2]
        action = np.zeros(len(observation), dtype=np.int64)  # stay
        if self.kind == "hover":
            action[z < 0.2] = 5
        elif self.kind == "skim":
            horizontal = np.where(
                np.abs(x) > np.abs(y), np.where(x < 0, 1, 2), np.where(y < 0, 3, 4)
            )
            far = np.hypot(x, y) > 0.02
            action[far] = horizontal[far]
            action[z < 0.01] = 5
            action[z > 0.03] = 6
        return action


def policy_values(task_id: str, n: int = VALIDATION, gamma: float = 0.99) -> list[dict[str, Any]]:
    """Mean undiscounted and discounted (``gamma``) environment return of the PI demonstrator
    and of the scripted hover, skim and stay policies on ``n`` validation states."""
    from controllers import load_demonstrator
    from robots import load_task
    from rpcl.evaluation import rollout

    task = load_task(task_id)
    policies = {"pi (lands)": load_demonstrator("pi", task)}
    policies.update({kind: Scripted(kind) for kind in ("hover", "skim", "stay")})
    rows = []
    for name, policy in policies.items():
        r = rollout(task, policy, task.validation_states(n), record=True)
        ret = [float(np.sum(x)) for x in r.rewards]
        disc = [float(np.sum(x * gamma ** np.arange(len(x)))) for x in r.rewards]
        rows.append({
            "task": task_id, "policy": name, "landed": float(r.success.mean()),
            "steps": float(np.mean(r.lengths)), "return": float(np.mean(ret)),
            f"return_gamma_{gamma}": float(np.mean(disc)),
        })  # fmt: skip
    return rows


def _append(out: Path, point: dict[str, Any]) -> None:
    print(json.dumps(point), flush=True)
    with out.open("a") as f:
        f.write(json.dumps(point) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--learner",
        choices=["ac", "ppo", "dqn", "values"],
        required=True,
        help="values: the returns of the PI and scripted policies (README)",
    )
    parser.add_argument("--task", default="crazyflie-shaped")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--at", default="279", help="episode counts to score at, e.g. 279,1000")
    parser.add_argument("--set", action="append", default=[], help="ac: rpcl train --set")
    parser.add_argument("--out", type=Path, default=Path("drone_learnability.jsonl"))
    parser.add_argument("--runs", type=Path, default=Path("runs/drone_learnability"))
    args = parser.parse_args(argv)
    try:
        at = sorted({int(a) for a in args.at.split(",")})
    except ValueError:
        parser.error(f"--at must be comma-separated episode counts, got {args.at!r}")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.learner == "values":
        for row in policy_values(args.task):
            _append(args.out, row)
    elif args.learner == "ac":
        run_ac(args.task, args.seed, at, args.out, args.runs, args.set)
    else:
        run_sb3(args.learner, args.task, args.seed, at, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
