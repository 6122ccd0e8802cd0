"""Maximum-entropy IRL (Ziebart et al. 2008) on a discretised MountainCar (Table 3, last row).

MaxEnt IRL models the demonstrations as exponentially more likely the higher their reward,
``P(ζ | θ) ∝ exp(θ·f_ζ)`` (Ziebart eq. 1-4), with ``f_ζ`` the path's feature counts, and
fits θ by maximum likelihood; its gradient is the demonstrations' feature counts minus the
expected ones (Ziebart eq. 6, with the expected state visitation frequencies D_s):

    ∇L(θ) = f̃ − Σ_s D_s f_s.

Here, as MaxEnt needs a tabular model:

* **States**: MountainCar's (position, velocity) on a ``bins`` grid (default 20 × 20) over
  ``[-1.2, 0.5) × [-0.07, 0.07]``, plus one absorbing *goal* state for the transitions that
  end the episode (x ≥ 0.5 with v ≥ 0). Features ``f_s`` are the one-hot state
  indicators: a tabular reward ``r(s) = θ_s``, the goal's included.
* **Model**: ``P(s'|s,a)`` estimated from ``model_samples`` states drawn uniformly in every
  cell, each stepped once per action by the task's simulator (gymnasium's dynamics); the
  goal loops on itself. These samples are the method's ``env_steps``.
* **Soft value iteration, finite horizon** H (``horizon``; MaxCausalEnt's backward pass,
  Ziebart 2010, the stochastic-dynamics form of Ziebart 2008's Algorithm 1):
  ``V_H = 0``; ``Q_t(s,a) = θ_s + Σ_s' P(s'|s,a) V_{t+1}(s')``,
  ``V_t(s) = log Σ_a exp Q_t(s,a)``, ``π_t(a|s) = exp(Q_t(s,a) − V_t(s))``.
* **Expected visitation** (Ziebart's forward pass): ``D_0`` the demonstrations' initial
  cells, ``D_{t+1}(s') = Σ_{s,a} D_t(s) π_t(a|s) P(s'|s,a)``, counts ``Σ_{t<H} D_t``.
* **Demonstrations' counts** f̃: each demonstration's cells ``s_0..s_{T−1}``, then the goal
  for the remaining ``H − T`` steps (the episode has ended in the absorbing goal); longer
  demonstrations are cut at H.
* **Ascent**: Adam on θ with the gradient divided by H (visitation frequencies), E
  (``config.episodes``, ``--episodes``) iterations.

The policy is *not* handed back to the actor-critic: the soft-optimal tabular policy for the
learned reward is evaluated directly — greedy ``argmax_a Q_0(s, a)`` (the first step's
Q, H steps to go) for the cell of the observation, or sampled from π_0
(``maxent_policy="soft"``). The checkpoint (``"kind": "maxent"``) holds the grid and
Q_0; :func:`rpcl.checkpoint.load_policy` rebuilds :class:`TabularPolicy` from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from scipy import sparse

from robots import RobotError, Task
from rpcl.actor_critic import NonFiniteError
from rpcl.baselines import BaselineConfig, demo_counts
from rpcl.config import RPCLConfig
from rpcl.demonstration_files import DemonstrationSet
from rpcl.loop import TrainingLoop

KIND = "maxent"


@dataclass(frozen=True)
class MaxEntConfig(BaselineConfig):
    """MaxEnt IRL settings.

    Attributes
    ----------
    bins
        Grid cells per observation dimension (position, velocity).
    model_samples
        States sampled per cell and action to estimate ``P(s'|s,a)``.
    horizon
        H, the finite horizon of soft value iteration and of the visitation counts.
    maxent_lr
        Adam learning rate of θ (on the gradient divided by H).
    maxent_l2
        λ of a Gaussian prior on θ: the ascent is on ``L(θ)/H − λ‖θ‖²/2`` (0: none).
    maxent_policy
        The evaluated policy: ``"greedy"`` argmax of Q_0, or ``"soft"`` samples of π_0.
    """

    bins: tuple[int, ...] = (20, 20)
    model_samples: int = 10
    horizon: int = 300
    maxent_lr: float = 0.05
    maxent_l2: float = 0.1
    maxent_policy: Literal["greedy", "soft"] = "greedy"

    def validate(self) -> None:
        super().validate()
        if len(self.bins) != 2 or any(int(b) < 2 for b in self.bins):
            self.bad("bins", "two grid sizes (position, velocity), each >= 2")
        for name in ("model_samples", "horizon"):
            if getattr(self, name) < 1:
                self.bad(name, "must be >= 1")
        if self.maxent_l2 < 0:
            self.bad("maxent_l2", "must be >= 0")
        if not self.maxent_lr > 0:
            self.bad("maxent_lr", "learning rates must be positive")


class Grid:
    """A regular grid over a box of observations; cell index ``i_0 · n_1 + i_1``.

    Observations outside the box fall in the nearest edge cell.
    """

    def __init__(self, low: np.ndarray, high: np.ndarray, bins: tuple[int, ...]) -> None:
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        self.bins = np.asarray(bins, dtype=np.int64)
        self.width = (self.high - self.low) / self.bins

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.bins))

    def cell(self, obs: np.ndarray) -> np.ndarray:
        """Cell index of each observation row ``(B, 2)`` -> ``(B,)``."""
        idx = np.floor((np.asarray(obs, dtype=np.float64) - self.low) / self.width)
        idx = np.clip(idx, 0, self.bins - 1).astype(np.int64)
        return idx[:, 0] * self.bins[1] + idx[:, 1]

    def sample(self, rng: np.random.Generator, per_cell: int) -> tuple[np.ndarray, np.ndarray]:
        """``per_cell`` uniform points in every cell: (points ``(n·k, 2)``, their cells)."""
        cells = np.repeat(np.arange(self.n_cells), per_cell)
        corner = np.stack([cells // self.bins[1], cells % self.bins[1]], axis=1) * self.width
        points = self.low + corner + rng.random((len(cells), 2)) * self.width
        return points, cells

    def as_dict(self) -> dict[str, list]:
        return {"low": self.low.tolist(), "high": self.high.tolist(), "bins": self.bins.tolist()}


class TabularPolicy:
    """A batched evaluation policy from a Q table over grid cells (the MaxEnt checkpoint).

    Parameters
    ----------
    grid
        The discretisation.
    q
        ``(n_cells, n_actions)`` soft Q-values (the goal state's row dropped).
    greedy
        ``argmax_a Q``; otherwise sample ``softmax(Q)``.
    seed
        Seeds the sampling.
    """

    name = "maxent"

    def __init__(self, grid: Grid, q: np.ndarray, greedy: bool = True, seed: int = 0) -> None:
        self.grid, self.q, self.greedy = grid, np.asarray(q, dtype=np.float64), greedy
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_checkpoint(cls, learner: dict[str, Any], greedy: bool = True) -> TabularPolicy:
        """From ``checkpoint["learner"]`` of a ``"kind": "maxent"`` run."""
        g = learner["grid"]
        greedy = greedy and learner["settings"]["maxent_policy"] == "greedy"
        return cls(Grid(g["low"], g["high"], tuple(g["bins"])), learner["q"], greedy)

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        pass

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        q = self.q[self.grid.cell(observation)]
        if self.greedy:
            return q.argmax(axis=1)
        p = np.exp(q - q.max(axis=1, keepdims=True))
        cdf = p.cumsum(axis=1)
        u = self.rng.random((len(cdf), 1)) * cdf[:, -1:]
        return np.minimum((cdf < u).sum(axis=1), q.shape[1] - 1)


class MaxEntIRL(TrainingLoop):
    """Ziebart et al. 2008 on the discretised MountainCar; same interface as the trainers.

    Parameters
    ----------
    task
        ``mountaincar`` (discrete actions) — the one task of Table 3 MaxEnt applies to.
    config
        E (``episodes``): likelihood-gradient iterations.
    settings
        :class:`MaxEntConfig`.
    demonstrations
        Recorded demonstrations (states; actions, when present, for the log-likelihood).
    seed
        Seeds the model's samples.
    """

    Settings = MaxEntConfig

    def __init__(
        self,
        task: Task,
        config: RPCLConfig,
        settings: MaxEntConfig,
        demonstrations: DemonstrationSet,
        seed: int = 0,
    ) -> None:
        if task.name != "mountaincar" or not task.action_spec.discrete:
            raise RobotError(
                f"maxent needs a tabular model: it runs on discrete mountaincar only, not "
                f"{task.task_id!r}"
            )
        self.task, self.config, self.settings, self.seed = task, config, settings, seed
        self.counts = demo_counts(demonstrations)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(17,)))
        self.grid = Grid(
            low=(task.min_position, -task.max_speed),
            high=(task.goal_position, task.max_speed),
            bins=tuple(settings.bins),
        )
        self.n_actions = task.action_spec.n
        self.goal = self.grid.n_cells  # the absorbing goal state's index
        self.n_states = self.grid.n_cells + 1
        self.env_steps = 0
        self.P = self.estimate_model()  # (S·A, S), row s·A + a
        self.f_demo, self.d0, self.demo_steps = self._demo_counts(demonstrations)
        # θ: one reward per state (one-hot features f_s), learned by Adam.
        self.theta = torch.zeros(self.n_states, dtype=torch.float64, requires_grad=True)
        self.optimizer = torch.optim.Adam([self.theta], lr=settings.maxent_lr)
        self.episode = 0  # gradient iterations done (the loop counter rpcl.train resumes)
        self.stopped_early = False
        self.last: dict[str, float] = {}

    # -- the model --------------------------------------------------------------------------
    def estimate_model(self) -> sparse.csr_matrix:
        """``P(s'|s,a)`` from ``model_samples`` simulator steps per cell and action."""
        k = self.settings.model_samples
        points, cells = self.grid.sample(self.rng, k)
        states = self.task.check_states(points)
        sim = self.task.make_simulator(len(states))
        S, A = self.n_states, self.n_actions
        rows, cols = [], []
        for a in range(A):
            sim.set_state(states)
            result = self.task.step(sim, np.full(len(states), a, dtype=np.int64))
            nxt = self.grid.cell(self.task.observe(sim.get_state()))
            nxt = np.where(result.reached, self.goal, nxt)
            rows.append(cells * A + a)
            cols.append(nxt)
            self.env_steps += len(states)
        rows.append(self.goal * A + np.arange(A))  # the goal is absorbing
        cols.append(np.full(A, self.goal))
        r, c = np.concatenate(rows), np.concatenate(cols)
        weight = np.where(r // A == self.goal, 1.0, 1.0 / k)
        return sparse.csr_matrix((weight, (r, c)), shape=(S * A, S))  # duplicates summed

    def _demo_counts(self, demos: DemonstrationSet) -> tuple[np.ndarray, np.ndarray, list]:
        """f̃ (per demonstration, goal-padded to H), D_0, and each demo's (cells, actions)."""
        H = self.settings.horizon
        f = np.zeros(self.n_states)
        d0 = np.zeros(self.n_states)
        steps = []
        actions = demos.actions or [None] * len(demos)
        for obs, terminated, act in zip(demos.observations(self.task), demos.terminated,
                                        actions, strict=True):  # fmt: skip
            cells = self.grid.cell(obs)
            if terminated:  # the last state ended the episode: the absorbing goal
                cells[-1] = self.goal
            path = np.concatenate([cells, np.full(max(H - len(cells), 0), cells[-1])])[:H]
            np.add.at(f, path, 1.0)
            d0[cells[0]] += 1.0
            if act is not None:
                T = min(len(act), H)
                steps.append((cells[:T], np.asarray(act[:T], dtype=np.int64)))
        return f / len(demos), d0 / len(demos), steps

    # -- soft value iteration and visitation ----------------------------------------------
    def soft_value_iteration(self, reward: np.ndarray) -> np.ndarray:
        """``log π_t(a|s)`` for ``t = 0..H−1``, shape ``(H, S, A)``; also sets ``self.q0``."""
        H, S, A = self.settings.horizon, self.n_states, self.n_actions
        log_pi = np.empty((H, S, A))
        V = np.zeros(S)
        for t in range(H - 1, -1, -1):
            Q = reward[:, None] + (self.P @ V).reshape(S, A)
            top = Q.max(axis=1)
            V = top + np.log(np.exp(Q - top[:, None]).sum(axis=1))  # log Σ_a exp Q
            log_pi[t] = Q - V[:, None]
        self.q0 = Q
        return log_pi

    def expected_visitation(self, log_pi: np.ndarray) -> np.ndarray:
        """``Σ_{t<H} D_t(s)`` from ``D_0`` forward through π_t and P (Ziebart's Alg. 1)."""
        D = self.d0.copy()
        total = np.zeros(self.n_states)
        PT = self.P.T.tocsr()
        for t in range(self.settings.horizon):
            total += D
            D = PT @ (D[:, None] * np.exp(log_pi[t])).reshape(-1)
        return total

    def log_likelihood(self, log_pi: np.ndarray) -> float:
        """Mean per-step ``log π_t(a*_t | s_t)`` of the demonstrations' actions (NaN if none)."""
        if not self.demo_steps:
            return float("nan")
        values = [log_pi[np.arange(len(c)), c, a] for c, a in self.demo_steps]
        return float(np.concatenate(values).mean())

    def reward(self) -> np.ndarray:
        """The learned reward ``θ_s`` per state; the last entry is the goal's."""
        return self.theta.detach().numpy().copy()

    def reward_grid(self) -> np.ndarray:
        """θ on the grid, shape ``bins`` (position × velocity), the goal left out."""
        return self.reward()[: self.grid.n_cells].reshape(tuple(self.grid.bins))

    # -- the loop ---------------------------------------------------------------------------
    def train_step(self) -> dict[str, Any]:
        """One ascent step on ``L(θ)`` along ``(f̃ − Σ_s D_s f_s) / H``."""
        self.episode += 1
        log_pi = self.soft_value_iteration(self.reward())
        gap = (self.f_demo - self.expected_visitation(log_pi)) / self.settings.horizon
        self.optimizer.zero_grad()
        ascent = gap - self.settings.maxent_l2 * self.reward()
        self.theta.grad = torch.as_tensor(-ascent)  # Adam minimises: descend −∇
        self.optimizer.step()
        if not torch.isfinite(self.theta).all():
            raise NonFiniteError("maxent reward is not finite")
        self.last = {
            "log_likelihood": self.log_likelihood(log_pi),
            "visitation_gap": float(np.abs(gap).sum()),
        }
        return {
            "episode": self.episode,
            "length": self.settings.horizon,
            "learned_return": self.last["log_likelihood"],
            "demonstrations": self.counts["demonstrations"],
            **self.last,
        }

    def tabular_policy(self, greedy: bool = True) -> TabularPolicy:
        """The soft-optimal tabular policy of the current reward (Q_0)."""
        self.soft_value_iteration(self.reward())
        return TabularPolicy(self.grid, self.q0[: self.grid.n_cells], greedy=greedy)

    def summary(self) -> dict[str, Any]:
        return {
            "episodes": 0,  # no episodes in the environment: the model's samples are steps
            "iterations": self.episode,
            "env_steps": self.env_steps,
            **self.counts,
            "stopped_early": self.stopped_early,
            **self.last,
        }

    def evaluation_state(self) -> dict[str, Any]:
        """What :func:`rpcl.checkpoint.load_policy` reads: the grid and Q_0 (and snapshots)."""
        self.soft_value_iteration(self.reward())
        return {
            "kind": KIND,
            "config": self.config.as_dict(),
            "settings": self.settings.as_dict(),
            "task": self.task.task_id,
            "episode": self.episode,
            "grid": self.grid.as_dict(),
            "q": self.q0[: self.grid.n_cells].copy(),
        }

    def state_dict(self) -> dict[str, Any]:
        return {
            **self.evaluation_state(),
            "seed": self.seed,
            "theta": self.theta.detach().clone(),
            "optimizer": self.optimizer.state_dict(),
            "episode": self.episode,
            "env_steps": self.env_steps,
            "last": dict(self.last),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        with torch.no_grad():
            self.theta.copy_(state["theta"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.episode = state["episode"]
        self.env_steps = state["env_steps"]
        self.last = dict(state["last"])
