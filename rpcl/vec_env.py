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
        self._steps = np.zeros(B, dtype=np.int64)
        self._held = np.zeros(B, dtype=bool)  # ended, held in s_T (termination-free)
        self._obs: list[list[np.ndarray]] = [[] for _ in range(B)]
        self._acts: list[list[np.ndarray]] = [[] for _ in range(B)]
        self._rewards: list[list[float]] = [[] for _ in range(B)]
        self._score = np.zeros(B)

    # -- VecEnv -------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        state = np.stack([self.draw_s0() for _ in range(self.num_envs)])
        self.sim.set_state(state)
        obs = self.task.observe(self.sim.get_state()).astype(np.float32)
        for i in range(self.num_envs):
            self._start(i, obs[i])
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        task, B, held = self.task, self.num_envs, self._held
        a = self.task.check_action(self._actions, B)  # discrete: ints; continuous: clipped
        if held.any():
            a = np.where(held.reshape(-1, *[1] * (a.ndim - 1)), task.null_action(B), a)
        before = self.sim.get_state()
        result = task.step(self.sim, a)
        state = self.sim.get_state()
        if held.any():  # held copies stay in their terminal state
            state[held] = before[held]
            self.sim.set_state(state, rows=held)
        obs = task.observe(state).astype(np.float32)
        rewards = np.where(held, task.absorbing_reward, result.reward).astype(np.float32)
        active = ~held
        self.env_steps += int(active.sum())
        self._steps += 1
        ended = active & (result.failed | result.reached)
        terminated = ended & (not task.absorbing)
        truncated = ~terminated & (self._steps >= task.time_limit)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(B)]
        for i in np.flatnonzero(active):
            self._obs[i].append(obs[i])
            self._acts[i].append(a[i])
            self._rewards[i].append(float(result.reward[i]))
            self._score[i] += float(result.score[i])
        for i in np.flatnonzero(ended | (dones & active)):
            failed = bool(ended[i] and result.failed[i])
            self._finish(i, state[i], failed=failed, reached=bool(ended[i]) and not failed)
        self._held = held | (ended & bool(task.absorbing))
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i])
        if dones.any():  # per-copy reset, in copy order
            fresh = state.copy()
            for i in np.flatnonzero(dones):
                fresh[i] = self.draw_s0()
            self.sim.set_state(fresh, rows=dones)
            new_obs = task.observe(self.sim.get_state()).astype(np.float32)
            for i in np.flatnonzero(dones):
                obs[i] = new_obs[i]
                self._start(i, new_obs[i])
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

    def _start(self, i: int, obs: np.ndarray) -> None:
        self._steps[i] = 0
        self._held[i] = False
        self._obs[i], self._acts[i], self._rewards[i] = [obs], [], []
        self._score[i] = 0.0

    def _finish(self, i: int, state: np.ndarray, failed: bool, reached: bool) -> None:
        """Close copy ``i``'s episode record (as :func:`rpcl.rollout.run_episode` does)."""
        score = self._score[i] + float(
            self.task.terminal_score(state[None], np.array([not failed]))[0]
        )
        T = len(self._acts[i])
        self.finished.append(
            Trajectory(
                obs=np.asarray(self._obs[i], dtype=np.float32),
                actions=np.asarray(self._acts[i]),
                env_rewards=np.asarray(self._rewards[i], dtype=np.float32),
                failed=failed,
                reached=reached,
                truncated=not (failed or reached) and T >= self.task.time_limit,
                score=score,
            )
        )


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
