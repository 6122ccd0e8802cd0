"""What the figure modules share (:mod:`benchmarks.figures`, :mod:`benchmarks.robot_figures`):
matplotlib on the Agg backend, saving as PNG and PDF, reading and smoothing a run's
``curve.csv``, and the learned reward ``g`` of a checkpoint on a grid.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed; imported when first drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, folder: Path, name: str) -> list[Path]:
    """Save ``fig`` as ``folder/name.png`` and ``.pdf`` and close it; the two paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        path = folder / f"{name}.{ext}"
        fig.savefig(path, dpi=130 if ext == "png" else None, bbox_inches="tight")
        paths.append(path)
    pyplot().close(fig)
    return paths


def read_curve(path: Path, column: str = "env_score") -> np.ndarray:
    """One column of a run's ``curve.csv`` as floats (empty cells skipped)."""
    if not path.exists():
        return np.zeros(0)
    with path.open() as fh:
        values = [float(r[column]) for r in csv.DictReader(fh) if r.get(column) not in ("", None)]
    return np.asarray(values)


def smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first ``window - 1`` points average what exists)."""
    if window <= 1 or len(x) == 0:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty(len(x))
    for i in range(len(x)):
        lo = max(0, i + 1 - window)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def curve_band(curves: list[np.ndarray], window: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and 95 % normal band across seeds of smoothed curves (cut to the shortest).

    The band is clipped to the range the seeds' curves span (a normal band with two seeds
    would otherwise leave the possible scores).
    """
    n = min(len(c) for c in curves)
    arr = np.stack([smooth(c[:n], window) for c in curves])
    mean = arr.mean(axis=0)
    if len(arr) < 2:
        return mean, mean, mean
    half = 1.96 * arr.std(axis=0, ddof=1) / np.sqrt(len(arr))
    lo = np.maximum(mean - half, arr.min(axis=0))
    hi = np.minimum(mean + half, arr.max(axis=0))
    return mean, lo, hi


def reward_grid(
    checkpoint: Path, task: Any, spec: dict[str, Any], n: int = 60, raw: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``g`` of a checkpoint on an ``n x n`` grid of two observation dimensions.

    With ``raw``, the network's output before the bounding ``tanh`` (where the config's
    ``reward_scale`` is ``"tanh"``): a saturated ``g`` of ±1 still shows its shape there.

    Parameters
    ----------
    checkpoint
        A run's ``checkpoint.pt``.
    task
        The task (for the observation names).
    spec
        ``x``, ``y`` (observation names), ``x_range``, ``y_range`` and optional ``fixed``
        (values of the other observation features; default 0).
    """
    import torch

    from rpcl.checkpoint import load_checkpoint
    from rpcl.config import make_config
    from rpcl.networks import RewardNet

    state = load_checkpoint(checkpoint)
    learner = state.get("learner", state)
    config = make_config(learner["config"])
    weights = learner["reward"]
    first = next(k for k in weights if k.endswith("weight"))
    inputs = int(weights[first].shape[1])
    net = RewardNet(inputs, config.reward_hidden, config.reward_scale)
    net.load_state_dict(weights)
    net.eval()
    names = list(task.observation_names)
    ix, iy = names.index(spec["x"]), names.index(spec["y"])
    xs = np.linspace(*spec["x_range"], n)
    ys = np.linspace(*spec["y_range"], n)
    X, Y = np.meshgrid(xs, ys)
    feats = np.zeros((n * n, inputs), dtype=np.float32)  # action features (if any): 0
    for name, value in (spec.get("fixed") or {}).items():
        feats[:, names.index(name)] = value
    feats[:, ix] = X.ravel()
    feats[:, iy] = Y.ravel()
    with torch.no_grad():
        x = torch.as_tensor(feats)
        Z = (net.net(x).squeeze(-1) if raw else net(x)).numpy().reshape(n, n)
    return X, Y, Z


def read_curve_pairs(path: Path, column: str) -> np.ndarray:
    """``(episode, value)`` rows of ``curve.csv`` where ``column`` is a finite number."""
    if not path.exists():
        return np.zeros((0, 2))
    rows = []
    with path.open() as fh:
        for r in csv.DictReader(fh):
            raw = r.get(column)
            if raw in ("", None):
                continue
            try:
                v = float(raw)
            except ValueError:
                continue
            if np.isfinite(v):
                rows.append((float(r["episode"]), v))
    return np.asarray(rows, dtype=float).reshape(-1, 2)
