"""A task's B-copy simulator as a stable-baselines3 ``VecEnv``, and its two wrappers.

:class:`TaskVecEnv` steps all ``B`` copies with one call of the task's batched step (one
``mj_step`` per physics step for every copy of a MuJoCo robot) and resets each copy on its
own when its episode ends, from the next initial state of a given stream. It is what
:mod:`rpcl.sb3`'s learners collect from, and it records every finished episode as a
:class:`rpcl.rollout.Trajectory` (the policy's episodes handed to the reward learner).

Episodes are those of :func:`rpcl.rollout.run_episode`: an episode ends when the task says
the copy failed or reached its goal (``terminated``) or at ``task.time_limit`` steps
(``truncated``, with ``TimeLimit.truncated`` and the ``terminal_observation`` SB3 bootstraps
from). On a termination-free version (``task.absorbing``) a copy that ended is held in its
final state until the time limit, as :class:`rpcl.envs.RobotEnv` holds it; each held step
pays ``task.absorbing_reward`` and its recorded trajectory stops at the terminal event.

:class:`SourceRewards` replaces the environment's reward by a reward source's
(:mod:`rpcl.rewards`): the policy learner behind it sees g(s|φ) only.
:class:`ScaledObservations` centres and scales the observations the policy sees by the
task's stated bounds (``input_scaling="task"``), as the actor-critic's input layer does.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper

from robots import Task
from rpcl.rewards import RewardSource
from rpcl.rollout import Trajectory


def task_spaces(task: Task) -> tuple[gym.spaces.Box, gym.spaces.Space]:
    """The observation and action spaces of ``task`` (float32 observations)."""
    spec = task.action_spec
    if spec.discrete:
        action: gym.spaces.Space = gym.spaces.Discrete(spec.n)
    else:
        action = gym.spaces.Box(
            np.array(spec.low, dtype=np.float32), np.array(spec.high, dtype=np.float32)
        )
    n = task.observation_dim
    return gym.spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32), action


class TaskVecEnv(VecEnv):
    """``B`` copies of ``task`` in one batched simulator, reset copy by copy.

    Parameters
    ----------
    task
        The task (with its action variant and termination-free version).
    n_envs
        ``B``, the number of copies.
    draw_s0
        Gives the next full initial state (one row); called in copy order at :meth:`reset`
        and for every copy whose episode ended, in copy order, after each step.

    Attributes
    ----------
    finished
        The episodes finished since :meth:`pop_finished` was last called, in the order
        they ended (copy order within a step).
    env_steps
        Control steps simulated (held steps of an ended copy are not simulated).
    """

    def __init__(self, task: Task, n_envs: int, draw_s0: Callable[[], np.ndarray]) -> None:
        observation_space, action_space = task_spaces(task)
        self.render_mode = None  # SB3 reads it; the simulator renders through rpcl.envs
        super().__init__(n_envs, observation_space, action_space)
        self.task, self.draw_s0 = task, draw_s0
        self.sim = task.make_simulator(n_envs)
        self.discrete = task.action_spec.discrete
        self.finished: list[Trajectory] = []
        self.env_steps = 0
        self._actions: np.ndarray | None = None
        B = n_envs
        self._steps = np.zeros(B, dtype=np.int64)  # control steps, held ones included
        self._held = np.zeros(B, dtype=bool)  # ended, held in s_T (termination-free)
        self._score = np.zeros(B)
        # The episodes being recorded, one column per copy: row t of copy i is its step t
        # (written for all copies at once, copied out when the episode ends).
        self._length = np.zeros(B, dtype=np.int64)  # transitions recorded
        rows, shape = 64, () if self.discrete else task.action_spec.shape  # rows: grown on demand
        self._obs_log = np.zeros((rows, B, task.observation_dim), dtype=np.float32)
        self._act_log = np.zeros((rows, B, *shape), dtype=np.int64 if self.discrete else float)
        self._reward_log = np.zeros((rows, B), dtype=np.float32)

    # -- VecEnv -------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        state = np.stack([self.draw_s0() for _ in range(self.num_envs)])
        self.sim.set_state(state)
        obs = self.task.observe(self.sim.get_state()).astype(np.float32)
        self._start(np.ones(self.num_envs, dtype=bool), obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        task, B, held = self.task, self.num_envs, self._held
        a = self.task.check_action(self._actions, B)  # discrete: ints; continuous: clipped
        holding = held.any()  # only on a termination-free version
        if holding:
            a = np.where(held.reshape(-1, *[1] * (a.ndim - 1)), task.null_action(B), a)
            before = self.sim.get_state()
        result = task.step(self.sim, a)
        state = self.sim.get_state()
        if holding:  # held copies stay in their terminal state
            state[held] = before[held]
            self.sim.set_state(state, rows=held)
        obs = task.observe(state).astype(np.float32)
        rewards = result.reward.astype(np.float32)
        active = ~held
        if holding:
            rewards[held] = task.absorbing_reward
        self._record(active, obs, a, result.reward, result.score)
        self._steps += 1
        ended = active & (result.failed | result.reached)
        terminated = ended & (not task.absorbing)
        truncated = ~terminated & (self._steps >= task.time_limit)
        dones = terminated | truncated
        closing = ended | (dones & active)
        if closing.any():
            self._finish(np.flatnonzero(closing), state, result.failed & ended, ended)
        if task.absorbing:
            self._held = held | ended
        infos: list[dict[str, Any]] = [{} for _ in range(B)]
        if dones.any():  # per-copy reset, in copy order
            rows = np.flatnonzero(dones)
            for i in rows:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            fresh = state.copy()
            for i in rows:
                fresh[i] = self.draw_s0()
            self.sim.set_state(fresh, rows=dones)
            obs[rows] = task.observe(self.sim.get_state()[rows]).astype(np.float32)
            self._start(dones, obs)
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        raise NotImplementedError("TaskVecEnv has no per-copy environments to call")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else list(indices)

    # -- the episodes ---------------------------------------------------------------------------
    def pop_finished(self) -> list[Trajectory]:
        """The episodes finished since the last call, and forget them."""
        out, self.finished = self.finished, []
        return out

    def _start(self, rows: np.ndarray, obs: np.ndarray) -> None:
        """Begin the episodes of the copies ``rows`` (a mask) at observations ``obs[rows]``."""
        self._steps[rows] = 0
        self._held[rows] = False
        self._score[rows] = 0.0
        self._length[rows] = 0
        self._obs_log[0, rows] = obs[rows]

    def _record(
        self, active: np.ndarray, obs: np.ndarray, a: np.ndarray, reward: np.ndarray,
        score: np.ndarray,
    ) -> None:  # fmt: skip
        """Append a step to the episodes of the ``active`` copies (all but the held ones)."""
        if len(self._obs_log) <= self._length.max() + 1:  # room for another step: grow
            grow = max(len(self._obs_log), 64)
            self._obs_log = _extended(self._obs_log, grow)
            self._act_log = _extended(self._act_log, grow)
            self._reward_log = _extended(self._reward_log, grow)
        rows = np.flatnonzero(active)
        t = self._length[rows]
        self._act_log[t, rows] = a[rows]
        self._reward_log[t, rows] = reward[rows]
        self._obs_log[t + 1, rows] = obs[rows]
        self._score[rows] += score[rows]
        self._length[rows] += 1
        self.env_steps += len(rows)

    def _finish(
        self, rows: np.ndarray, state: np.ndarray, failed: np.ndarray, ended: np.ndarray
    ) -> None:
        """Close the episode records of copies ``rows``, in copy order (as
        :func:`rpcl.rollout.run_episode` closes one); ``failed``/``ended`` over all copies."""
        reached_rows = ended[rows] & ~failed[rows]  # as rpcl.rollout.run_batch passes it
        final = self._score[rows] + self.task.terminal_score(state[rows], reached_rows)
        for i, score in zip(rows, final, strict=True):
            T = int(self._length[i])
            reached = bool(ended[i] and not failed[i])
            self.finished.append(
                Trajectory(
                    obs=self._obs_log[: T + 1, i].copy(),
                    actions=self._act_log[:T, i].copy(),
                    env_rewards=self._reward_log[:T, i].copy(),
                    failed=bool(failed[i]),
                    reached=reached,
                    truncated=not (failed[i] or reached) and T >= self.task.time_limit,
                    score=score,
                )
            )


def _extended(log: np.ndarray, steps: int) -> np.ndarray:
    """``log`` with ``steps`` more (zero) rows."""
    return np.concatenate([log, np.zeros((steps, *log.shape[1:]), dtype=log.dtype)])


class SourceRewards(VecEnvWrapper):
    """The rewards of a :class:`rpcl.rewards.RewardSource` in place of the environment's.

    The reward of a transition ``(s_t, a_t, s_{t+1})`` is
    ``source.transition_rewards(s_t, a_t, s_{t+1}, env)``; at an episode's end ``s_{t+1}``
    is the terminal observation, not the next episode's first. Only the environment-reward
    source reads ``env``; ``source`` may be changed between steps (``self.source``).
    """

    def __init__(self, venv: VecEnv, source: RewardSource | None = None) -> None:
        super().__init__(venv)
        self.source = source
        self._last: np.ndarray | None = None
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._last = self.venv.reset()
        return self._last

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, env_rewards, dones, infos = self.venv.step_wait()
        following = obs.copy()
        for i in np.flatnonzero(dones):
            following[i] = infos[i]["terminal_observation"]
        rewards = self.source.transition_rewards(self._last, self._actions, following, env_rewards)
        self._last = obs
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos


class ScaledObservations(VecEnvWrapper):
    """Observations ``(o − center) / scale`` (terminal observations too), fixed scaling."""

    def __init__(self, venv: VecEnv, center: np.ndarray, scale: np.ndarray) -> None:
        super().__init__(venv)
        self.center = np.asarray(center, dtype=np.float32)
        self.scale = np.asarray(scale, dtype=np.float32)

    def scaled(self, obs: np.ndarray) -> np.ndarray:
        return ((np.asarray(obs, dtype=np.float32) - self.center) / self.scale).astype(np.float32)

    def reset(self) -> np.ndarray:
        return self.scaled(self.venv.reset())

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = self.scaled(infos[i]["terminal_observation"])
        return self.scaled(obs), rewards, dones, infos
