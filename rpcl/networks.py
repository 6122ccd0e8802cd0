"""Networks: the reward g(s|φ) (eq. 1), the policy π_θ and the critic V̂.

All are small ReLU MLPs (the paper's sizes, e.g. policy 4-32-2 and reward 4-32-1 on the
cart-pole). Acting runs a NumPy copy of the policy weights: at a few microseconds per
call it keeps the simulator, not the network, the cost of a roll-out.
"""

from __future__ import annotations

from bisect import bisect_left
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from robots import ActionSpec

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class InputScaling(nn.Module):
    """``(x − center) / scale``: fixed, so a learned reward stays one function of the state.

    Always the first layer (identity by default), so checkpoints carry their scaling.
    """

    def __init__(self, inputs: int) -> None:
        super().__init__()
        self.register_buffer("center", torch.zeros(inputs))
        self.register_buffer("scale", torch.ones(inputs))

    def set(self, center: Sequence[float], scale: Sequence[float]) -> InputScaling:
        self.center.copy_(torch.as_tensor(np.asarray(center), dtype=torch.float32))
        self.scale.copy_(torch.as_tensor(np.asarray(scale), dtype=torch.float32))
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.center) / self.scale


def mlp(inputs: int, hidden: Sequence[int], outputs: int) -> nn.Sequential:
    """``InputScaling`` then ReLU layers of the given sizes, then a linear output."""
    layers: list[nn.Module] = [InputScaling(inputs)]
    size = inputs
    for h in hidden:
        layers += [nn.Linear(size, int(h)), nn.ReLU()]
        size = int(h)
    layers.append(nn.Linear(size, outputs))
    return nn.Sequential(*layers)


def action_features(spec: ActionSpec, actions: np.ndarray) -> torch.Tensor:
    """Actions as reward-network inputs: one-hot for a discrete space, the raw vector for a
    continuous one, shape ``(T, n or dim)``."""
    if spec.discrete:
        return nn.functional.one_hot(torch.as_tensor(actions, dtype=torch.long), spec.n).float()
    return torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(actions), -1))


class RewardNet(nn.Module):
    """``g(x|φ)`` of eq. 1, on the observation (or observation and action).

    ``scale="tanh"`` bounds the output in (-1, 1); ``"none"`` leaves it linear (the text).
    """

    def __init__(self, inputs: int, hidden: Sequence[int], scale: str = "tanh") -> None:
        super().__init__()
        self.net = mlp(inputs, hidden, 1)
        self.scale = scale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.net(x).squeeze(-1)
        return torch.tanh(out) if self.scale == "tanh" else out


class Policy(nn.Module):
    """π_θ(a|s): categorical logits for discrete actions; for continuous actions the
    network outputs a mean and a log standard deviation per dimension (the paper's
    2-128-2 on MountainCarContinuous), squashed into the action bounds when acting."""

    def __init__(
        self,
        inputs: int,
        hidden: Sequence[int],
        action: ActionSpec,
        init_log_std: float | None = None,
    ) -> None:
        super().__init__()
        self.action = action
        self.discrete = action.discrete
        self.dim = action.n if action.discrete else 2 * action.shape[0]
        self.net = mlp(inputs, hidden, self.dim)
        if init_log_std is not None and not self.discrete:
            with torch.no_grad():  # the log-std half of the output layer's bias
                self.net[-1].bias[self.dim // 2 :] = init_log_std
        if not self.discrete:
            self.register_buffer("low", torch.tensor(action.low, dtype=torch.float32))
            self.register_buffer("high", torch.tensor(action.high, dtype=torch.float32))

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        out = self.net(obs)
        if self.discrete:
            return torch.distributions.Categorical(logits=out)
        mean, log_std = out.chunk(2, dim=-1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
        return torch.distributions.Independent(torch.distributions.Normal(mean, std), 1)


def categorical_one(logits: np.ndarray, u01: float) -> int:
    """The action that :meth:`NumpyActor.sample` draws for one row of logits, given its
    uniform draw ``u01`` in [0, 1): inverse-CDF sampling of ``softmax(logits)`` without
    normalising, with the additions of a cumulative sum.

    Parameters
    ----------
    logits
        One row of the policy's output, shape ``(n,)``.
    u01
        The row's draw of ``rng.random()``.

    Returns
    -------
    int
        The action index, in ``0..n-1``.
    """
    cdf, acc = [], 0.0
    for x in np.exp(logits - max(logits.tolist())).tolist():  # cumsum's additions
        acc += x
        cdf.append(acc)
    u = u01 * acc
    # cdf is non-decreasing (exp >= 0): bisect counts its entries below u, as
    # (cdf < u).sum() does (0 when u or cdf is NaN, as there).
    return min(bisect_left(cdf, u), len(cdf) - 1)


class NumpyActor:
    """A frozen NumPy copy of a :class:`Policy` for fast acting (one row or a batch)."""

    def __init__(self, policy: Policy) -> None:
        linears = [m for m in policy.net if isinstance(m, nn.Linear)]
        scaling = policy.net[0]
        self.center = scaling.center.double().numpy().copy()
        self.inv_scale = 1.0 / scaling.scale.double().numpy()
        self.weights = [m.weight.detach().double().numpy().T.copy() for m in linears]
        self.biases = [m.bias.detach().double().numpy().copy() for m in linears]
        self.discrete = policy.discrete
        if not self.discrete:
            self.low = np.asarray(policy.action.low)
            self.high = np.asarray(policy.action.high)

    def forward(self, obs: np.ndarray) -> np.ndarray:
        h = (obs - self.center) * self.inv_scale
        W, b = self.weights, self.biases
        for i in range(len(W) - 1):
            h = h @ W[i]
            h += b[i]
            np.maximum(h, 0.0, out=h)
        h = h @ W[-1]
        h += b[-1]
        return h

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Sampled actions for a batch ``(B, obs_dim)``: ``(B,)`` ints or raw ``(B, dim)``."""
        out = self.forward(obs)
        if self.discrete:
            # Inverse-CDF sampling of softmax(out) without normalising the probabilities.
            if len(out) == 1:  # one row (training roll-outs): the same numbers, fewer calls
                # rng.random() is the same draw as rng.random((1, 1)) below.
                return np.array([categorical_one(out[0], rng.random())])
            cdf = np.exp(out - out.max(axis=1, keepdims=True)).cumsum(axis=1)
            u = rng.random((len(cdf), 1)) * cdf[:, -1:]
            return np.minimum((cdf < u).sum(axis=1), cdf.shape[1] - 1)
        d = out.shape[1] // 2
        mean, log_std = out[:, :d], out[:, d:]
        std = np.exp(np.clip(log_std, LOG_STD_MIN, LOG_STD_MAX))
        return mean + std * rng.standard_normal(mean.shape)

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        out = self.forward(obs)
        if self.discrete:
            return out.argmax(axis=1)
        return out[:, : out.shape[1] // 2]

    def to_env(self, raw: np.ndarray) -> np.ndarray:
        """Map a raw Gaussian sample to the action bounds (clipping, as the env would)."""
        return raw if self.discrete else np.clip(raw, self.low, self.high)


class Critic(nn.Module):
    """V̂(s), the critic of the advantage actor-critic (Section 3.3)."""

    def __init__(self, inputs: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.net = mlp(inputs, hidden, 1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)
