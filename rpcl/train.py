"""``rpcl train``: one training run with progress, a learning curve, checkpoints and resume.

This module is wiring (with ``rpcl.cli`` and ``benchmarks/``, the one place that may import
``controllers``; ``.importlinter`` holds the rest of ``rpcl`` to it): it builds the
demonstrator named on the command line and hands it to the learner as a demonstration
source. The learner itself never imports it.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robots import RobotError, Task, load_task
from rpcl import baselines
from rpcl.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    load_checkpoint,
    load_policy,
    save_checkpoint,
    save_snapshot,
)
from rpcl.config import RETIRED_OPTIONS, ConfigError, RPCLConfig, default_config
from rpcl.demonstration_files import demonstration_provenance
from rpcl.diagnostics import (
    PROBE_SIZE,
    probe_initial_states,
    reward_to_go_rank_correlation,
)
from rpcl.evaluation import rollout
from rpcl.files import write_atomic
from rpcl.learner import RPCL, NonFiniteError
from rpcl.signals import Interrupted, StopRequest, graceful_stop
from rpcl.sources import NoisyPolicy, OnlineDemonstrations

# Methods that run through the shared actor-critic, as config overrides of RPCL.
METHODS: dict[str, dict[str, Any]] = {
    "rpcl": {},
    "ac-env": {"reward_source": "env"},  # AC with the environment reward (Table 1)
    "rpcl-rho0": {"rho": 0.0},  # control: no demonstrations at all
    "constant-reward": {"reward_source": "constant"},  # control: constant_reward (+1) per step
    "frozen-reward": {"reward_source": "frozen"},  # control: random reward net, never updated
}
# The IRL and imitation baselines (rpcl.baselines): their own trainers, not RPCL overrides.
BASELINES = baselines.BASELINES


def available_methods() -> list[str]:
    """Every method ``train_run`` accepts: RPCL and its controls, then the baselines."""
    return [*METHODS, *BASELINES]


CURVE_FIELDS = [
    "episode",
    "length",
    "env_score",
    "learned_return",
    "demonstrations",
    "rho",
    "margin",
    "actor_loss",
    "critic_loss",
    "reward_scale",
    "reward_saturated_frac",  # rpcl.diagnostics, at every reward step (RPCL and controls)
    "reward_spread",
    "reward_mean",
    "env_steps",
    "wall_time_s",
]


def build_config(task: Task, method: str, overrides: dict[str, Any]) -> RPCLConfig:
    if method in BASELINES:  # the actor-critic part; the baseline's own settings are apart
        return baselines.baseline_config(task, method, overrides)[0]
    if method not in METHODS:
        raise RobotError(f"unknown method {method!r}; choose one of {sorted(available_methods())}")
    config = default_config(task.name, **{**METHODS[method], **overrides})
    if config.policy_learner != "ac" or config.sb3:  # the SB3 learner fits the task
        from rpcl.sb3 import check_policy_learner

        check_policy_learner(task, config)
    return config


def make_demonstrations(task: Task, demonstrator: str | None, config: RPCLConfig, seed: int):
    """The online demonstration source for ``demonstrator`` (None when none is needed)."""
    needs = config.reward_source == "learned" and config.rho > 0
    if not needs:
        return None
    if demonstrator is None:
        raise RobotError("RPCL needs --demonstrator NAME (or ρ = 0)")
    return OnlineDemonstrations(
        task, make_demonstrator(task, demonstrator, config, seed), demonstrator
    )


def make_demonstrator(task: Task, demonstrator: str, config: RPCLConfig, seed: int):
    """The demonstrator policy named on the command line (degraded by ``demo_epsilon``)."""
    from controllers import load_demonstrator  # wiring: the learner never imports it

    policy = load_demonstrator(demonstrator, task)
    if config.demo_epsilon > 0:
        policy = NoisyPolicy(policy, task, config.demo_epsilon, seed)
    return policy


def reward_scale(learner: RPCL) -> float:
    """Mean |g| over the newest inventory trajectory (the learned reward's scale)."""
    if not hasattr(learner, "inventory"):  # the baselines have no g
        return float("nan")
    if not learner.inventory.items or learner.inventory.items[-1] is None:
        return float("nan")
    traj = learner.inventory.items[(learner.inventory.position - 1) % len(learner.inventory)]
    with torch.no_grad():
        return float(learner.reward(learner.reward_features(traj)).abs().mean())


def train_run(
    robot: str,
    *,
    method: str = "rpcl",
    demonstrator: str | None = None,
    seed: int = 0,
    episodes: int | None = None,
    overrides: dict[str, Any] | None = None,
    out: str | Path = "runs/run",
    checkpoint_every_s: float = 120.0,
    snapshots: int = 10,
    progress: bool = True,
    stop: StopRequest | None = None,
) -> dict[str, Any]:
    """Train (or resume) one run in ``out``; return its summary.

    The run directory holds ``config.json``, ``curve.csv`` (one row per episode),
    ``checkpoint.pt`` (every ``checkpoint_every_s`` seconds and at the end),
    ``snapshots/episode-NNNNNN.pt`` (the policy at ``snapshots`` evenly spaced episodes, for
    the stability analysis: final vs best policy) and ``summary.json``.
    A directory with a checkpoint of the same configuration resumes. With ``stop``
    (:func:`graceful_stop`), a requested stop writes the checkpoint at the end of the
    current episode and raises :class:`Interrupted`.
    """
    # Everything that can refuse the run does so before ``out`` is touched: a command that
    # fails before training leaves it exactly as it was.
    task = load_task(robot)
    overrides = dict(overrides or {})
    if episodes is not None:
        if "episodes" in overrides:
            raise ConfigError(
                f"E is given twice (--episodes {episodes} and --set "
                f"episodes={overrides['episodes']}); give one"
            )
        overrides["episodes"] = episodes
    settings = None
    if method in BASELINES:
        config, settings = baselines.baseline_config(task, method, overrides)
    else:
        config = build_config(task, method, overrides)
    if demonstrator is not None:  # resolved even where the method does not use it
        from controllers import demonstrators_for  # wiring: the learner never imports it

        drivers = demonstrators_for(task.name, task.variant)
        if demonstrator not in drivers:
            raise RobotError(
                f"unknown demonstrator {demonstrator!r} for {task.task_id}; available: "
                f"{', '.join(drivers) or 'none'}"
            )
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RobotError(f"--out {out} is a file, not a run directory")
    meta = {
        "robot": task.task_id,
        "method": method,
        "demonstrator": demonstrator,
        "seed": seed,
        "config": config.as_dict(),
    }
    if settings is not None:
        meta["baseline"] = settings.as_dict()
        if settings.demo_file:  # the recorded demonstrations: their provenance, checked
            meta["demonstrations"] = demonstration_provenance(settings.demo_file, task)
            meta["demonstrator"] = demonstrator or meta["demonstrations"]["demonstrator"]
        make = (
            (lambda: make_demonstrator(task, demonstrator, config, seed)) if demonstrator else None
        )
        learner = baselines.build_baseline(task, method, config, settings, make, demonstrator, seed)
    else:
        learner = RPCL(task, config, make_demonstrations(task, demonstrator, config, seed), seed)
    ckpt_path = out / CHECKPOINT_NAME
    if ckpt_path.exists():
        saved = load_checkpoint(ckpt_path, resume=True)
        if not _same_run(saved.get("meta", {}), json.loads(json.dumps(meta))):
            raise RobotError(f"{out} holds a run with another configuration; use a new --out")
        try:
            learner.load_state_dict(saved["learner"])
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
            raise CheckpointError(
                f"{ckpt_path}: cannot resume from it ({type(exc).__name__}: "
                f"{' '.join(str(exc).split())[:200]})"
            ) from None
        if learner.episode > config.episodes:
            raise RobotError(
                f"{out} holds a run already trained for {learner.episode} episodes, more than "
                f"E = {config.episodes}: give at least {learner.episode} to continue it, or "
                "use a new --out"
            )
    created, first = not out.exists(), learner.episode
    # What this call rewrites, as it was: put back if it stops before its first episode.
    kept_files = {p: p.read_bytes() if p.exists() else None for p in _setup_files(out)}
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "config.json", meta)

    curve_path = out / "curve.csv"
    _truncate_curve(curve_path, learner.episode)
    new_file = not curve_path.exists()
    curve = curve_path.open("a", newline="")
    writer = csv.DictWriter(curve, fieldnames=CURVE_FIELDS, extrasaction="ignore")
    if new_file:
        writer.writeheader()

    def checkpoint() -> None:
        curve.flush()
        save_checkpoint(
            ckpt_path, {"meta": json.loads(json.dumps(meta)), "learner": learner.state_dict()}
        )

    bar = _progress(config.episodes, learner.episode, progress, f"{task.task_id} {method}")
    start, last_ckpt = time.perf_counter(), time.perf_counter()

    snapshot_every = max(1, config.episodes // snapshots) if snapshots else 0

    def on_episode(stats: dict[str, Any]) -> None:
        nonlocal last_ckpt
        if snapshot_every and stats["episode"] % snapshot_every == 0:
            save_snapshot(out / "snapshots" / f"episode-{stats['episode']:06d}.pt", learner)
        stats["env_steps"] = learner.env_steps
        stats["wall_time_s"] = round(time.perf_counter() - start, 3)
        stats["reward_scale"] = reward_scale(learner) if stats["episode"] % 50 == 0 else ""
        writer.writerow(stats)
        if bar is not None:
            bar.update(1)
            if stats["episode"] % 20 == 0:
                bar.set_postfix(
                    learned=f"{stats['learned_return']:.2f}",
                    demos=stats["demonstrations"],
                    len=stats["length"],
                )
        if time.perf_counter() - last_ckpt > checkpoint_every_s:
            checkpoint()
            last_ckpt = time.perf_counter()
        if stop is not None and stop.signum is not None:
            checkpoint()
            raise Interrupted(stop.signum, f"at episode {stats['episode']}", checkpointed=True)

    try:
        result = learner.train(callback=on_episode)
    except BaseException as exc:
        if hasattr(learner, "close"):
            learner.close()
        curve.close()
        if bar is not None:
            bar.close()
        if learner.episode == first:  # nothing produced: --out is left as it was
            _restore(out, created, kept_files)
        if not isinstance(exc, NonFiniteError):
            raise
        kept = (
            f"the last good checkpoint is kept in {ckpt_path}"
            if ckpt_path.exists()
            else "no checkpoint had been written yet"
        )
        raise RobotError(f"training diverged at episode {learner.episode}: {exc}; {kept}") from exc
    checkpoint()
    if hasattr(learner, "close"):
        learner.close()
    curve.close()
    if bar is not None:
        bar.close()
    summary = {**meta, **result, "wall_time_s": round(time.perf_counter() - start, 2)}
    if isinstance(learner, RPCL) and config.reward_source != "env":
        summary["reward_diagnostics"] = final_reward_diagnostics(learner, demonstrator, out)
    _write_json(out / "summary.json", summary)
    return summary


def _setup_files(out: Path) -> list[Path]:
    """The files :func:`train_run` writes before its first episode."""
    return [out / "config.json", out / "curve.csv"]


def _restore(out: Path, created: bool, kept: dict[Path, bytes | None]) -> None:
    """Undo the set-up of a run that produced nothing: remove the folder it made, or put
    back the files it rewrote."""
    if created:
        shutil.rmtree(out, ignore_errors=True)
        return
    for path, data in kept.items():
        if data is None:
            path.unlink(missing_ok=True)
        else:
            path.write_bytes(data)


def _write_json(path: Path, value: dict[str, Any]) -> None:
    """Write ``value`` as JSON atomically (a full disk: one line, exit 1, no .tmp left)."""
    write_atomic(path, json.dumps(value, indent=1))


def final_reward_diagnostics(
    learner: RPCL, demonstrator: str | None, run_dir: Path | None = None
) -> dict[str, Any]:
    """The trained reward's diagnostics (rpcl.diagnostics): saturation and spread on the
    probe set; the mean reward the policy learner is paid along the trained greedy policy's
    own episodes from the probe initial states (``reward_mean_policy``; from the checkpoint
    in ``run_dir``) and along ``demonstrator``'s from the same states
    (``reward_mean_demonstrations``); and the rank
    correlation of g with the environment's reward-to-go on the demonstrator's states. All
    analysis only, never seen by the learner; ``None`` where there is no checkpoint or no
    demonstrator. The two means tell a reward that pays the learner for any step (a survival
    bonus, both high) from one that pays the demonstrator's steps and charges the learner's
    (under termination at no cost, a reason to end the episode at once)."""
    diagnostics: dict[str, Any] = {
        "probe": f"{PROBE_SIZE} observations uniform in the task's probe box (Task.probe_box)",
        **learner.reward_diagnostics(),
        "reward_mean_policy": None,
        "reward_mean_demonstrations": None,
        "reward_rank_corr": None,
    }
    if run_dir is not None and (run_dir / CHECKPOINT_NAME).exists():
        own = _reward_along(learner, load_policy(run_dir, learner.task))
        diagnostics["reward_mean_policy"] = float(np.concatenate(own["paid"]).mean())
    if demonstrator is None:
        return diagnostics
    from controllers import load_demonstrator  # wiring: the learner never imports it

    task = learner.task
    demos = _reward_along(learner, load_demonstrator(demonstrator, task))
    diagnostics["reward_mean_demonstrations"] = float(np.concatenate(demos["paid"]).mean())
    result = demos["rollout"]
    diagnostics["reward_rank_corr"] = reward_to_go_rank_correlation(demos["at"], result.rewards)
    states = int(result.lengths.sum())
    on = f"{len(result.lengths)} {demonstrator} demonstrations, probe s0 ({states} states)"
    diagnostics["rank_corr_on"] = on
    return diagnostics


def _reward_along(learner: RPCL, policy: Any) -> dict[str, Any]:
    """g along ``policy``'s episodes from the probe initial states, per episode: ``"at"``
    g(s_t, a_t) for t = 0..T-1 (beside the reward-to-go from s_t), ``"paid"`` the rewards
    the policy learner is paid for those steps (the "reward index" option: g(s_{t+1}, a_t)
    by default); and the ``"rollout"``."""
    task, source = learner.task, learner.rewards
    result = rollout(task, policy, probe_initial_states(task), record=True, record_actions=True)
    along: dict[str, Any] = {"at": [], "paid": [], "rollout": result}
    for states, actions in zip(result.trajectories, result.actions, strict=True):
        obs = task.observe(states)  # s_0 .. s_T, once
        # The source's own rewards (what the policy learner is paid): with s_t as the next
        # state too, g(s_t, a_t) under either reward index.
        at = source.transition_rewards(obs[:-1], actions, obs[:-1], None)
        along["at"].append(at)
        next_paid = learner.config.reward_index == "next"
        paid = source.transition_rewards(obs[:-1], actions, obs[1:], None) if next_paid else at
        along["paid"].append(paid)
    return along


# Options added since runs were first stored, at their defaults: a run stored before an
# option existed is the same run as one holding its default.
ADDED_OPTIONS: dict[str, Any] = {"policy_learner": "ac", "sb3": {}}


def _same_run(saved: dict[str, Any], meta: dict[str, Any]) -> bool:
    """Same run up to its length: E may grow on resume, nothing else may change (a retired
    option held at its one value, :data:`rpcl.config.RETIRED_OPTIONS`, is no change)."""

    def kept(k: str, v: Any) -> bool:
        at_one_value = {**RETIRED_OPTIONS, **ADDED_OPTIONS}
        return k != "episodes" and not (k in at_one_value and v == at_one_value[k])

    def key(m: dict[str, Any]) -> dict[str, Any]:
        return {**m, "config": {k: v for k, v in m.get("config", {}).items() if kept(k, v)}}

    return key(saved) == key(meta)


def _truncate_curve(path: Path, episodes: int) -> None:
    """After a resume, drop curve rows newer than the checkpoint (they will be re-run)."""
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[: episodes + 1]))


def _progress(total: int, initial: int, enabled: bool, desc: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, file=sys.stderr, unit="ep")


def cli_train(args: Any) -> int:
    """Entry of ``rpcl train`` (arguments parsed by ``rpcl.cli``)."""
    overrides = baselines.parse_overrides(args.method, getattr(args, "set", None))
    if args.method not in available_methods():  # before anything is built
        raise RobotError(
            f"unknown method {args.method!r}; choose one of {', '.join(available_methods())}"
        )
    out = args.out or f"runs/{args.robot}-{args.method}-s{args.seed}"
    with graceful_stop() as stop:
        summary = train_run(
            args.robot,
            method=args.method,
            demonstrator=args.demonstrator,
            seed=args.seed,
            episodes=args.episodes,
            overrides=overrides,
            out=out,
            stop=stop,
        )
    # E counts BC's epochs and MaxEnt's iterations: say which (their env episodes are 0)
    steps = next(
        (f"{summary[k]} {k}" for k in ("epochs", "iterations") if k in summary),
        f"{summary['episodes']} episodes",
    )
    print(
        f"trained {summary['robot']} with {summary['method']}{_learner_text(summary)} "
        f"(seed {summary['seed']}): "
        f"{steps}, {summary['env_steps']} env steps, "
        f"{summary['demonstrations']} demonstrations, {summary['wall_time_s']} s"
    )
    print(f"checkpoint: {Path(out) / CHECKPOINT_NAME}")
    return 0


def _learner_text(summary: dict[str, Any]) -> str:
    """``", policy learner ppo"`` for a run whose θ is not the actor-critic's, else ``""``."""
    learner = summary.get("config", {}).get("policy_learner", "ac")
    return "" if learner == "ac" else f", policy learner {learner}"
