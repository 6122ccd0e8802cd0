"""stable-baselines3's PPO, SAC and DQN as RPCL policy learners (:mod:`rpcl.policy_learner`).

``--set policy_learner=ppo|sac|dqn`` trains θ with that algorithm instead of Algorithm 1's
actor-critic, on the same reward source (:mod:`rpcl.rewards`: g(s|φ), a control, or the
environment's reward for ``--method ac-env``). ``--set sb3.KEY=VALUE`` passes a keyword
argument to the algorithm's constructor (``sb3.n_steps=1024``, ``sb3.learning_rate=3e-4``,
``sb3.policy_kwargs={"net_arch":[64,64]}``); ``sb3.n_envs`` is the number of copies of the
vector environment. Unset, the algorithm's own defaults hold, except ``gamma`` (the run's
γ) and the rows of :data:`DEFAULTS`.

How it runs
    The algorithm collects from :class:`rpcl.vec_env.TaskVecEnv` (the task's B-copy
    simulator, initial states from the run's training stream) through
    :class:`rpcl.vec_env.SourceRewards`, so it sees the source's rewards only, and learns on
    its own schedule (PPO every ``n_steps × n_envs`` steps, SAC and DQN every
    ``train_freq`` steps). SB3's ``learn`` runs in a worker thread that hands each finished
    episode to :meth:`SB3Learner.learn_episode` through a callback and waits there until the
    main thread asks for the next one: the two threads never run at once, so the reward
    step (lines 19-32) runs between two environment steps, with θ as it is then (θ⁺ = θ:
    nothing changes θ while the worker waits), and a run is deterministic per seed. E counts
    these episodes; ``env_steps`` counts every simulated control step (episodes still
    running at the end included) and the θ⁺ roll-outs; ``sb3_num_timesteps`` the steps SB3
    learned from (a termination-free task's held steps included).

Checkpoints (weights only, never SB3's pickled zip)
    :meth:`SB3Learner.state_dict` is a plain dict: ``policy`` (the SB3 policy's
    ``state_dict``: tensors), ``sb3_optimizers`` (``{name: optimizer state_dict}``),
    ``sb3_log_ent_coef`` (SAC's entropy coefficient tensor, or None), ``sb3_num_timesteps``
    and ``sb3_n_updates`` (ints), ``rng`` and ``s0_rng`` (NumPy generator states),
    ``torch_rng`` (a tensor) and ``env_steps`` (int). A resumed run continues from these
    weights and counters with an empty replay (or roll-out) buffer and fresh episodes, so
    it is not bit-identical to an uninterrupted run.
"""

from __future__ import annotations

import queue
import threading
from typing import Any

import numpy as np
import torch

from robots import Task
from rpcl.config import ConfigError, RPCLConfig
from rpcl.rewards import RewardSource
from rpcl.rollout import Trajectory, run_episodes
from rpcl.schema import SchemaError, check_value

# Settings rpcl sets itself (or that would break the contract): not settable with sb3.KEY.
RESERVED = ("policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model")
OWN_KEYS = {"n_envs": int}  # keys of the sb3 table that are not the algorithm's
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {"n_envs": 8, "n_steps": 256},  # 2048 steps per update, as SB3's 1 × 2048
    "sac": {"n_envs": 1},
    "dqn": {"n_envs": 1},
}


def algorithm(kind: str) -> type:
    """The SB3 class of ``kind`` (one line naming it when stable-baselines3 is missing)."""
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise ConfigError(
            f"policy_learner={kind!r} needs stable-baselines3, which is not installed "
            "(pip install 'stable-baselines3==2.9.2')"
        ) from None
    return {"ppo": sb3.PPO, "sac": sb3.SAC, "dqn": sb3.DQN}[kind]


def check_policy_learner(task: Task, config: RPCLConfig) -> None:
    """The policy learner fits ``task``'s actions and its ``sb3`` settings are the
    algorithm's, each of its type; raise :class:`ConfigError` naming the first that is not."""
    kind = config.policy_learner
    if kind == "ac":
        if config.sb3:
            raise ConfigError(
                f"sb3 settings {sorted(config.sb3)} apply to policy_learner=ppo, sac or dqn, not ac"
            )
        return
    discrete = task.action_spec.discrete
    if kind == "sac" and discrete:
        raise ConfigError(
            f"policy_learner=sac needs continuous actions; {task.task_id} has discrete ones "
            "(use ppo or dqn, or a -continuous variant)"
        )
    if kind == "dqn" and not discrete:
        raise ConfigError(
            f"policy_learner=dqn needs discrete actions; {task.task_id} has continuous ones "
            "(use ppo or sac)"
        )
    cls = algorithm(kind)
    types = {**constructor_types(cls), **OWN_KEYS}
    for key, value in config.sb3.items():
        if key in RESERVED:
            raise ConfigError(f"sb3.{key} is set by rpcl itself and cannot be given")
        if key not in types:
            raise ConfigError(
                f"unknown sb3 setting {key!r} for {cls.__name__}; known: {', '.join(sorted(types))}"
            )
        try:
            check_value(value, types[key])
        except SchemaError as exc:
            raise ConfigError(f"sb3.{key}={value!r}: {exc}") from None
    n_envs = settings(config)[1]
    if n_envs < 1:
        raise ConfigError(f"sb3.n_envs={n_envs}: must be >= 1")


def constructor_types(cls: type) -> dict[str, Any]:
    """``{keyword: type}`` of an SB3 algorithm's constructor, :data:`RESERVED` left out.

    Read parameter by parameter (``typing.get_type_hints`` fails on the whole signature:
    one annotation names ``VecEnv``, imported only for type checkers); an annotation given
    as text is ``Any``, left to SB3.
    """
    import inspect

    out = {}
    for name, p in inspect.signature(cls.__init__).parameters.items():
        if name in ("self", *RESERVED) or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        unknown = p.annotation is inspect.Parameter.empty or isinstance(p.annotation, str)
        out[name] = Any if unknown else p.annotation
    return out


def settings(config: RPCLConfig) -> tuple[dict[str, Any], int]:
    """The algorithm's keyword arguments and the number of copies for ``config``."""
    values = {"gamma": config.gamma, **DEFAULTS[config.policy_learner], **config.sb3}
    n_envs = int(values.pop("n_envs"))
    return values, n_envs


def build_model(task: Task, config: RPCLConfig, seed: int, draw_s0: Any) -> tuple[Any, Any, Any]:
    """``(model, vec, rewards)``: the SB3 algorithm on ``task``'s vector environment, the
    :class:`~rpcl.vec_env.TaskVecEnv` and its :class:`~rpcl.vec_env.SourceRewards`."""
    from rpcl.vec_env import ScaledObservations, SourceRewards, TaskVecEnv

    kwargs, n_envs = settings(config)
    vec = TaskVecEnv(task, n_envs, draw_s0)
    rewards = SourceRewards(vec)
    env = rewards
    if config.input_scaling == "task":
        env = ScaledObservations(rewards, *task.observation_normalizer())
    model = algorithm(config.policy_learner)(
        "MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kwargs
    )
    return model, vec, rewards


def act_function(model: Any, config: RPCLConfig, task: Task, greedy: bool) -> Any:
    """Batched ``obs -> action`` of ``model``'s policy, as the task takes them."""
    center, scale = task.observation_normalizer()
    center, scale = np.asarray(center, np.float32), np.asarray(scale, np.float32)
    scaled = config.input_scaling == "task"

    def act(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        x = (x - center) / scale if scaled else x
        action, _ = model.predict(x.astype(np.float32), deterministic=greedy)
        return task.check_action(action, len(obs))

    return act


class EvaluationPolicy:
    """A trained SB3 policy as a batched evaluation policy (greedy: deterministic actions)."""

    def __init__(self, model: Any, config: RPCLConfig, task: Task, greedy: bool = True) -> None:
        self.model = model
        self._act = act_function(model, config, task, greedy)

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        pass

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        return self._act(observation)


def evaluation_model(task: Task, config: RPCLConfig) -> Any:
    """An untrained model of ``config``'s algorithm on ``task``, to load a policy's weights
    into (``rpcl.checkpoint.load_policy``)."""
    draw = lambda: task.sample_initial_states(np.random.default_rng(0), 1)[0]  # noqa: E731
    return build_model(task, config, 0, draw)[0]


class SB3Learner:
    """A stable-baselines3 algorithm as a policy learner (see the module docstring).

    Parameters
    ----------
    task, config, seed
        As :class:`rpcl.actor_critic.ActorCritic`; ``config.policy_learner`` names the
        algorithm and ``config.sb3`` its settings.
    """

    def __init__(self, task: Task, config: RPCLConfig, seed: int = 0) -> None:
        check_policy_learner(task, config)
        self.task, self.config, self.seed = task, config, seed
        torch.set_num_threads(1)  # see rpcl.actor_critic: one run, one thread
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
        self.s0_rng = task.training_rng(seed)
        self.model, self.vec, self.reward_env = build_model(task, config, seed, self.draw_s0)
        self.plus_steps = 0
        self._batch_sims: dict[int, Any] = {}
        self._thread: threading.Thread | None = None
        self._to_main: queue.Queue = queue.Queue()
        self._to_worker: queue.Queue = queue.Queue()
        self._resumed = False

    @property
    def policy(self) -> torch.nn.Module:
        """The SB3 policy network (its ``state_dict`` is what checkpoints store)."""
        return self.model.policy

    @property
    def env_steps(self) -> int:
        return self.vec.env_steps + self.plus_steps

    @property
    def sb3_num_timesteps(self) -> int:
        """The steps SB3 learned from, every copy's: on a termination-free (``-absorbing``)
        task the held steps too, which :attr:`env_steps` leaves out (they are not simulated)."""
        return int(self.model.num_timesteps)

    def draw_s0(self) -> np.ndarray:
        return self.task.sample_initial_states(self.s0_rng, 1)[0]

    # -- lines 15-18 ----------------------------------------------------------------------------
    def learn_episode(self, rewards: RewardSource) -> tuple[Trajectory, dict[str, Any]]:
        """The next episode SB3 finishes while learning from ``rewards`` (lines 15-18)."""
        self.reward_env.source = rewards
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="sb3-learn", daemon=True)
            self._thread.start()
        else:
            self._to_worker.put("go")
        kind, payload = self._to_main.get()
        if kind == "error":
            self._thread = None
            raise payload
        if kind == "done":  # learn returned by itself (total_timesteps reached)
            self._thread = None
            raise RuntimeError(f"{self.config.policy_learner}: SB3's learn ended early")
        g = rewards.step_rewards(payload).double().numpy()
        learned = float(np.sum(g * self.config.gamma ** np.arange(len(g))))
        return payload, {"learned_return": learned}

    def _work(self) -> None:
        """The worker thread: SB3's ``learn``, each finished episode handed to the main thread."""
        from stable_baselines3.common.callbacks import BaseCallback

        torch.set_num_threads(1)  # a new thread has the default count
        learner = self

        class HandOver(BaseCallback):
            def _on_step(self) -> bool:
                for traj in learner.vec.pop_finished():
                    learner._to_main.put(("episode", traj))
                    if learner._to_worker.get() != "go":
                        return False
                return True

        try:
            self.model.learn(
                total_timesteps=self.total_timesteps(),
                callback=HandOver(),
                reset_num_timesteps=not self._resumed,
                progress_bar=False,
            )
            self._to_main.put(("done", None))
        except BaseException as exc:  # handed to the main thread, raised there
            self._to_main.put(("error", exc))

    def total_timesteps(self) -> int:
        """SB3's ``total_timesteps``: E episodes of at most ``time_limit`` steps, and the
        episodes still running on the other copies (DQN's ε schedule spans a fraction of it;
        the run ends after E episodes, before it)."""
        return (self.config.episodes + self.vec.num_envs) * int(self.task.time_limit)

    # -- line 23 and 27 --------------------------------------------------------------------------
    def freeze(self) -> Any:
        """θ⁺ ← θ: the model itself, which does not change while the worker waits."""
        return self.model

    def plus_rollouts(
        self, plus: Any, s0: np.ndarray, greedy: bool, record_states: bool = False
    ) -> list[Trajectory]:
        """θ⁺ from each row of ``s0``, stepped together (``model.predict``, deterministic
        when greedy)."""
        B = len(s0)
        if B not in self._batch_sims:
            self._batch_sims[B] = self.task.make_simulator(B)
        act = act_function(plus, self.config, self.task, greedy)
        trajs = run_episodes(self.task, self._batch_sims[B], act, s0, record_states)
        self.plus_steps += sum(t.length for t in trajs)
        return trajs

    def close(self) -> None:
        """End the worker thread (SB3's ``learn`` returns at its next callback)."""
        if self._thread is not None and self._thread.is_alive():
            self._to_worker.put("stop")
            self._to_main.get()
            self._thread.join(timeout=10)
        self._thread = None

    # -- checkpoints -----------------------------------------------------------------------------
    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        p = self.model.policy
        out = {}
        for name in ("optimizer",):
            if hasattr(p, name):
                out["policy"] = getattr(p, name)
        for part in ("actor", "critic"):
            module = getattr(p, part, None)
            if module is not None and getattr(module, "optimizer", None) is not None:
                out[part] = module.optimizer
        if getattr(self.model, "ent_coef_optimizer", None) is not None:
            out["ent_coef"] = self.model.ent_coef_optimizer
        return out

    def state_dict(self) -> dict[str, Any]:
        log_ent = getattr(self.model, "log_ent_coef", None)
        return {
            "policy": self.model.policy.state_dict(),
            "sb3_optimizers": {k: o.state_dict() for k, o in self._optimizers().items()},
            "sb3_log_ent_coef": None if log_ent is None else log_ent.detach().clone(),
            "sb3_num_timesteps": self.sb3_num_timesteps,
            "sb3_n_updates": int(getattr(self.model, "_n_updates", 0)),
            "rng": self.rng.bit_generator.state,
            "s0_rng": self.s0_rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "env_steps": self.env_steps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.model.policy.load_state_dict(state["policy"])
        optimizers = self._optimizers()
        for name, opt_state in state["sb3_optimizers"].items():
            optimizers[name].load_state_dict(opt_state)
        if state.get("sb3_log_ent_coef") is not None:
            with torch.no_grad():
                self.model.log_ent_coef.copy_(state["sb3_log_ent_coef"])
        self.model.num_timesteps = state["sb3_num_timesteps"]
        self.model._n_updates = state["sb3_n_updates"]
        self.rng.bit_generator.state = state["rng"]
        self.s0_rng.bit_generator.state = state["s0_rng"]
        torch.set_rng_state(state["torch_rng"])
        self.vec.env_steps, self.plus_steps = state["env_steps"], 0
        self._resumed = True
