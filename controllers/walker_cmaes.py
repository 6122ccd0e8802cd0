"""A small (mu/mu_w, lambda)-CMA-ES, for optimising the walker gait's parameters.

Follows N. Hansen, "The CMA Evolution Strategy: A Tutorial" (arXiv:1604.00772), Table 1 and
Fig. 6 (the "purecma" reference algorithm), with the default strategy parameters given
there. Search happens in the unit box ``[0, 1]^n``; candidates are clipped to it, so the
parameters an optimisation returns always lie inside their bounds. No dependency beyond NumPy.
"""

from __future__ import annotations

import numpy as np


class CMAES:
    """Minimise a function over ``[0, 1]^n`` by ask/tell.

    Parameters
    ----------
    x0
        Initial mean, shape ``(n,)``, inside the unit box.
    sigma0
        Initial step size (in unit-box coordinates).
    population
        Candidates per generation (lambda); default ``4 + floor(3 ln n)``.
    seed
        Seed of the sampling generator.
    """

    def __init__(
        self, x0: np.ndarray, sigma0: float, population: int | None = None, seed: int = 0
    ) -> None:
        n = len(x0)
        self.n = n
        self.mean = np.clip(np.asarray(x0, dtype=np.float64), 0.0, 1.0)
        self.sigma = float(sigma0)
        self.lam = population or 4 + int(3 * np.log(n))
        self.mu = self.lam // 2
        w = np.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.weights = w / w.sum()
        self.mueff = 1.0 / np.sum(self.weights**2)
        # Strategy parameters: Hansen's tutorial, eqs. (55)-(58).
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(
            1 - self.c1, 2 * (self.mueff - 2 + 1 / self.mueff) / ((n + 2) ** 2 + self.mueff)
        )
        self.damps = 1 + 2 * max(0.0, np.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.chin = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n**2))
        self.pc = np.zeros(n)
        self.ps = np.zeros(n)
        self.C = np.eye(n)
        self.generation = 0
        self.rng = np.random.default_rng(seed)
        self._y: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        """Candidates of this generation, shape ``(lambda, n)``, clipped to the unit box."""
        eigval, B = np.linalg.eigh(self.C)
        D = np.sqrt(np.maximum(eigval, 1e-20))
        z = self.rng.standard_normal((self.lam, self.n))
        self._y = (z * D) @ B.T
        self._BD_inv = B @ np.diag(1 / D) @ B.T  # C^(-1/2)
        return np.clip(self.mean + self.sigma * self._y, 0.0, 1.0)

    def tell(self, candidates: np.ndarray, costs: np.ndarray) -> None:
        """Update the distribution from the evaluated candidates (lower cost is better)."""
        order = np.argsort(costs)[: self.mu]
        # Use the clipped candidates, so the mean stays inside the box.
        y = (candidates[order] - self.mean) / self.sigma
        yw = self.weights @ y
        self.mean = np.clip(self.mean + self.sigma * yw, 0.0, 1.0)
        self.generation += 1
        self.ps = (1 - self.cs) * self.ps + np.sqrt(self.cs * (2 - self.cs) * self.mueff) * (
            self._BD_inv @ yw
        )
        hsig = (
            np.linalg.norm(self.ps) / np.sqrt(1 - (1 - self.cs) ** (2 * self.generation))
            < (1.4 + 2 / (self.n + 1)) * self.chin
        )
        self.pc = (1 - self.cc) * self.pc + hsig * np.sqrt(
            self.cc * (2 - self.cc) * self.mueff
        ) * yw
        rank_mu = (y.T * self.weights) @ y
        self.C = (
            (1 - self.c1 - self.cmu) * self.C
            + self.c1 * (np.outer(self.pc, self.pc) + (1 - hsig) * self.cc * (2 - self.cc) * self.C)
            + self.cmu * rank_mu
        )
        self.C = (self.C + self.C.T) / 2
        self.sigma *= np.exp((self.cs / self.damps) * (np.linalg.norm(self.ps) / self.chin - 1))
