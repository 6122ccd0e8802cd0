"""Statistics of the benchmark tables against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.stats import (
    cap_share,
    hierarchical_bootstrap_ci,
    iqm,
    paired_win_rate,
    stratified_bootstrap_ci,
    summarize,
)


def test_iqm_hand_values():
    # 8 values: int(0.25 * 8) = 2 cut from each end -> mean of 3, 4, 5, 6.
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)
    # 10 values: 2 cut from each end -> mean of 3..8 (outliers have no effect).
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8, 1e9, -1e9]) == pytest.approx(np.mean([2, 3, 4, 5, 6, 7]))
    assert iqm(np.full((3, 4), 2.0)) == 2.0
    x = np.random.default_rng(1).normal(size=(3, 101))
    from scipy.stats import trim_mean

    assert iqm(x) == pytest.approx(trim_mean(x.ravel(), 0.25))


def test_stratified_bootstrap_keeps_strata_sizes():
    # Two strata of constants: every replicate holds four 0s and four 1s, so the mean is
    # exactly 0.5 in every replicate; an unstratified bootstrap would vary.
    lo, hi = stratified_bootstrap_ci([np.zeros(4), np.ones(4)], "mean", reps=300)
    assert lo == hi == 0.5
    # Constant data: a zero-width interval at the value.
    assert stratified_bootstrap_ci([np.full(10, 3.0)], reps=50) == (3.0, 3.0)


def test_stratified_bootstrap_interval_by_hand():
    # One stratum of two values {0, 1}: a replicate of the mean is 0, 0.5 or 1 with
    # probabilities 1/4, 1/2, 1/4, so the 95 % percentile interval is [0, 1].
    lo, hi = stratified_bootstrap_ci([np.array([0.0, 1.0])], "mean", reps=4000, seed=3)
    assert (lo, hi) == (0.0, 1.0)
    # A 40 % interval (30 % and 70 % quantiles) holds only the middle value.
    assert stratified_bootstrap_ci([np.array([0.0, 1.0])], "mean", confidence=0.4) == (0.5, 0.5)
    # Reproducible with a seed, and the IQM lies inside its interval.
    data = [np.random.default_rng(s).normal(s, 1, 200) for s in range(3)]
    a = stratified_bootstrap_ci(data, reps=500, seed=7)
    assert a == stratified_bootstrap_ci(data, reps=500, seed=7)
    assert a[0] <= iqm(np.concatenate(data)) <= a[1]


def test_hierarchical_bootstrap_resamples_seeds():
    # Seeds of constant scores 0 and 1: the seed-stratified interval is the point 0.5; with
    # seeds resampled the mean of a replicate is 0, 0.5 or 1 (p = 1/4, 1/2, 1/4), so the
    # 95 % interval is [0, 1] and a 40 % one the middle value.
    x = np.stack([np.zeros(6), np.ones(6)])
    assert stratified_bootstrap_ci(list(x), "mean", reps=300) == (0.5, 0.5)
    assert hierarchical_bootstrap_ci(x, "mean", reps=4000, seed=2) == (0.0, 1.0)
    assert hierarchical_bootstrap_ci(x, "mean", reps=4000, confidence=0.4) == (0.5, 0.5)
    assert hierarchical_bootstrap_ci(np.full((1, 5), 4.0)) == (4.0, 4.0)
    s = summarize(x, reps=500)
    assert (s["iqm_low"], s["iqm_high"]) == (0.5, 0.5)
    assert (s["iqm_seeds_low"], s["iqm_seeds_high"]) == (0.0, 1.0)


def test_paired_win_rate_by_hand():
    learner = np.array([[3.0, 2.0, 1.0, 5.0], [2.0, 2.0, 2.0, 2.0]])
    demo = np.array([2.0, 2.0, 2.0, 5.0])
    r = paired_win_rate(learner, demo, higher_is_better=True)
    # pairs: (3>2 win, tie, loss, tie), (tie, tie, tie, loss) -> 1 win, 5 ties, 2 losses
    assert r == {"win": 1 / 8, "tie": 5 / 8, "loss": 2 / 8}
    low = paired_win_rate(learner, demo, higher_is_better=False)  # steps to goal
    assert low == {"win": 2 / 8, "tie": 5 / 8, "loss": 1 / 8}
    with pytest.raises(ValueError, match="same initial states"):
        paired_win_rate(learner, demo[:3])


def test_cap_share_and_highest_possible_win():
    demo = np.array([1000.0, 1000.0, 400.0, 999.0])
    assert cap_share(demo, 1000.0) == 0.5
    assert np.isnan(cap_share(demo, None))
    s = summarize(np.array([[1000.0, 1000.0, 1000.0, 1000.0]]), demonstrator=demo, cap=1000.0)
    assert s["win"] == 0.5 and s["tie"] == 0.5 and s["max_win"] == 0.5
    assert s["mean"] == 1000.0 and s["std"] == 0.0 and s["cap_share"] == 1.0


def test_summarize_pools_seeds_and_states():
    x = np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]])
    s = summarize(x, reps=200)
    assert s["mean"] == pytest.approx(4.5)
    assert s["std"] == pytest.approx(np.std(np.arange(1, 9)))
    assert s["iqm"] == pytest.approx(4.5)
    assert s["seed_means"] == [2.5, 6.5] and s["seed_std"] == pytest.approx(2.0)
    assert s["n_seeds"] == 2 and s["n_states"] == 4
    assert s["iqm_low"] <= s["iqm"] <= s["iqm_high"]
    assert "win" not in s


# -- scipy.stats reproduces the hand-written statistics --------------------------------------
def _recorded_datasets() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(2026)
    return {
        # cart-pole-like: capped at 1000 with ties, 2 seeds x 1000 states (one batch)
        "capped_2x1000": np.minimum(1000.0, np.round(rng.gamma(2.0, 400.0, size=(2, 1000)))),
        # MountainCar-like steps, 5 seeds x 1000 states (the replicates in several batches)
        "steps_5x1000": np.round(rng.normal(140.0, 25.0, size=(5, 1000))),
        # continuous, 3 seeds x 50 states (the drone's and the walker's quick sizes)
        "normal_3x50": rng.normal(3.0, 0.2, size=(3, 50)),
        # one seed, 7 states (an odd size: the cut rounds down)
        "one_1x7": rng.normal(0.0, 1.0, size=(1, 7)),
    }


# Recorded with the hand-written implementation (numpy sort / partition and numpy draws,
# before scipy.stats.trim_mean and scipy.stats.bootstrap replaced it): IQM, then the IQM's
# stratified-bootstrap interval (2000 replicates, seed 0, as in the tables), then the mean's
# and the median's (500 replicates, seed 3).
RECORDED = {
    "capped_2x1000": (
        684.059,
        (659.6730500000001, 707.408525),
        (636.6337, 664.201125),
        (650.2375, 707.0),
    ),
    "steps_5x1000": (
        140.5524,
        (139.75098, 141.31139000000002),
        (139.636925, 141.02363),
        (140.0, 142.0),
    ),
    "normal_3x50": (
        2.988645481316395,
        (2.953161692054019, 3.019753050149091),
        (2.944449808954097, 3.0012152710510596),
        (2.952090164374237, 3.0225814457728704),
    ),
    "one_1x7": (
        0.5934904797989674,
        (-0.46908534734023294, 2.116697087517964),
        (-0.19112449336149667, 1.8956145608907202),
        (-0.7562137229599978, 2.4131157351127213),
    ),
}


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_scipy_statistics_give_the_recorded_numbers(name):
    """IQM (scipy.stats.trim_mean) and the stratified bootstrap (scipy.stats.bootstrap, one
    sample per seed) give the numbers of the hand-written code they replaced: the same
    resampling draws in the same order, the same percentile interval. Tolerance: 1e-12
    relative, for the order of the additions inside a mean (a partition instead of a sort)."""
    x = _recorded_datasets()[name]
    want_iqm, want_ci, want_mean_ci, want_median_ci = RECORDED[name]
    s = summarize(x, reps=2000, seed=0)
    assert iqm(x) == pytest.approx(want_iqm, rel=1e-12, abs=1e-12)
    assert s["iqm"] == pytest.approx(want_iqm, rel=1e-12, abs=1e-12)
    assert (s["iqm_low"], s["iqm_high"]) == pytest.approx(want_ci, rel=1e-12, abs=1e-12)
    mean_ci = stratified_bootstrap_ci(list(x), "mean", reps=500, seed=3)
    median_ci = stratified_bootstrap_ci(list(x), "median", reps=500, seed=3)
    assert mean_ci == pytest.approx(want_mean_ci, rel=1e-12, abs=1e-12)
    assert median_ci == pytest.approx(want_median_ci, rel=1e-12, abs=1e-12)
