"""IRL and imitation baselines of the paper's Table 3 (Section 4): BC, GAIL, max-margin, MaxEnt.

Each baseline is one module, read beside its paper:

* :mod:`rpcl.baselines.bc` — behaviour cloning (supervised learning of the demonstrator's
  actions; the one baseline that needs recorded actions).
* :mod:`rpcl.baselines.gail` — GAIL (Ho & Ermon 2016): a discriminator's reward, learned
  concurrently, for the shared actor-critic.
* :mod:`rpcl.baselines.max_margin` — apprenticeship learning by the projection method
  (Abbeel & Ng 2004, Sec. 3.1): a linear reward ``w·φ(s)``, the same actor-critic inside.
* :mod:`rpcl.baselines.maxent` — maximum-entropy IRL (Ziebart et al. 2008) on a discretised
  MountainCar, with a tabular soft-optimal policy.

GAIL and max-margin subclass :class:`rpcl.actor_critic.ActorCritic`, so against RPCL they
differ only in the reward and its update. Every baseline takes its demonstrations as a
recorded :class:`rpcl.demonstration_files.DemonstrationSet` (``demo_episodes`` episodes drawn
from the training initial states, never the evaluation set) and reports in ``summary()``
how many it used (``demonstrations``, ``demo_transitions``) and how many environment steps
(``env_steps``) — RPCL's claim is that it needs few demonstrations.

Settings: the actor-critic and the policy network keep :class:`rpcl.config.RPCLConfig` (the
robot's paper defaults, e.g. ``policy_hidden``); what a baseline adds is a small frozen
dataclass of its own (:class:`BaselineConfig` and subclasses). Overrides come by name in one
dict (``rpcl train --set key=value``): :func:`split_overrides` sends each key to whichever of
the two declares it.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from robots import RobotError, Task
from rpcl.config import ConfigError, RPCLConfig, default_config, size_problem
from rpcl.config import parse_overrides as parse_config_overrides
from rpcl.demonstration_files import DemonstrationSet, load_demonstrations
from rpcl.demonstrations import record_demonstrations, training_initial_states
from rpcl.evaluation import Policy
from rpcl.schema import SchemaError, bad_choice, check_values, dataclass_types

__all__ = [
    "BASELINES",
    "BaselineConfig",
    "baseline_class",
    "baseline_config",
    "build_baseline",
    "collect_demonstrations",
    "demo_counts",
    "parse_overrides",
    "split_overrides",
]

# method name -> "module:class". Loaded lazily: ``method in BASELINES`` costs nothing.
BASELINES: dict[str, str] = {
    "bc": "rpcl.baselines.bc:BehaviourCloning",
    "gail": "rpcl.baselines.gail:GAIL",
    "max-margin": "rpcl.baselines.max_margin:MaxMargin",
    "maxent": "rpcl.baselines.maxent:MaxEntIRL",
}

# RPCLConfig defaults a baseline changes. BC and MaxEnt run no actor-critic episodes: their
# loop is supervised epochs (BC) or likelihood-gradient iterations (MaxEnt), and E
# (``episodes`` / ``--episodes``) counts those iterations instead.
RPCL_DEFAULTS: dict[str, dict[str, Any]] = {
    "bc": {"episodes": 100},
    "maxent": {"episodes": 200},
}


@dataclass(frozen=True)
class BaselineConfig:
    """Settings every baseline shares: where its demonstrations come from.

    Attributes
    ----------
    demo_episodes
        Demonstration episodes used (default 20: the number RPCL asks for in E = 5000
        episodes with K = 1, one per Fibonacci-scheduled reward step).
    demo_file
        A recorded set (``rpcl record``) to take the first ``demo_episodes`` episodes from;
        empty: record them now from ``task.training_rng(seed)`` with the demonstrator.
    """

    demo_episodes: int = 20
    demo_file: str = ""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`rpcl.config.ConfigError` naming the first bad setting."""
        for f in fields(self):  # every integer setting within its documented maximum
            if (why := size_problem(f.name, getattr(self, f.name))) is not None:
                self.bad(f.name, why)
        if self.demo_episodes < 1:
            self.bad("demo_episodes", "need at least one demonstration episode")
        if (choice := bad_choice(self)) is not None:  # a Literal field's value
            self.bad(*choice)

    def bad(self, name: str, why: str) -> None:
        raise ConfigError(f"hyper-parameter {name}={getattr(self, name)!r}: {why}")

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def field_names(cls) -> set[str]:
        return {f.name for f in fields(cls)}


def baseline_class(method: str) -> type:
    """The trainer class of baseline ``method`` (imported on first use)."""
    if method not in BASELINES:
        raise RobotError(f"unknown baseline {method!r}; choose one of {sorted(BASELINES)}")
    module, _, name = BASELINES[method].partition(":")
    return getattr(importlib.import_module(module), name)


def settings_class(method: str) -> type[BaselineConfig]:
    """The settings dataclass of baseline ``method`` (its trainer's ``Settings``)."""
    return baseline_class(method).Settings


def split_overrides(method: str, overrides: dict[str, Any]) -> tuple[dict, dict]:
    """Split one override dict into (baseline settings, RPCLConfig fields) by name.

    The baselines' setting names never repeat an RPCLConfig field, so each key has one home;
    a key in neither is left for :func:`rpcl.config.make_config` to reject with the list of
    known names.
    """
    own = settings_class(method).field_names()
    mine = {k: v for k, v in overrides.items() if k in own}
    rest = {k: v for k, v in overrides.items() if k not in own}
    return mine, rest


def baseline_config(
    task: Task, method: str, overrides: dict[str, Any] | None = None
) -> tuple[RPCLConfig, BaselineConfig]:
    """The actor-critic configuration (robot defaults) and the baseline's own settings."""
    mine, rest = split_overrides(method, dict(overrides or {}))
    try:
        config = default_config(task.name, **{**RPCL_DEFAULTS.get(method, {}), **rest})
    except ConfigError as exc:
        raise _with_own_names(exc, method) from None
    try:
        typed = check_values(mine, setting_types(method), f"{method} setting")
    except SchemaError as exc:
        raise ConfigError(str(exc)) from None
    settings = settings_class(method)(**typed)
    return config, settings


def setting_types(method: str) -> dict[str, Any]:
    """``{name: type}`` of the settings ``method`` adds to :class:`RPCLConfig` (none for
    the actor-critic methods)."""
    if method not in BASELINES:
        return {}
    return dataclass_types(settings_class(method))


def parse_overrides(method: str, pairs: list[str] | None) -> dict[str, Any]:
    """``--set key=value`` strings for ``method``: its own settings and every hyper-parameter
    of :class:`RPCLConfig`, typed by their fields (one grammar, :mod:`rpcl.schema`).

    Raises
    ------
    ConfigError
        A malformed item, an unknown key (the message lists both kinds of names), a value
        of the wrong type.
    """
    what = "hyper-parameter" if method not in BASELINES else f"hyper-parameter or {method} setting"
    return parse_config_overrides(pairs, setting_types(method), what)


def _with_own_names(exc: ConfigError, method: str) -> ConfigError:
    """An unknown-key error that also lists the baseline's own setting names."""
    if "unknown hyper-parameter" not in str(exc):
        return exc
    return ConfigError(f"{exc}; {method} settings: {sorted(settings_class(method).field_names())}")


def collect_demonstrations(
    task: Task,
    settings: BaselineConfig,
    demonstrator: Callable[[], Policy] | None,
    name: str | None,
    seed: int,
    *,
    need_actions: bool = False,
) -> DemonstrationSet:
    """The ``settings.demo_episodes`` demonstrations a baseline learns from.

    Parameters
    ----------
    task
        The task.
    settings
        ``demo_episodes`` and ``demo_file``.
    demonstrator
        Builds the demonstrator policy (wiring supplies it: the learner never imports
        ``controllers``); needed unless ``demo_file`` is given.
    name
        The demonstrator's name (recorded in the set).
    seed
        Training seed: the initial states are ``task.training_rng(seed)``'s first draws.
    need_actions
        Refuse a set without recorded actions (behaviour cloning).

    Returns
    -------
    DemonstrationSet
        ``demo_episodes`` episodes, with actions when recorded.
    """
    n = settings.demo_episodes
    if settings.demo_file:
        # Provenance: the file must hold this task's demonstrations by the demonstrator
        # named (with its parameters), or the run would be recorded as learning from
        # another demonstrator than it did.
        expected: dict[str, Any] = {}
        if name is not None:
            expected["demonstrator"] = name
            if demonstrator is not None:
                policy = demonstrator()
                if hasattr(policy, "params"):
                    expected["params"] = policy.params()
        demos = load_demonstrations(settings.demo_file, task=task, **expected)
        if len(demos) < n:
            raise ConfigError(
                f"hyper-parameter demo_episodes={n}: {settings.demo_file} holds only "
                f"{len(demos)} episodes"
            )
        demos = dataclasses.replace(
            demos,
            initial_states=demos.initial_states[:n],
            trajectories=demos.trajectories[:n],
            actions=None if demos.actions is None else demos.actions[:n],
            terminated=demos.terminated[:n],
        )
    else:
        if demonstrator is None:
            raise RobotError("this baseline needs --demonstrator NAME (or --set demo_file=...)")
        policy = demonstrator()
        params = policy.params() if hasattr(policy, "params") else {}
        demos = record_demonstrations(
            task,
            policy,
            training_initial_states(task, n, seed),
            name=name or "demonstrator",
            params=params,
            record_actions=True,
            seed=seed,
        )
    if need_actions and demos.actions is None:
        raise RobotError("behaviour cloning needs recorded actions; the demonstrations have none")
    return demos


def demo_counts(demos: DemonstrationSet) -> dict[str, int]:
    """``{"demonstrations": episodes, "demo_transitions": transitions}`` of a set."""
    return {"demonstrations": len(demos), "demo_transitions": int(demos.lengths.sum())}


def build_baseline(
    task: Task,
    method: str,
    config: RPCLConfig,
    settings: BaselineConfig,
    demonstrator: Callable[[], Policy] | None,
    demonstrator_name: str | None,
    seed: int = 0,
) -> Any:
    """Record (or load) the demonstrations and build baseline ``method``'s trainer."""
    cls = baseline_class(method)
    demos = collect_demonstrations(
        task,
        settings,
        demonstrator,
        demonstrator_name,
        seed,
        need_actions=getattr(cls, "needs_actions", False),
    )
    return cls(task, config, settings, demos, seed)
