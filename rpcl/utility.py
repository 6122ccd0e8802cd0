"""The paper's quantities on trajectories: G (Section 2.2), the stereo utility U (eq. 3),
the reward gradient weights of eq. 8, and the Fibonacci schedule of Algorithm 1.

``rewards`` below is the sequence ``g(s_1|φ), ..., g(s_T|φ)`` of one trajectory.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch


def discount_matrix(gammas: Sequence[float], length: int) -> np.ndarray:
    """``W[k, j-1] = Γ_k^(j-1)``, shape ``(|Γ|, T)``: row ``k`` discounts with ``Γ_k``."""
    return np.power(np.asarray(gammas, dtype=np.float64)[:, None], np.arange(length)[None, :])


def discounted_return(rewards: torch.Tensor, gammas: Sequence[float]) -> torch.Tensor:
    """``G_φ(τ, γ) = Σ_{j=1..T} γ^(j-1) g(s_j|φ)`` for every γ in ``gammas`` at once.

    Returns a tensor of shape ``(|Γ|,)``, differentiable in ``rewards``.
    """
    W = torch.as_tensor(discount_matrix(gammas, len(rewards)), dtype=rewards.dtype)
    return W @ rewards


def stereo_utility(rewards: torch.Tensor, gammas: Sequence[float]) -> torch.Tensor:
    """Eq. 3: ``U_φ(τ) = Σ_{γ∈Γ} G_φ(τ, γ) / |Γ|`` (a scalar tensor)."""
    return discounted_return(rewards, gammas).mean()


def stereo_weights(gammas: Sequence[float], length: int, absorbed: int = 0) -> np.ndarray:
    """Per-step weights of U: ``U = Σ_j w_j g(s_j)`` with ``w_j = mean_γ γ^(j-1)``.

    ``absorbed`` steps spent in the terminal state ``s_T`` after the episode ended (the
    termination-free task versions) add their discounted weight to ``w_T``.
    """
    return discount_weights(gammas, length, absorbed).mean(axis=0)


def discount_weights(gammas: Sequence[float], length: int, absorbed: int = 0) -> np.ndarray:
    """:func:`discount_matrix` with the absorbed tail on the last step, shape ``(|Γ|, T)``:
    ``W[k, T-1] += Σ_{j=T+1..T+absorbed} Γ_k^(j-1)`` (a state held for ``absorbed`` more
    steps earns its reward that many more times)."""
    W = discount_matrix(gammas, length)
    if absorbed and length:
        g = np.asarray(gammas, dtype=np.float64)
        W[:, -1] += g**length * geometric_sum(g, absorbed)
    return W


def geometric_sum(gamma: float | np.ndarray, steps: int) -> float | np.ndarray:
    """``Σ_{i=0}^{steps-1} γ^i`` (``steps`` where ``γ = 1``)."""
    g = np.asarray(gamma, dtype=np.float64)
    safe = np.where(g < 1.0, g, 0.5)
    out = np.where(g < 1.0, (1.0 - safe**steps) / (1.0 - safe), float(steps))
    return float(out) if out.ndim == 0 else out


def eq8_weights(
    inventory_lengths: Sequence[int],
    plus_length: int,
    demo_length: int,
    gamma: float,
    gammas: Sequence[float],
    rho: float,
    inventory_absorbed: Sequence[int] | None = None,
    plus_absorbed: int = 0,
    demo_absorbed: int = 0,
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Coefficients of ``∇_φ g(s|φ)`` in eq. 8, per state.

    Eq. 8 is a weighted sum of reward gradients::

        ∂L/∂φ = − (1−ρ)/n Σ_k Σ_j γ^(j−1) ∇g(s^k_j) + ρ/|Γ| Σ_γ Σ_j γ^(j−1) (∇g(s⁺_j) − ∇g(s*_j))

    so ``∂L/∂φ = Σ_s c_s ∇g(s)``. Returns ``(c for each inventory trajectory, c for τ⁺,
    c for τ*)``; descending ``Σ_s c_s g(s)`` is the φ step of Algorithm 1, line 30. The
    ``*_absorbed`` counts are each trajectory's steps held in its terminal state before
    the horizon (termination-free tasks; 0 elsewhere): they weigh ``s_T`` more.
    """
    n = len(inventory_lengths)
    absorbed = list(inventory_absorbed) if inventory_absorbed is not None else [0] * n
    inventory = [
        -(1.0 - rho) / n * discount_weights([gamma], T, k)[0]
        for T, k in zip(inventory_lengths, absorbed, strict=True)
    ]
    plus = rho * stereo_weights(gammas, plus_length, plus_absorbed)
    demo = -rho * stereo_weights(gammas, demo_length, demo_absorbed)
    return inventory, plus, demo


def fibonacci(limit: int) -> list[int]:
    """``F = [0, 1, 1, 2, 3, 5, ...]`` (Algorithm 1, line 4), every element below ``limit``."""
    seq = [0, 1]
    while seq[-1] + seq[-2] < limit:
        seq.append(seq[-1] + seq[-2])
    return [f for f in seq if f < limit]


class FibonacciSchedule:
    """Algorithm 1, lines 4, 10 and 21-22: ``if episode >= F[index]: index += 1; update φ``."""

    def __init__(self, index: int = 0) -> None:
        self.index = index
        self._F = [0, 1]

    def element(self, i: int) -> int:
        while len(self._F) <= i:
            self._F.append(self._F[-1] + self._F[-2])
        return self._F[i]

    def due(self, episode: int) -> bool:
        """True (and advance the index) when φ is to be updated at ``episode`` (1-based)."""
        if episode >= self.element(self.index):
            self.index += 1
            return True
        return False


def reward_update_episodes(episodes: int) -> list[int]:
    """The episodes (1-based) at which Algorithm 1 updates φ in a run of ``episodes``."""
    schedule = FibonacciSchedule()
    return [e for e in range(1, episodes + 1) if schedule.due(e)]
