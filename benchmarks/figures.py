"""Figures of a suite report (matplotlib, Agg backend; each saved as PNG and PDF).

* Learning curves: the training ``env_score`` per episode from each run's ``curve.csv``,
  smoothed by a moving average, mean over seeds with a 95 % band (normal approximation
  across seeds, ``mean ± 1.96 s.e.m.``; with two seeds it is indicative only).
* Learned reward surface (the paper's Fig. 2): ``g(s|φ)`` of an RPCL checkpoint over two
  observation dimensions, the others fixed (cart-pole: x vs θ; MountainCar: position vs
  velocity), from ``checkpoint["learner"]["reward"]``.
* Paired comparison (the paper's Fig. 3): learner vs demonstrator on 10 random initial
  states of the fixed evaluation set.
* Snapshot scores: per (robot, method, variant), the mean evaluation score of each policy
  snapshot against its training episode, one line per seed (stability across training;
  late collapses marked, see ``benchmarks.results.late_collapse``).
* Learned reward scale: ``reward_scale`` of ``curve.csv`` (mean |g| over the newest
  inventory trajectory, logged every 50 episodes) against the episode, one line per seed,
  for the methods whose reward is learned (RPCL, its variants, ``rpcl-rho0``); beneath it
  the snapshots' mean |g| on fixed states and each episode's |learned return| (diverged
  runs included).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.plotting import (
    curve_band,
    pyplot,
    read_curve,
    read_curve_pairs,
    reward_grid,
    save_figure,
)
from benchmarks.results import stability
from benchmarks.robot_figures import make_robot_figures, rpcl_filmstrips
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX, robot_entry
from benchmarks.verdict import reward_text, rpcl_group

# Two observation dimensions, their ranges and the values of the others (the paper's
# Fig. 2; the ranges are the tasks' failure bounds / state bounds).
DEFAULT_SURFACES: dict[str, dict[str, Any]] = {
    "cartpole": {"x": "x", "y": "theta", "x_range": [-2.4, 2.4], "y_range": [-0.21, 0.21]},
    "mountaincar": {
        "x": "position",
        "y": "velocity",
        "x_range": [-1.2, 0.6],
        "y_range": [-0.07, 0.07],
    },
}
N_PAIRED = 10


def _run_dir(res: Any, record: Any) -> Path | None:
    if not record.run_dir:
        return None
    path = Path(record.run_dir)
    return path if path.is_absolute() else res.out / path


def learning_curves(res: Any, folder: Path, variants: bool = False) -> list[Path]:
    """One panel per robot, one line per method (or per RPCL variant if ``variants``)."""
    plt = pyplot()
    robots = []
    for r in res.robots:
        gs = [
            g
            for g in res.groups.values()
            if g.robot == r
            and g.kind_is_train()
            and ((g.method == "rpcl") if variants else g.variant == DEFAULT_VARIANT)
        ]
        if variants and len(gs) < 2:
            continue
        if gs:
            robots.append((r, gs))
    if not robots:
        return []
    fig, axes = plt.subplots(1, len(robots), figsize=(5 * len(robots), 3.6), squeeze=False)
    for ax, (robot, gs) in zip(axes[0], robots, strict=True):
        info = res.tasks[robot]
        for g in sorted(gs, key=lambda g: (g.method != "rpcl", g.method, g.variant)):
            curves = []
            for rec in g.records:
                d = _run_dir(res, rec)
                c = read_curve(d / "curve.csv") if d else np.zeros(0)
                if len(c):
                    curves.append(c)
            if not curves:
                continue
            window = max(1, min(50, min(len(c) for c in curves) // 20))
            mean, lo, hi = curve_band(curves, window)
            x = np.arange(1, len(mean) + 1)
            label = f"{g.method} [{g.variant}]" if variants else g.method
            (line,) = ax.plot(x, mean, label=f"{label} (n={len(curves)})", lw=1.4)
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        demo = res.group(robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        if demo is not None:
            ax.axhline(
                demo.stats["mean"], color="k", ls="--", lw=1, label=f"{info.demonstrator} (eval)"
            )
        direction = "higher" if info.higher_is_better else "lower"
        ax.set_title(robot)
        ax.set_xlabel("training episode")
        ax.set_ylabel(f"{info.score_name} ({direction} is better)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(
        "Training env score (moving average; band: mean ± 1.96 s.e.m. across seeds, within "
        "the seeds' range)",
        fontsize=9,
    )
    return save_figure(fig, folder, "learning_curves_variants" if variants else "learning_curves")


def surface_caption(res: Any) -> str:
    """The reward-surface figure's caption: it names the robots whose plotted reward is
    degenerate (saturated or near-constant, rpcl.diagnostics), whose surface is then flat."""
    flat = []
    for robot in res.robots:
        g = rpcl_group(res, robot)
        if g is not None and reward_text(g.records[:1]).startswith("degenerate"):
            flat.append(robot)
    note = f" — degenerate (saturated or near-constant) on {', '.join(flat)}" if flat else ""
    return "Learned reward surface" + note


def reward_surfaces(res: Any, folder: Path) -> tuple[list[Path], list[str]]:
    """The learned reward of the first-seed RPCL run of each robot (paper's Fig. 2)."""
    plt = pyplot()
    from robots import load_task

    panels, errors = [], []
    for robot in res.robots:
        g = rpcl_group(res, robot)
        if g is None:
            continue
        task = load_task(robot)
        entry = robot_entry(res.suite, robot) if res.suite else None
        spec = dict((entry.surface if entry and entry.surface else None) or {})
        spec = spec or dict(DEFAULT_SURFACES.get(task.name, {}))
        if not spec:
            names = list(task.observation_names)[:2]
            states = task.observe(task.evaluation_states(min(1000, g.stats["n_states"])))
            lo, hi = states[:, :2].min(axis=0), states[:, :2].max(axis=0)
            pad = np.maximum(hi - lo, 1e-3)
            spec = {
                "x": names[0],
                "y": names[1],
                "x_range": [lo[0] - pad[0], hi[0] + pad[0]],
                "y_range": [lo[1] - pad[1], hi[1] + pad[1]],
            }
        rec = g.records[0]
        d = _run_dir(res, rec)
        ckpt = d / "checkpoint.pt" if d else None
        if ckpt is None or not ckpt.exists():
            errors.append(f"{robot}: no checkpoint for the reward surface ({ckpt})")
            continue
        try:
            X, Y, Z = reward_grid(ckpt, task, spec)
            tanh = (g.config.get("reward_scale") or "tanh") == "tanh"
            Zraw = reward_grid(ckpt, task, spec, raw=True)[2] if tanh else None
        except Exception as exc:
            errors.append(f"{robot}: reward surface failed: {exc}")
            continue
        panels.append((robot, rec.seed, spec, X, Y, Z, Zraw, reward_text([rec]), g.variant))
    if not panels:
        return [], errors
    rows = 2 if any(p[6] is not None for p in panels) else 1
    fig = plt.figure(figsize=(5 * len(panels), 4.2 * rows))
    for i, (robot, seed, spec, X, Y, Z, Zraw, verdict, variant) in enumerate(panels):
        fixed = ", ".join(f"{k}={v:g}" for k, v in (spec.get("fixed") or {}).items())
        for row, (values, zlabel) in enumerate(((Z, "g(s|φ)"), (Zraw, "before tanh"))):
            if values is None:
                continue
            ax = fig.add_subplot(rows, len(panels), row * len(panels) + i + 1, projection="3d")
            ax.plot_surface(X, Y, values, cmap="viridis", linewidth=0, antialiased=True)
            ax.set_xlabel(spec["x"])
            ax.set_ylabel(spec["y"])
            ax.set_zlabel(zlabel)
            what = "learned reward g" if row == 0 else "g before its bounding tanh"
            ax.set_title(
                f"{robot} [{variant}]: {what} (seed {seed})\nothers fixed at {fixed or '0'}"
                f"\nreward {verdict}",
                fontsize=8,
                color="darkred" if verdict.startswith("degenerate") else "black",
            )
    return save_figure(fig, folder, "reward_surface"), errors


def paired_comparison(res: Any, folder: Path, method: str = "rpcl", seed: int = 0) -> list[Path]:
    """Learner vs demonstrator on ``N_PAIRED`` random states of the fixed set (Fig. 3)."""
    plt = pyplot()
    panels = []
    for robot in res.robots:
        info = res.tasks[robot]
        g = res.group(robot, method)
        demo = res.group(robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        if g is None or demo is None or g.initial_states != demo.initial_states:
            continue
        panels.append((robot, info, g, demo))
    if not panels:
        return []
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.4), squeeze=False)
    for ax, (robot, info, g, demo) in zip(axes[0], panels, strict=True):
        n = g.scores.shape[1]
        idx = np.sort(np.random.default_rng(seed).choice(n, size=min(N_PAIRED, n), replace=False))
        pos = np.arange(len(idx))
        ax.bar(pos - 0.2, demo.scores.mean(axis=0)[idx], 0.4, label=info.demonstrator)
        ax.bar(pos + 0.2, g.scores.mean(axis=0)[idx], 0.4, label=f"{method} (mean of seeds)")
        for k, row in enumerate(g.scores):
            ax.plot(pos + 0.2, row[idx], "k.", ms=3, label="seeds" if k == 0 else None)
        ax.set_xticks(pos, [str(i) for i in idx], fontsize=7)
        ax.set_xlabel("initial state (index in the fixed evaluation set)")
        direction = "higher" if info.higher_is_better else "lower"
        ax.set_ylabel(f"{info.score_name} ({direction} is better)")
        ax.set_title(robot)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
    fig.suptitle(f"{method} vs demonstrator on {N_PAIRED} random initial states", fontsize=9)
    return save_figure(fig, folder, "paired_comparison")


def snapshot_scores(res: Any, folder: Path) -> list[Path]:
    """Snapshot mean score vs training episode, one line per seed, per (robot, method)."""
    panels = [(g, seeds) for g, seeds in stability(res) if any(st.snapshots for st in seeds)]
    if not panels:
        return []
    plt = pyplot()
    ncols = min(4, len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(4.2 * ncols, 3.1 * nrows), squeeze=False, sharex=False
    )
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    for ax, (g, seeds) in zip(axes.ravel(), panels, strict=False):
        info = res.tasks[g.robot]
        for st in seeds:
            if not st.snapshots:
                continue
            ep = [e for e, _ in st.snapshots]
            val = [v for _, v in st.snapshots]
            (line,) = ax.plot(ep, val, marker="o", ms=3, lw=1.2, label=f"seed {st.seed}")
            last = ep[-1]
            ax.plot([last], [st.final], marker="*", ms=9, color=line.get_color(), lw=0)
            if st.early_stopped:  # the snapshot chosen on validation states (or the final)
                chosen = dict(st.snapshots).get(st.early_stop_episode)
                at = (last, st.final) if chosen is None else (st.early_stop_episode, chosen)
                ax.plot(*at, marker="o", ms=10, mfc="none", mec=line.get_color(), lw=0)
            if st.collapse:
                ax.annotate(
                    "late collapse",
                    (last, st.final),
                    textcoords="offset points",
                    xytext=(-60, -12),
                    fontsize=6,
                    color="crimson",
                )
        demo = res.group(g.robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        if demo is not None:
            ax.axhline(demo.stats["mean"], color="k", ls="--", lw=0.8, label=info.demonstrator)
        title = f"{g.robot}: {g.method}" + (
            "" if g.variant == DEFAULT_VARIANT else f" [{g.variant}]"
        )
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("training episode of the snapshot", fontsize=7)
        direction = "↑" if info.higher_is_better else "↓"
        ax.set_ylabel(f"{info.score_name} {direction}", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle(
        "Policy snapshots on the fixed evaluation states (mean score; ★ final checkpoint; "
        "○ early-stopped choice, made on validation states)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.25 / (3.1 * nrows)))
    return save_figure(fig, folder, "snapshot_scores")


def _learns_reward(g: Any) -> bool:
    """RPCL and its variants (``rpcl-rho0``): g(s|φ) learned; not the IRL baselines."""
    from rpcl.baselines import BASELINES

    return (
        g.kind_is_train()
        and g.method not in BASELINES
        and g.config.get("reward_source") == "learned"
    )


SCALE_STATES = 200  # evaluation initial states the snapshots' g is averaged over


def snapshot_reward_scale(path: Path, observations: np.ndarray) -> float | None:
    """Mean |g(s|φ)| of a snapshot's reward net over ``observations`` (None: no reward net).

    Action features (``reward_input = "state_action"``) are set to zero, as in
    :func:`reward_grid`.
    """
    import torch

    from rpcl.checkpoint import load_checkpoint
    from rpcl.config import make_config
    from rpcl.networks import RewardNet

    learner = load_checkpoint(path)
    learner = learner.get("learner", learner)
    weights = learner.get("reward")
    if not weights or "config" not in learner:
        return None
    config = make_config(learner["config"])
    first = next(k for k in weights if k.endswith("weight"))
    inputs = int(weights[first].shape[1])
    net = RewardNet(
        inputs, config.reward_hidden, "tanh" if config.reward_scale == "tanh" else "none"
    )
    net.load_state_dict(weights)
    net.eval()
    feats = np.zeros((len(observations), inputs), dtype=np.float32)
    feats[:, : observations.shape[1]] = observations
    with torch.no_grad():
        g = net(torch.as_tensor(feats)).numpy()
    return float(np.mean(np.abs(g)))


def _learned_reward_runs(res: Any, robot: str) -> list[tuple[str, Any]]:
    """``(label, record)`` of every run of ``robot`` whose reward is learned, the failed
    (diverged) ones included: their curve shows how the reward drifted until it did."""
    runs = []
    for g in sorted(res.groups.values(), key=lambda g: (g.method, g.variant)):
        if g.robot == robot and _learns_reward(g):
            name = g.method + ("" if g.variant == DEFAULT_VARIANT else f" [{g.variant}]")
            runs += [(name, r) for r in g.records]
    for r in res.failed:
        from rpcl.baselines import BASELINES

        cfg = r.cell.get("config") or {}
        learned = cfg.get("reward_source") == "learned" and r.method not in BASELINES
        if r.robot == robot and r.kind == "train" and learned:
            name = r.method + ("" if r.variant == DEFAULT_VARIANT else f" [{r.variant}]")
            runs.append((name + " (diverged)", r))
    return runs


def reward_scale_curves(res: Any, folder: Path) -> list[Path]:
    """The learned reward's scale over training, per seed, for the methods that learn g.

    Row 1: ``reward_scale`` of ``curve.csv`` (mean |g| over the newest inventory
    trajectory, every 50 episodes; not logged when the inventory keeps G values instead of
    states, as the paper-literal reading does). Row 2: mean |g| of each policy snapshot's
    reward net over the first ``SCALE_STATES`` fixed evaluation initial states (one
    definition for every method). Row 3: |G|, the learned discounted return of each
    training episode (``learned_return``), every episode — the one trace a run that
    diverged early (before its first snapshot) leaves.
    """
    from robots import load_task

    robots = [(r, runs) for r in res.robots if (runs := _learned_reward_runs(res, r))]
    if not robots:
        return []
    plt = pyplot()
    fig, axes = plt.subplots(
        3, len(robots), figsize=(5 * len(robots), 9.6), squeeze=False, sharex="col"
    )
    drawn = False
    for col, (robot, runs) in enumerate(robots):
        top, middle, bottom = axes[0][col], axes[1][col], axes[2][col]
        try:
            task = load_task(robot)
            n_states = [r.final.scores.size for _, r in runs if r.final is not None] or [1]
            obs = task.observe(task.evaluation_states(min(SCALE_STATES, max(n_states))))
        except Exception:
            obs = None
        names = list(dict.fromkeys(name.replace(" (diverged)", "") for name, _ in runs))
        styles = ["-", "--", ":", "-."]
        seen: dict[str, int] = {}
        for name, rec in runs:
            base = name.replace(" (diverged)", "")
            k = seen.get(base, 0)
            seen[base] = k + 1
            style = {
                "color": f"C{names.index(base) % 10}",
                "ls": styles[k % len(styles)],
                "lw": 1.2,
            }
            label = f"{name} s{rec.seed}"
            d = _run_dir(res, rec)
            if d is None:
                continue
            ep = read_curve_pairs(d / "curve.csv", "reward_scale")
            if len(ep):
                top.plot(ep[:, 0], ep[:, 1], label=label, **style)
                drawn = True
            ret = read_curve_pairs(d / "curve.csv", "learned_return")
            if len(ret):
                bottom.plot(ret[:, 0], np.abs(ret[:, 1]), label=label, **style)
                drawn = True
            if obs is None:
                continue
            points = []
            for snap in rec.snapshots:
                path = d / str(snap.summary.get("file") or "")
                if path.is_file():
                    v = snapshot_reward_scale(path, obs)
                    if v is not None and np.isfinite(v):
                        points.append((snap.episode, v))
            if points:
                p = np.asarray(points)
                middle.plot(p[:, 0], p[:, 1], marker="o", ms=3, label=label, **style)
                drawn = True
        for ax in (top, middle, bottom):
            values = np.asarray([y for line in ax.lines for y in line.get_ydata()], dtype=float)
            values = values[np.isfinite(values)]
            if values.size and values.min() > 0 and values.max() / values.min() > 10:
                ax.set_yscale("log")
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=6)
        top.set_title(robot)
        top.set_ylabel("mean |g|, newest inventory trajectory", fontsize=8)
        n = len(obs) if obs is not None else 0
        middle.set_ylabel(f"mean |g| of snapshots, {n} eval. initial states", fontsize=8)
        bottom.set_ylabel("|G| of the training episode (learned return)", fontsize=8)
        bottom.set_xlabel("training episode")
    if not drawn:
        plt.close(fig)
        return []
    fig.suptitle(
        "Scale of the learned reward over training (top: curve.csv reward_scale, every 50 "
        "episodes; middle: the policy snapshots' reward nets; bottom: |learned return|)",
        fontsize=9,
    )
    return save_figure(fig, folder, "reward_scale")


DRONE_TASKS = ("crazyflie-shaped", "crazyflie")  # the drone's standard task, by version


def robot_experiment_figures(res: Any, folder: Path) -> list[Path]:
    """The drone's landings and learned reward planes (Figs. 5, 4), a walker filmstrip
    (Fig. 6), and a rendered filmstrip of every robot's RPCL policy beside its demonstrator,
    from the suite's first RPCL run on each robot, on its evaluation states."""
    from rpcl.rendering import rendering_available

    runs: dict[str, Path | None] = {}
    n_states = 50
    for robot in res.robots:
        g = res.group(robot, "rpcl")
        runs[robot] = _run_dir(res, g.records[0]) if g is not None and g.records else None
    # The drone's figures from the first of its versions the suite ran (robots/crazyflie/README.md).
    drone_id = next((t for t in DRONE_TASKS if runs.get(t) is not None), None)
    if drone_id is not None:
        n_states = int(res.group(drone_id, "rpcl").stats["n_states"])
    drone = runs[drone_id] if drone_id is not None else None
    paths: list[Path] = []
    if drone is not None or runs.get("walker") is not None:
        written = make_robot_figures(folder, drone, runs.get("walker"), n_states)
        paths += [
            p
            for k, v in written.items()
            if k.startswith(("drone_", "walker_")) and isinstance(v, list)
            for p in v
        ]
    # Every robot's RPCL run beside its demonstrator, rendered (where a GL backend exists).
    if rendering_available():
        found = {r: run for r, run in runs.items() if run is not None}
        paths += [p for v in rpcl_filmstrips(found, folder).values() for p in v]
    return paths


def make_figures(res: Any, folder: Path) -> tuple[dict[str, list[Path]], list[str]]:
    """Every figure; a figure that fails is reported, never fatal."""
    out: dict[str, list[Path]] = {}
    errors: list[str] = []
    jobs = [
        ("Learning curves", lambda: learning_curves(res, folder)),
        ("Learning curves of RPCL variants", lambda: learning_curves(res, folder, True)),
        ("Paired comparison with the demonstrator", lambda: paired_comparison(res, folder)),
        ("Policy snapshots over training (stability)", lambda: snapshot_scores(res, folder)),
        ("Scale of the learned reward (mean |g|)", lambda: reward_scale_curves(res, folder)),
        (
            "Drone landings, drone reward planes, filmstrips: walker (Fig. 6), and every robot's"
            " RPCL policy beside its demonstrator",
            lambda: robot_experiment_figures(res, folder),
        ),
    ]
    for title, fn in jobs:
        try:
            paths = fn()
        except Exception as exc:
            errors.append(f"{title}: {type(exc).__name__}: {exc}")
            continue
        if paths:
            out[title] = paths
    try:
        paths, errs = reward_surfaces(res, folder)
        errors += errs
        if paths:
            out[surface_caption(res)] = paths
    except Exception as exc:
        errors.append(f"Learned reward surface: {type(exc).__name__}: {exc}")
    return out, errors
