"""The task interface every robot implements, and the batched MuJoCo simulator.

A :class:`Task` says everything the rest of the harness needs to know about one robot:
what the policy observes, which actions exist and how they become MuJoCo controls, the
control period, the seeded initial-state distribution, when an episode ends, and how it
is scored. Physical constants are not here: they live in the robot's ``model.xml``.

All task functions work on *batches*: a state array has shape ``(B, state_dim)``. One
code path serves a single gymnasium environment (``B = 1``), training, and the fast
evaluation of a thousand initial states at once.
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

# Seeds: the fixed evaluation set and training draw from disjoint SeedSequence streams.
EVALUATION_SEED = 20_240_601
EVALUATION_SIZE = 1000
_EVALUATION_STREAM = 0
_TRAINING_STREAM = 1
_PROBE_STREAM = 2  # the reward diagnostics' probe states: never trained on, never scored
_VALIDATION_STREAM = 3  # where configurations are chosen (never the evaluation set)
ABSORBING_SUFFIX = "-absorbing"


class RobotError(ValueError):
    """A robot, its model or an input to it is invalid. The message names the problem."""


class RobotWarning(UserWarning):
    """A registered robot is left out (the loader's plug-in checks failed); the message
    names the robot, the file to change and the fix. Given once per process, on one line."""


@dataclass(frozen=True)
class ActionSpec:
    """One action space of a task.

    Attributes
    ----------
    name
        ``"discrete"`` or ``"continuous"`` (a task may define others).
    n
        Number of discrete actions, or ``None`` for a continuous space.
    low, high
        Bounds of a continuous action (shape ``(dim,)``); ``None`` for discrete.
    """

    name: str
    n: int | None = None
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None

    @property
    def discrete(self) -> bool:
        return self.n is not None

    @property
    def shape(self) -> tuple[int, ...]:
        return () if self.discrete else (len(self.low or ()),)


@dataclass
class StepResult:
    """What one control period did to each episode of a batch (arrays of shape ``(B,)``)."""

    reward: np.ndarray  # the environment reward: only AC-with-env-reward and evaluation see it
    score: np.ndarray  # increment of the evaluation score
    failed: np.ndarray  # the episode ends here in failure
    reached: np.ndarray  # the episode ends here in success


class Simulator(ABC):
    """A batch of ``B`` independent copies of a robot, stepped together."""

    batch_size: int

    @abstractmethod
    def get_state(self) -> np.ndarray:
        """Return a copy of the state, shape ``(B, state_dim)``."""

    @abstractmethod
    def set_state(self, state: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Set the state of all copies, or of the copies in boolean mask ``rows``."""


class Task(ABC):
    """A robot and its task. Subclass it next to the robot's ``model.xml``.

    Class attributes a subclass sets
    --------------------------------
    name : str
        Registry name (``rpcl robots`` lists it), lower case.
    env_name : str
        CamelCase stem of the gymnasium id ``rpcl/<env_name>-v0``.
    observation_names : tuple of str
        The features the policy sees, in order.
    state_names : tuple of str
        The components of the full simulator state, in order.
    actions : dict of str to ActionSpec
        Action spaces by variant; the first is the default.
    time_limit : int
        Control steps after which an episode is truncated.
    survival : bool
        True where success means lasting to the time limit without failing.
    higher_is_better : bool
        Direction of the evaluation score.
    score_name : str
        What the score measures, for tables.
    score_cap : float or None
        Best possible score, where one exists (e.g. the time limit of a survival task).
    """

    name: ClassVar[str]
    env_name: ClassVar[str]
    observation_names: ClassVar[tuple[str, ...]]
    state_names: ClassVar[tuple[str, ...]]
    actions: ClassVar[dict[str, ActionSpec]]
    time_limit: ClassVar[int]
    control_period: ClassVar[float]
    survival: ClassVar[bool]
    higher_is_better: ClassVar[bool] = True
    score_name: ClassVar[str] = "score"
    score_cap: ClassVar[float | None] = None
    description: ClassVar[str] = ""
    # Typical centre and spread of each observation feature, from the task's own bounds;
    # learners may use them to put network inputs on a common scale (None: 0 and 1).
    observation_center: ClassVar[tuple[float, ...] | None] = None
    observation_scale: ClassVar[tuple[float, ...] | None] = None
    # ``(low, high)`` of each observation feature where the task has bounds: the gymnasium
    # observation space's (None: Box(-inf, inf), which gymnasium's check_env warns about).
    observation_bounds: ClassVar[tuple[tuple[float, ...], tuple[float, ...]] | None] = None
    # The termination-free version (task id ``<task>-absorbing``): a fixed horizon of
    # ``time_limit`` steps in which a terminal event (failure, goal) makes the state
    # absorbing until the horizon. It keeps whatever reward that state earns, so under a
    # constant reward ending early neither earns nor costs anything and termination cannot
    # do a learned reward's work. Tasks opt in; ``absorbing_reward`` is the environment
    # reward of an absorbed step (what AC with the environment reward sees there).
    supports_absorbing: ClassVar[bool] = False
    absorbing_reward: ClassVar[float] = 0.0
    absorbing: bool = False  # set per instance by :meth:`make_absorbing`
    # Other definitions of the task's environment reward and rules (task id
    # ``<robot>[-variant]-<version>[-absorbing]``): version -> what it changes, one line.
    # ``version`` is ``None`` for the robot's first definition.
    versions: ClassVar[dict[str, str]] = {}
    version: str | None = None  # set per instance by :meth:`use_version`

    def __init__(self, variant: str | None = None) -> None:
        variant = variant or next(iter(self.actions))
        if variant not in self.actions:
            raise RobotError(
                f"robot {self.name!r} has no action variant {variant!r}; "
                f"choose one of {sorted(self.actions)}"
            )
        self.variant = variant
        self.action_spec = self.actions[variant]

    def make_absorbing(self) -> Task:
        """Switch this task to its termination-free version (see ``supports_absorbing``)."""
        if not self.supports_absorbing:
            raise RobotError(
                f"robot {self.name!r} has no termination-free ('{ABSORBING_SUFFIX[1:]}') "
                "version; tasks with one: see `rpcl robots`"
            )
        self.absorbing = True
        return self

    def use_version(self, version: str) -> Task:
        """Switch this task to another definition of its reward (see ``versions``)."""
        if version not in self.versions:
            raise RobotError(
                f"robot {self.name!r} has no version {version!r}; "
                f"choose one of {sorted(self.versions) or 'none'}"
            )
        self.version = version
        return self

    # -- identity -----------------------------------------------------------------------
    @property
    def task_id(self) -> str:
        """``name`` for the default variant, ``name-variant`` otherwise; then ``-version``
        for another reward version, and ``-absorbing`` for the termination-free version."""
        return self.name + self._id_suffix

    @property
    def gym_id(self) -> str:
        return f"rpcl/{self.env_name}{self._id_suffix}-v0"

    @property
    def _id_suffix(self) -> str:
        default = next(iter(self.actions))
        suffix = "" if self.variant == default else f"-{self.variant}"
        suffix += f"-{self.version}" if self.version else ""
        return suffix + (ABSORBING_SUFFIX if self.absorbing else "")

    def absorbed_steps(self, length: int, ended: bool) -> int:
        """Steps an episode of ``length`` control steps spends absorbed in its terminal
        state before the horizon: ``time_limit - length`` on the termination-free version
        when it ended by a terminal event (``ended``), else 0."""
        return max(self.time_limit - length, 0) if self.absorbing and ended else 0

    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    @property
    def observation_dim(self) -> int:
        return len(self.observation_names)

    def observation_normalizer(self) -> tuple[np.ndarray, np.ndarray]:
        """``(center, scale)`` of the observation features (zeros and ones if unstated)."""
        n = self.observation_dim
        center = np.zeros(n) if self.observation_center is None else self.observation_center
        scale = np.ones(n) if self.observation_scale is None else self.observation_scale
        return np.asarray(center, dtype=np.float64), np.asarray(scale, dtype=np.float64)

    # -- initial states -----------------------------------------------------------------
    @abstractmethod
    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` initial states, shape ``(n, state_dim)``, from the task's distribution."""

    def evaluation_states(self, n: int = EVALUATION_SIZE) -> np.ndarray:
        """The fixed, seeded evaluation set (its first ``n`` states). Never used for training."""
        if not 1 <= n <= EVALUATION_SIZE:
            raise RobotError(f"evaluation set size must be in [1, {EVALUATION_SIZE}], got {n}")
        return self._evaluation_set[:n].copy()

    @cached_property
    def _evaluation_set(self) -> np.ndarray:
        seq = np.random.SeedSequence(EVALUATION_SEED, spawn_key=(_EVALUATION_STREAM,))
        states = self.sample_initial_states(np.random.default_rng(seq), EVALUATION_SIZE)
        return np.ascontiguousarray(states, dtype=np.float64)

    def evaluation_hash(self, n: int = EVALUATION_SIZE) -> str:
        """A stable hash of the first ``n`` evaluation states (robot, shape and values)."""
        return states_hash(self.name, self.evaluation_states(n))

    def validation_states(self, n: int = 200) -> np.ndarray:
        """States drawn from the training distribution on their own seed stream: what a
        configuration is chosen by (never the evaluation set, never a training stream)."""
        seq = np.random.SeedSequence(EVALUATION_SEED, spawn_key=(_VALIDATION_STREAM,))
        return self.sample_initial_states(np.random.default_rng(seq), n)

    def probe_rng(self, purpose: int = 0) -> np.random.Generator:
        """A generator of the reward diagnostics' probe sets (one per ``purpose``): disjoint
        from the evaluation set and from every training stream."""
        seq = np.random.SeedSequence(EVALUATION_SEED, spawn_key=(_PROBE_STREAM, purpose))
        return np.random.default_rng(seq)

    def training_rng(self, seed: int) -> np.random.Generator:
        """The generator training draws initial states from: disjoint from the evaluation set."""
        seq = np.random.SeedSequence(seed, spawn_key=(_TRAINING_STREAM,))
        return np.random.default_rng(seq)

    def check_states(self, states: Any) -> np.ndarray:
        """Return ``states`` as a ``(B, state_dim)`` float array, or raise a clear error."""
        arr = np.asarray(states, dtype=np.float64)
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.state_dim:
            raise RobotError(
                f"{self.name}: an initial state has {self.state_dim} components "
                f"{self.state_names}, got an array of shape {np.shape(states)}"
            )
        if not np.all(np.isfinite(arr)):
            raise RobotError(f"{self.name}: initial state contains NaN or inf")
        return arr

    # -- dynamics -----------------------------------------------------------------------
    @abstractmethod
    def make_simulator(self, batch_size: int) -> Simulator:
        """A simulator of ``batch_size`` independent copies."""

    @abstractmethod
    def observe(self, state: np.ndarray) -> np.ndarray:
        """Observation features of a batch of states, shape ``(B, observation_dim)``."""

    @abstractmethod
    def step(self, sim: Simulator, action: np.ndarray) -> StepResult:
        """Apply one batch of actions for one control period and report the outcome."""

    def step_one(self, sim: Simulator, action: np.ndarray) -> tuple[float, float, bool, bool]:
        """:meth:`step` on a one-copy simulator, as ``(reward, score, failed, reached)``.

        Training rolls out one copy a step at a time; a task may override this to skip
        the batch's arrays (:class:`StepResult`) on that hot path. An override must give
        exactly the values :meth:`step` gives (the fingerprint tests check training).
        """
        r = self.step(sim, action)
        return float(r.reward[0]), float(r.score[0]), bool(r.failed[0]), bool(r.reached[0])

    def observe_one(self, sim: Simulator) -> np.ndarray:
        """``observe(sim.get_state())`` of a one-copy simulator, shape ``(1, obs_dim)``.

        Overridable, like :meth:`step_one`, with the same values.
        """
        return self.observe(sim.get_state())

    def one_copy_kernel(self, sim: Simulator) -> tuple[Callable, tuple] | None:
        """A compiled one-copy control step for training roll-outs, or ``None`` (the default:
        training steps through :meth:`step_one` and :meth:`observe_one`).

        A task that has one returns ``(step, args)``: ``step`` a numba-compiled function
        ``step(args, action, obs) -> (reward, score, failed, reached)`` that takes one
        control step of ``sim`` (the one-copy simulator ``args`` was built from, whose state
        it reads and writes in place) with the action's one value ``action`` (a float: the
        index of a discrete action, the value of a one-dimensional continuous one) and
        writes the observation after the step into the row ``obs``. It must give exactly
        what :meth:`step_one` then :meth:`observe_one` give, bit for bit
        (``tests/robots/test_one_copy.py``); :mod:`rpcl.fast` runs whole episodes through it.
        """
        return None

    def terminal_score(self, state: np.ndarray, reached: np.ndarray) -> np.ndarray:
        """Score added at the end of each episode (zero unless the task overrides it).

        ``state`` is the state each episode ended in, ``reached`` whether it ended at its
        goal (false where it failed or the time limit cut it), as every roll-out passes it
        (:func:`rpcl.rollout.run_batch`, :func:`rpcl.rollout.run_episode`)."""
        return np.zeros(len(state))

    def null_action(self, batch_size: int) -> np.ndarray:
        """A valid action for every row (used for rows whose episode already ended)."""
        if self.action_spec.discrete:
            return np.zeros(batch_size, dtype=np.int64)
        return np.zeros((batch_size, *self.action_spec.shape))

    def check_action(self, action: Any, batch_size: int) -> np.ndarray:
        """Validate a batch of actions and return it as a new array: ``int64`` indices of a
        discrete action set, ``float64`` values clipped to the bounds of a continuous one."""
        spec = self.action_spec
        if spec.discrete:
            arr = np.asarray(action).reshape(batch_size)
            if not np.issubdtype(arr.dtype, np.integer):
                if not np.all(np.equal(np.mod(arr, 1), 0)):
                    raise RobotError(f"{self.task_id}: discrete actions must be integers")
            if np.any((arr < 0) | (arr >= spec.n)):
                raise RobotError(f"{self.task_id}: discrete action outside [0, {spec.n})")
            return arr.astype(np.int64)
        arr = np.asarray(action, dtype=np.float64).reshape(batch_size, *spec.shape)
        if not np.all(np.isfinite(arr)):
            raise RobotError(f"{self.task_id}: action contains NaN or inf")
        return np.clip(arr, spec.low, spec.high)

    # -- models -------------------------------------------------------------------------
    model_path: ClassVar[Path | None] = None

    def pinocchio_model(self) -> Any:
        """The Pinocchio model built from the same MJCF (``None`` for non-rigid-body tasks)."""
        return None

    def state_renderer(self, height: int, width: int) -> Any:
        """A renderer of this task's states, for a task not drawn from an MJCF: an object with
        ``frame(state) -> (height, width, 3) uint8`` image and ``close()``.

        The default raises: a MuJoCo robot is drawn by MuJoCo's renderer from its model
        (``rpcl.rendering.StateRenderer``), and overriding this is how any other task is
        drawn (MountainCar draws gymnasium's picture). Raise :class:`RobotError` naming
        the fix where it cannot draw here (e.g. a missing package).
        """
        raise RobotError(f"{self.task_id} has no renderer of its own")

    def describe(self) -> dict[str, Any]:
        """A summary for ``rpcl robots`` and result metadata."""
        spec = self.action_spec
        return {
            "robot": self.name,
            "task": self.task_id,
            "gym_id": self.gym_id,
            "observation": list(self.observation_names),
            "action": (f"Discrete({spec.n})" if spec.discrete else f"Box{spec.shape}"),
            "control_period_s": self.control_period,
            "time_limit": self.time_limit,
            "score": self.score_name,
            "higher_is_better": self.higher_is_better,
            "termination": (
                f"fixed horizon: absorbing until step {self.time_limit}"
                if self.absorbing
                else "ends at a terminal event"
            ),
        }

    def probe_box(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the observation box the reward diagnostics probe: the stated
        centre ± scale of each feature (:meth:`observation_normalizer`). Tasks whose
        interesting region lies elsewhere override it."""
        center, scale = self.observation_normalizer()
        return center - scale, center + scale


def states_hash(robot: str, states: np.ndarray) -> str:
    """Hash of a set of initial states: robot name, shape, and values rounded to 1e-12."""
    arr = np.ascontiguousarray(np.round(np.asarray(states, dtype=np.float64), 12))
    h = hashlib.sha256()
    h.update(robot.encode())
    h.update(str(arr.shape).encode())
    h.update(arr.tobytes())
    return h.hexdigest()[:16]
