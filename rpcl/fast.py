"""Compiled one-copy training roll-outs: a whole sampled episode of a policy in one call.

:func:`rpcl.rollout.run_episode` costs a dozen small NumPy and Python calls per control
step around the physics (the policy's forward pass, the sampling, the task's step and
observation, the lists of the trajectory): on the cart-pole ~15 µs a step against ~2 µs of
``mj_step``. Where the task has a compiled one-copy step
(:meth:`robots.base.Task.one_copy_kernel`), :class:`CompiledEpisodes` runs the
episode loop in numba instead, and gives the same :class:`~rpcl.rollout.Trajectory`
bit for bit (``tests/rpcl/test_fast.py``, ``tests/test_fingerprint.py``):

* the forward pass of :class:`rpcl.networks.NumpyActor` with the same operations: the input
  scaling element by element, each layer's product by the *same* BLAS routine NumPy's
  ``matmul`` calls for a row times a matrix (``cblas_dgemv`` of the OpenBLAS NumPy loaded,
  with NumPy's arguments, so the same kernel and order of additions), the bias and ReLU
  element by element;
* the sampling of :func:`rpcl.networks.categorical_one` with the same draw of the same
  generator (numba draws ``rng.random()`` from the generator's own state). Its ``exp`` is
  libm's, which can differ from NumPy's vectorised ``exp`` in the last bit; the drawn
  action differs only where the draw lies within such a rounding of a CDF boundary, so
  where it lies within 1e-9 of one (relative), the step's action is computed again by
  :func:`~rpcl.networks.categorical_one` itself (NumPy's ``exp``), in object mode;
* a Gaussian policy's sample (one action dimension) as :meth:`rpcl.networks.NumpyActor.sample`
  then ``to_env`` draw it: the same ``rng.standard_normal()`` (numba's generator methods
  are NumPy's algorithms on the generator's own state), its standard deviation
  ``exp(clip(log σ))`` computed by NumPy itself in object mode (libm's ``exp`` and NumPy's
  differ in the last bit on ~5 % of inputs, and a continuous action has no boundary to
  recheck near), the mean plus σ times the draw, and the clip to the action bounds;
* the task's step and observation compiled by the task, which must equal its
  ``step_one`` and ``observe_one``.

Only sampled roll-outs run here (the learner's episodes and the sampled θ⁺ roll-outs) of
discrete policies and of one-dimensional Gaussian ones; greedy actors, wider actions and
tasks without a kernel keep the Python loop.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from robots import Task
from rpcl.networks import LOG_STD_MAX, LOG_STD_MIN, NumpyActor, categorical_one

# Relative distance of a draw from a CDF boundary under which the action is recomputed with
# NumPy's exp (libm's and NumPy's differ by a few units in the last place, ~1e-16).
BOUNDARY_TOL = 1e-9

_ROW_MAJOR, _TRANS = 101, 112  # CBLAS enums


@cache
def numpy_dgemv() -> Any | None:
    """``cblas_dgemv`` of the OpenBLAS that NumPy's ``matmul`` calls, or ``None``.

    NumPy's wheels bundle ``scipy-openblas`` (64-bit integers, ``scipy_cblas_dgemv64_``);
    the library is found among those the process has loaded (NumPy loaded it), so it is the
    same library, with the same kernel chosen for this CPU. Another NumPy build (another
    BLAS, or none) gives ``None``, and roll-outs stay in Python.
    """
    paths = []
    try:
        for line in Path("/proc/self/maps").read_text().splitlines():
            path = line.split()[-1] if len(line.split()) >= 6 else ""
            if "openblas" in Path(path).name.lower() and path not in paths:
                paths.append(path)
    except OSError:
        return None
    for path in paths:
        try:
            fn = ctypes.CDLL(path).scipy_cblas_dgemv64_
        except (OSError, AttributeError):
            continue
        i32, i64, f64, ptr = ctypes.c_int, ctypes.c_int64, ctypes.c_double, ctypes.c_uint64
        fn.argtypes = [i32, i32, i64, i64, f64, ptr, i64, ptr, i64, f64, ptr, i64]
        fn.restype = None
        return fn
    return None


@cache
def forward_kernel() -> Callable:
    """The compiled forward pass of :meth:`rpcl.networks.NumpyActor.forward` on one row.

    ``forward(obs, center, inv_scale, weights, biases, hidden, x)`` writes the network's
    output into ``hidden[-1]`` (``hidden[i]`` holds layer ``i``'s output, ``x`` the scaled
    input). Each weight matrix ``(k, m)`` must have ``k > 1`` and ``m > 1`` (NumPy's
    ``matmul`` takes another path for a vector or a scalar).
    """
    import numba

    gemv = numpy_dgemv()
    if gemv is None:
        raise ImportError("NumPy's cblas_dgemv (scipy-openblas) is not loaded")

    @numba.njit(cache=False)
    def forward(
        obs: np.ndarray,
        center: np.ndarray,
        inv_scale: np.ndarray,
        weights: tuple,
        biases: tuple,
        hidden: tuple,
        x: np.ndarray,
    ) -> None:
        for k in range(x.shape[0]):  # (obs - center) * inv_scale
            x[k] = (obs[k] - center[k]) * inv_scale[k]
        h_in = x
        last = len(weights) - 1
        for i in range(len(weights)):
            W, b, h = weights[i], biases[i], hidden[i]
            k, m = W.shape
            # h = h_in @ W as NumPy's matmul computes a (1, k) row times a (k, m) matrix.
            gemv(_ROW_MAJOR, _TRANS, k, m, 1.0, W.ctypes.data, m, h_in.ctypes.data, 1, 0.0,
                 h.ctypes.data, 1)  # fmt: skip
            for j in range(m):
                v = h[j] + b[j]
                if i < last and v < 0.0:  # np.maximum(h, 0.0): NaN stays NaN
                    v = 0.0
                h[j] = v
            h_in = h

    return forward


def _exact_action(logits: np.ndarray, u01: float) -> int:
    return categorical_one(logits.copy(), u01)


def _numpy_std(log_std: float) -> float:
    """σ of :meth:`rpcl.networks.NumpyActor.sample` for one row, with NumPy's own ``exp``."""
    return float(np.exp(np.clip(np.array([[log_std]]), LOG_STD_MIN, LOG_STD_MAX))[0, 0])


@cache
def action_kernels() -> tuple[Callable, Callable]:
    """The compiled draws of one action from the network's output ``out``, as
    ``choose(out, aux, rng, tol) -> (action, rechecked)``: a categorical policy's
    (``aux`` the CDF buffer, ``tol`` the boundary tolerance) and a one-dimensional
    Gaussian's (``aux`` its bounds ``(low, high)``); ``rechecked`` is 1 where NumPy decided."""
    import math

    import numba

    @numba.njit(cache=False)
    def categorical(
        out: np.ndarray, cdf: np.ndarray, rng: np.random.Generator, tol: float
    ) -> tuple[float, int]:
        # categorical_one: max as Python's max, cumulative sum, then count below u.
        n = out.shape[0]
        top = out[0]
        for k in range(1, n):
            if out[k] > top:
                top = out[k]
        acc = 0.0
        for k in range(n):
            acc += math.exp(out[k] - top)
            cdf[k] = acc
        u01 = rng.random()
        u = u01 * acc
        a = 0
        certain = math.isfinite(acc)
        for k in range(n):
            if cdf[k] < u:
                a += 1
            if abs(u - cdf[k]) <= tol * acc:
                certain = False
        if certain:
            return float(min(a, n - 1)), 0
        with numba.objmode(a="int64"):  # near a boundary (or not finite): NumPy's exp decides
            a = _exact_action(out, u01)
        return float(a), 1

    @numba.njit(cache=False)
    def gaussian(
        out: np.ndarray, bounds: np.ndarray, rng: np.random.Generator, tol: float
    ) -> tuple[float, int]:
        log_std = out[1]  # out = (mean, log σ)
        with numba.objmode(std="float64"):
            std = _numpy_std(log_std)
        raw = out[0] + std * rng.standard_normal()
        low, high = bounds[0], bounds[1]
        return (low if raw < low else (high if raw > high else raw)), 0  # np.clip: NaN stays

    return categorical, gaussian


@cache
def episode_kernel(step: Callable, choose: Callable) -> Callable:
    """The compiled episode loop around one task's compiled ``step`` (see
    :meth:`robots.base.Task.one_copy_kernel`) and one of :func:`action_kernels`, compiled
    on first use. Actions are stored as floats ``(limit, 1)``."""
    import numba

    forward = forward_kernel()

    @numba.njit(cache=False)
    def episode(
        args: tuple,
        center: np.ndarray,
        inv_scale: np.ndarray,
        weights: tuple,
        biases: tuple,
        hidden: tuple,
        x: np.ndarray,
        aux: np.ndarray,
        rng: np.random.Generator,
        limit: int,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        tol: float,
    ) -> tuple[int, bool, bool, bool, float, int]:
        out = hidden[len(hidden) - 1]
        failed = reached = truncated = False
        score = 0.0
        rechecked = 0
        T = 0
        for t in range(limit):
            forward(obs[t], center, inv_scale, weights, biases, hidden, x)
            a, recheck = choose(out, aux, rng, tol)
            rechecked += recheck
            reward, gained, failed, reached = step(args, a, obs[t + 1])
            actions[t, 0] = a
            rewards[t] = reward
            score += gained
            T = t + 1
            if failed or reached:
                reached = not failed
                break
            truncated = t == limit - 1
        return T, failed, reached, truncated, score, rechecked

    return episode


class CompiledEpisodes:
    """Compiled roll-outs of one task's one-copy simulator (see the module docstring).

    Parameters
    ----------
    task
        The task; it must have a compiled step (:meth:`available` says whether it does).
    sim
        Its one-copy simulator, kept for every episode.
    """

    def __init__(self, task: Task, sim: Any) -> None:
        self.task, self.sim = task, sim
        self.step, self.args = task.one_copy_kernel(sim)
        categorical, gaussian = action_kernels()
        # by the actor's kind: discrete (categorical draws) or not (Gaussian)
        self.kernels = {
            True: episode_kernel(self.step, categorical),
            False: episode_kernel(self.step, gaussian),
        }
        self.rechecked = 0  # steps whose action NumPy's exp decided (for the tests)
        self.tol = BOUNDARY_TOL  # a test sets 1.0: every action then decided by NumPy
        self._buffers: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}
        self._actor: NumpyActor | None = None
        self._actor_arrays: tuple[Any, ...] = ()

    def _episode(
        self, actor: NumpyActor, args: tuple, rng: np.random.Generator, limit: int,
        obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
    ) -> tuple[int, bool, bool, bool, float, int]:  # fmt: skip
        """The kernel of ``actor``'s kind over ``limit`` steps from ``obs[0]``."""
        center, inv, weights, biases, hidden, x, cdf = self._arrays(actor)
        if actor.discrete:
            aux = cdf
        else:
            aux = np.array([actor.low[0], actor.high[0]], dtype=np.float64)
        kernel = self.kernels[bool(actor.discrete)]
        return kernel(
            args, center, inv, weights, biases, hidden, x, aux, rng, limit, obs, actions,
            rewards, self.tol,
        )  # fmt: skip

    def warm_up(self, actor: NumpyActor) -> None:
        """Compile the kernels now, for ``actor``'s kind: one step on a throwaway copy of the
        task with a throwaway generator, so no state or draw of a real roll-out is touched
        and the first training episode's time is an episode's (numba compiles ~2 s)."""
        task = self.task
        sim = task.make_simulator(1)
        args = task.one_copy_kernel(sim)[1]
        sim.set_state(task.sample_initial_states(np.random.default_rng(0), 1))
        obs = np.empty((2, task.observation_dim))
        obs[0] = task.observe_one(sim)[0]
        rng = np.random.default_rng(0)
        self._episode(actor, args, rng, 1, obs, np.empty((1, 1)), np.empty(1))

    @staticmethod
    def available(task: Task, sim: Any) -> bool:
        """Whether ``task`` has a compiled one-copy step and NumPy's BLAS is reachable (and the
        action is discrete or one-dimensional)."""
        spec = task.action_spec
        if not (spec.discrete or tuple(spec.shape) == (1,)):
            return False
        try:
            import numba  # noqa: F401
        except ImportError:
            return False
        return numpy_dgemv() is not None and task.one_copy_kernel(sim) is not None

    @staticmethod
    def supports(actor: NumpyActor) -> bool:
        """A discrete or one-dimensional Gaussian actor whose every layer is a row times a
        matrix (both sides > 1)."""
        one_dim = actor.discrete or np.shape(actor.low) == (1,)
        return one_dim and all(W.shape[0] > 1 and W.shape[1] > 1 for W in actor.weights)

    def _arrays(self, actor: NumpyActor) -> tuple[Any, ...]:
        if actor is not self._actor:  # a new actor after every policy step: its layers
            weights = tuple(np.ascontiguousarray(W, dtype=np.float64) for W in actor.weights)
            biases = tuple(np.ascontiguousarray(b, dtype=np.float64) for b in actor.biases)
            hidden = tuple(np.empty(W.shape[1]) for W in weights)
            center = np.ascontiguousarray(np.broadcast_to(actor.center, weights[0].shape[:1]))
            inv = np.ascontiguousarray(np.broadcast_to(actor.inv_scale, weights[0].shape[:1]))
            x = np.empty(weights[0].shape[0])
            cdf = np.empty(weights[-1].shape[1])
            self._actor, self._actor_arrays = actor, (center, inv, weights, biases, hidden, x, cdf)
        return self._actor_arrays

    def run(self, actor: NumpyActor, rng: np.random.Generator, s0: np.ndarray) -> dict[str, Any]:
        """One sampled episode from full state ``s0``: :func:`rpcl.rollout.run_episode`
        with ``act = lambda o: actor.sample(o, rng)`` (then ``actor.to_env`` for a Gaussian
        actor), the same draws, and the fields of the same
        :class:`~rpcl.rollout.Trajectory` (``Trajectory(**fields)``)."""
        task, sim = self.task, self.sim
        limit = int(task.time_limit)
        key = (limit, task.observation_dim)
        if key not in self._buffers:
            self._buffers[key] = (
                np.empty((limit + 1, task.observation_dim)),
                np.empty((limit, 1)),  # the kernels store every action as a float
                np.empty(limit),
            )
        obs, actions, rewards = self._buffers[key]
        sim.set_state(s0.reshape(1, -1))
        obs[0] = task.observe_one(sim)[0]
        T, failed, reached, truncated, score, rechecked = self._episode(
            actor, self.args, rng, limit, obs, actions, rewards
        )
        self.rechecked += rechecked
        score += float(task.terminal_score(sim.get_state(), np.array([reached]))[0])
        return {
            "obs": obs[: T + 1].astype(np.float32),
            # as run_episode stacks them: integers of a discrete policy, rows of a Gaussian's
            "actions": actions[:T, 0].astype(np.int64) if actor.discrete else actions[:T].copy(),
            "env_rewards": rewards[:T].astype(np.float32),
            "failed": bool(failed),
            "reached": bool(reached),
            "truncated": bool(truncated),
            "score": score,
        }
