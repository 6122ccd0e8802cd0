"""Is a learned reward shaped, or saturated / constant? Diagnostics of g(s|φ).

These numbers are for analysis only: the learner never reads them, and no configuration is
chosen by them.

The probe set
    :data:`PROBE_SIZE` observations drawn uniformly from the task's probe box
    (:meth:`robots.Task.probe_box`: the stated centre ± scale of each observation feature,
    or a region the task names, e.g. the drone's flight region), on the task's own probe
    stream (:meth:`robots.Task.probe_rng`, disjoint from the evaluation set and from every
    training stream). A state-action reward (``reward_input="state_action"``) pairs each
    probe observation with a uniform random action.

The statistics (:func:`reward_statistics`)
    ``reward_saturated_frac``
        fraction of probe states where ``|g|`` is at least :data:`SATURATION_LEVEL` of its
        bound (``tanh``: bound 1, i.e. a pre-activation beyond ±2.65; the constant control:
        its +1 is the bound). ``None`` for an unbounded g.
    ``reward_spread``
        the coefficient of variation over probe states, ``std(g) / mean(|g|)``: 0 for a
        constant reward.
    ``reward_degenerate``
        saturated on at least :data:`DEGENERATE_SATURATED` of the probe states, or spread
        below :data:`DEGENERATE_SPREAD`: such a g carries (almost) no information about
        where the state is, so any success it has is the episode ends' doing.
    ``reward_rank_corr`` (:func:`reward_to_go_rank_correlation`, after training)
        Spearman's rank correlation of ``g(s_t)`` with the environment's undiscounted
        reward-to-go ``Σ_{j≥t} r_j`` over the states of :data:`DEMONSTRATION_PROBES`
        demonstrations from probe initial states (training distribution, probe stream).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.stats import spearmanr

from robots import Task

PROBE_SIZE = 512
SATURATION_LEVEL = 0.99
DEGENERATE_SATURATED = 0.9
DEGENERATE_SPREAD = 0.05
DEMONSTRATION_PROBES = 20

# Probe streams of Task.probe_rng (the purpose argument).
_BOX, _INITIAL_STATES, _ACTIONS = 0, 1, 2


def probe_observations(task: Task, n: int = PROBE_SIZE) -> np.ndarray:
    """The probe set's observations, shape ``(n, observation_dim)``; the same every call."""
    low, high = task.probe_box()
    return task.probe_rng(_BOX).uniform(low, high, size=(n, len(low)))


def probe_actions(task: Task, n: int = PROBE_SIZE) -> np.ndarray:
    """Uniform random actions paired with :func:`probe_observations` (state-action rewards)."""
    spec, rng = task.action_spec, task.probe_rng(_ACTIONS)
    if spec.discrete:
        return rng.integers(0, spec.n, size=n)
    return rng.uniform(spec.low, spec.high, size=(n, *spec.shape))


def probe_initial_states(task: Task, n: int = DEMONSTRATION_PROBES) -> np.ndarray:
    """Initial states of the demonstrations the rank correlation is measured on."""
    return task.sample_initial_states(task.probe_rng(_INITIAL_STATES), n)


def reward_statistics(g: np.ndarray, bound: float | None) -> dict[str, Any]:
    """Saturation, spread and the degenerate verdict of reward values ``g`` on a probe set."""
    g = np.asarray(g, dtype=np.float64)
    scale = float(np.mean(np.abs(g)))
    spread = float(np.std(g) / scale) if scale > 0 else 0.0
    saturated = None if bound is None else float(np.mean(np.abs(g) >= SATURATION_LEVEL * bound))
    degenerate = spread < DEGENERATE_SPREAD or (
        saturated is not None and saturated >= DEGENERATE_SATURATED
    )
    return {
        "reward_saturated_frac": saturated,
        "reward_spread": spread,
        "reward_mean": float(np.mean(g)),
        "reward_degenerate": bool(degenerate),
    }


def reward_to_go_rank_correlation(
    g: list[np.ndarray], env_rewards: list[np.ndarray]
) -> float | None:
    """Spearman's ρ of ``g(s_t)`` with ``Σ_{j≥t} r_j`` pooled over trajectories.

    ``g[i]`` and ``env_rewards[i]`` are trajectory ``i``'s values at ``s_0..s_{T-1}``. ``None``
    where either side is constant (the correlation is undefined).
    """
    to_go = [np.cumsum(np.asarray(r, dtype=np.float64)[::-1])[::-1] for r in env_rewards]
    x, y = np.concatenate(g), np.concatenate(to_go)
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    return float(spearmanr(x, y).statistic)
