"""Statistics of the tables: mean ± std (the paper's), IQM with a stratified-bootstrap
interval, and the paired win rate against the demonstrator.

The interquartile mean and the stratified bootstrap follow Agarwal, Schwarzer, Castro,
Courville and Bellemare, "Deep Reinforcement Learning at the Edge of the Statistical
Precipice", NeurIPS 2021 (the ``rliable`` library). ``rliable.library`` does not import
here (its ``arch`` dependency fails with this pandas/numpy 2); ``scipy.stats`` gives the
same definitions: IQM is the 25 %-trimmed mean of all scores (``scipy.stats.trim_mean``,
rliable's ``aggregate_iqm``), and a bootstrap replicate resamples, with replacement, *within
each stratum independently*, keeping every stratum's size (``scipy.stats.bootstrap`` with
one sample per stratum; rliable's ``StratifiedBootstrap``); the interval is the percentile
interval of the replicates. The two-stage bootstrap that resamples the seeds too
(:func:`hierarchical_bootstrap_ci`) is not one scipy draws: it stays written out here.

What the strata are
-------------------
A table cell pools ``S`` seeds x ``N`` initial states. The strata are the seeds: a
replicate redraws the ``N`` evaluation states of each seed (the states are a sample of the
task's initial-state distribution; the seeds are the runs that were trained). The interval
therefore measures how much the IQM depends on the evaluation sample given the trained
runs. Seed-to-seed spread is reported beside it: the per-seed means and their std, and a
second interval from :func:`hierarchical_bootstrap_ci`, which resamples the seeds too.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.stats import bootstrap, trim_mean

DEFAULT_REPS = 2000
DEFAULT_CONFIDENCE = 0.95


IQM_CUT = 0.25  # the share cut from each end of the sorted scores


def iqm(scores: np.ndarray | Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % of all scores (25 % trimmed each end).

    ``scipy.stats.trim_mean(x, 0.25)``, rliable's ``aggregate_iqm``: ``int(0.25 * n)``
    values are cut from each end of the sorted scores.
    """
    x = np.asarray(scores, dtype=np.float64).ravel()
    if x.size == 0:
        return float("nan")
    return float(trim_mean(x, IQM_CUT))


def _iqm_rows(rows: np.ndarray, axis: int = -1) -> np.ndarray:
    """IQM along ``axis`` (every row at once)."""
    return trim_mean(rows, IQM_CUT, axis=axis)


_STATISTICS: dict[str, Callable[..., np.ndarray]] = {
    "iqm": _iqm_rows,
    "mean": np.mean,
    "median": np.median,
}


def stratified_bootstrap_ci(
    strata: Sequence[np.ndarray],
    statistic: Callable[[np.ndarray], float] | str = "iqm",
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile interval of ``statistic`` under the stratified bootstrap.

    ``scipy.stats.bootstrap`` with one sample per stratum: scipy resamples every sample
    independently, keeping its size, which is the stratified bootstrap; the statistic is
    taken of the strata pooled. A stratum of one score is the same in every replicate (and
    scipy refuses a sample of one), so it joins the pool as a constant.

    Parameters
    ----------
    strata
        One array of scores per stratum (e.g. per seed). Each replicate draws, for every
        stratum independently, as many scores as it has, with replacement, then applies
        ``statistic`` to all of them pooled.
    statistic
        ``"iqm"``, ``"mean"``, ``"median"`` or a function of a 1-D array.
    reps
        Number of bootstrap replicates.
    confidence
        Coverage of the interval (0.95: the 2.5 % and 97.5 % percentiles).
    seed
        Seed of the resampling (results are reproducible).

    Returns
    -------
    tuple of float
        ``(low, high)``.
    """
    arrays = [np.asarray(s, dtype=np.float64).ravel() for s in strata]
    arrays = [a for a in arrays if a.size]
    if not arrays:
        return float("nan"), float("nan")
    if callable(statistic):
        fn: Callable[..., np.ndarray] = lambda a, axis: np.apply_along_axis(statistic, axis, a)  # noqa: E731
    elif statistic in _STATISTICS:
        fn = _STATISTICS[statistic]
    else:
        raise ValueError(f"unknown statistic {statistic!r}")
    resampled = [i for i, a in enumerate(arrays) if a.size > 1]
    if not resampled:  # nothing to resample: every replicate is the data itself
        value = float(fn(np.concatenate(arrays), axis=-1))
        return value, value

    def pooled(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        parts: list[np.ndarray] = list(arrays)
        for i, sample in zip(resampled, samples, strict=True):
            parts[i] = sample
        batch = samples[0].shape[:-1]
        parts = [np.broadcast_to(p, (*batch, p.shape[-1])) for p in parts]
        return fn(np.concatenate(parts, axis=-1), axis=-1)

    # Replicates in batches of at most ~4M resampled scores, as before: the batches draw
    # their indices in the same order, so a batch size is part of the numbers.
    batch = max(1, min(reps, 4_000_000 // max(1, sum(a.size for a in arrays))))
    result = bootstrap(
        [arrays[i] for i in resampled],
        pooled,
        n_resamples=reps,
        batch=batch,
        vectorized=True,
        paired=False,
        axis=-1,
        confidence_level=confidence,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def hierarchical_bootstrap_ci(
    scores: np.ndarray,
    statistic: str = "iqm",
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile interval when both the seeds and the initial states are resampled.

    Each replicate draws ``S`` seeds (rows) with replacement, then for every drawn seed its
    ``N`` initial states with replacement (a two-stage, or hierarchical, bootstrap). Unlike
    :func:`stratified_bootstrap_ci` with seeds as strata, the interval also carries the
    seed-to-seed spread: with two seeds, one good and one collapsed, it spans both.

    Parameters
    ----------
    scores
        Shape ``(S, N)``.
    statistic
        ``"iqm"``, ``"mean"`` or ``"median"``.
    """
    x = np.atleast_2d(np.asarray(scores, dtype=np.float64))
    S, N = x.shape
    rng = np.random.default_rng(seed)
    values = np.empty(reps)
    chunk = max(1, min(reps, 4_000_000 // max(1, S * N)))
    if statistic not in _STATISTICS:
        raise ValueError(f"unknown statistic {statistic!r}")
    fn = _STATISTICS[statistic]
    for start in range(0, reps, chunk):
        r = min(chunk, reps - start)
        rows = rng.integers(0, S, size=(r, S))
        cols = rng.integers(0, N, size=(r, S, N))
        sample = x[rows[:, :, None], cols].reshape(r, S * N)
        values[start : start + r] = fn(sample, axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(values, [alpha, 1.0 - alpha])
    return float(low), float(high)


def paired_win_rate(
    learner: np.ndarray, demonstrator: np.ndarray, higher_is_better: bool = True
) -> dict[str, float]:
    """Fractions of (seed, initial state) pairs where the learner beats the demonstrator.

    Parameters
    ----------
    learner
        Scores of shape ``(S, N)`` (seeds x initial states) or ``(N,)``.
    demonstrator
        Scores on the same ``N`` states, shape ``(N,)`` (a deterministic demonstrator) or
        ``(S_d, N)`` (its seeds are averaged per state).
    higher_is_better
        Direction of the score (``Task.higher_is_better``).

    Returns
    -------
    dict
        ``win`` (strictly better), ``tie`` (equal) and ``loss``, summing to 1.
    """
    a = np.atleast_2d(np.asarray(learner, dtype=np.float64))
    d = np.asarray(demonstrator, dtype=np.float64)
    if d.ndim == 2:
        d = d.mean(axis=0)
    if a.shape[1] != d.shape[0]:
        raise ValueError(
            f"paired comparison needs the same initial states: learner has {a.shape[1]}, "
            f"demonstrator {d.shape[0]}"
        )
    diff = (a - d[None, :]) if higher_is_better else (d[None, :] - a)
    n = diff.size
    return {
        "win": float(np.count_nonzero(diff > 0) / n),
        "tie": float(np.count_nonzero(diff == 0) / n),
        "loss": float(np.count_nonzero(diff < 0) / n),
    }


def cap_share(scores: np.ndarray, cap: float | None, higher_is_better: bool = True) -> float:
    """Share of initial states where the scores already reach the task's best possible
    score ``cap`` (``Task.score_cap``); NaN where the task has no cap."""
    if cap is None:
        return float("nan")
    x = np.asarray(scores, dtype=np.float64)
    if x.ndim == 2:
        x = x.mean(axis=0)
    reached = x >= cap if higher_is_better else x <= cap
    return float(np.mean(reached))


def summarize(
    scores: np.ndarray,
    *,
    demonstrator: np.ndarray | None = None,
    higher_is_better: bool = True,
    cap: float | None = None,
    success: np.ndarray | None = None,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
) -> dict[str, Any]:
    """Every statistic of one table cell.

    Parameters
    ----------
    scores
        Shape ``(S, N)``: one row per seed, one column per initial state (paired order).
    demonstrator
        The demonstrator's scores on the same states (for the win rate), or None.
    higher_is_better, cap
        From the task.
    success
        Success flags, same shape as ``scores`` (optional).
    """
    x = np.atleast_2d(np.asarray(scores, dtype=np.float64))
    lo, hi = stratified_bootstrap_ci(list(x), "iqm", reps=reps, seed=seed)
    hlo, hhi = hierarchical_bootstrap_ci(x, "iqm", reps=reps, seed=seed)
    seed_means = x.mean(axis=1)
    out: dict[str, Any] = {
        "n_seeds": int(x.shape[0]),
        "n_states": int(x.shape[1]),
        "mean": float(x.mean()),
        "std": float(x.std()),
        "median": float(np.median(x)),
        "iqm": iqm(x),
        "iqm_low": lo,
        "iqm_high": hi,
        "iqm_seeds_low": hlo,
        "iqm_seeds_high": hhi,
        "seed_means": [float(m) for m in seed_means],
        "seed_std": float(seed_means.std()) if len(seed_means) > 1 else 0.0,
        "min": float(x.min()),
        "max": float(x.max()),
        "cap_share": cap_share(x, cap, higher_is_better),
    }
    if success is not None:
        out["success_rate"] = float(np.mean(success))
    if demonstrator is not None:
        out.update(paired_win_rate(x, demonstrator, higher_is_better))
        out["demo_cap_share"] = cap_share(demonstrator, cap, higher_is_better)
        share = out["demo_cap_share"]
        out["max_win"] = float(1.0 - share) if share == share else 1.0
    return out
