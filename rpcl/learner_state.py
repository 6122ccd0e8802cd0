"""What a checkpoint's learner state must hold, per learner kind: one declarative table each.

:func:`rpcl.checkpoint.load_checkpoint` checks the ``learner`` table of every checkpoint it
reads against these tables before anything is built from it, so a field of the wrong type
or out of range (``episode = -1``, ``rho = "x"``, ``inventory = [1, 2, 3]``) is refused in
one line naming the field, instead of failing inside ``load_state_dict`` or, worse,
resuming into a run that silently rewrites its curve and snapshots.

A state's ``kind`` (what the learner's ``state_dict`` writes: its class name, or
``"maxent"``) names its table; a snapshot (``rpcl.checkpoint.save_snapshot``) has no
``kind`` and is read against :data:`SNAPSHOT`. Every field of a table is type-checked when
present; all of them must be there to resume training (``resume=True`` in
:func:`check_learner_state`), only those marked ``evaluate=True`` to evaluate the policy
(``task`` and ``config``; :func:`rpcl.checkpoint.load_policy` names a missing policy).
Fields a table does not list are left to the learner (they are not read here).

Adding a learner kind is one entry in :data:`LEARNER_KINDS` (the fields its
``state_dict`` writes, most often ``{**ACTOR_CRITIC, ...}``). An RPCL state's table is its
policy learner's fields (``config.policy_learner``: :data:`ACTOR_CRITIC` or
:data:`SB3_POLICY`) with the reward learner's (:data:`REWARD_LEARNER`), from
:data:`RPCL_BY_POLICY_LEARNER`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

__all__ = [
    "ACTOR_CRITIC",
    "LEARNER_KINDS",
    "MAX_COUNT",
    "MAX_SCHEDULE_INDEX",
    "REWARD_LEARNER",
    "RPCL_BY_POLICY_LEARNER",
    "SB3_POLICY",
    "SNAPSHOT",
    "Field",
    "check_learner_state",
]

# Counters (episodes, environment steps, reward updates) are below this: 2**53, the largest
# integer every reader (JSON, float64 curves) holds exactly.
MAX_COUNT = 2**53
# The Fibonacci schedule's index (Algorithm 1, line 22): F(100) ~ 3.5e20 episodes, beyond any
# run; a larger index would make the schedule compute Fibonacci numbers without end.
MAX_SCHEDULE_INDEX = 100


@dataclass(frozen=True)
class Field:
    """One field of a learner state: a check that returns why a value is wrong (or None)."""

    check: Callable[[Any], str | None]
    evaluate: bool = False  # needed to evaluate the policy (else only to resume)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _count(v: Any) -> str | None:
    if not _is_int(v):
        return f"expected an integer, found {_kind(v)}"
    return None if 0 <= v < MAX_COUNT else f"must be in [0, 2**53), found {v}"


def _int_in(low: int, high: int) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        if not _is_int(v):
            return f"expected an integer, found {_kind(v)}"
        return None if low <= v <= high else f"must be in [{low}, {high}], found {v}"

    return check


def _integer(v: Any) -> str | None:
    return None if _is_int(v) else f"expected an integer, found {_kind(v)}"


def _probability(v: Any) -> str | None:
    if not isinstance(v, float | int) or isinstance(v, bool):
        return f"expected a number, found {_kind(v)}"
    return None if 0.0 <= v < 1.0 else f"must be in [0, 1), found {v!r}"


def _text(v: Any) -> str | None:
    return None if isinstance(v, str) else f"expected a string, found {_kind(v)}"


def _table(v: Any) -> str | None:
    if isinstance(v, dict):
        return None
    return f"expected a table, found {_kind(v)}"


def _weights(v: Any) -> str | None:
    """A module's ``state_dict``: parameter names to tensors (shapes: ``load_weights``)."""
    if isinstance(v, dict) and all(
        isinstance(k, str) and isinstance(t, torch.Tensor) for k, t in v.items()
    ):
        return None
    return "must map parameter names to tensors"


def _optional(check: Callable[[Any], str | None]) -> Callable[[Any], str | None]:
    return lambda v: None if v is None else check(v)


def _optimizer(v: Any) -> str | None:
    """A ``torch.optim`` state dict: ``state`` (a table) and ``param_groups`` (a list)."""
    if (
        isinstance(v, dict)
        and isinstance(v.get("state"), dict)
        and isinstance(v.get("param_groups"), list)
        and all(isinstance(g, dict) for g in v["param_groups"])
    ):
        return None
    return "expected an optimiser state (a table with 'state' and 'param_groups')"


def _numpy_rng(v: Any) -> str | None:
    """``Generator.bit_generator.state``: ``{"bit_generator": name, "state": {...}, ...}``."""
    if isinstance(v, dict) and isinstance(v.get("bit_generator"), str):
        if isinstance(v.get("state"), dict):
            return None
    return "expected a NumPy bit-generator state (a table with 'bit_generator' and 'state')"


def _torch_rng(v: Any) -> str | None:
    if isinstance(v, torch.Tensor) and v.dtype == torch.uint8 and v.dim() == 1:
        return None
    return "expected torch's generator state (a 1-D uint8 tensor)"


def _numbers(v: Any) -> str | None:
    """A list of numbers (margins, accuracies, distances: as the learner saved them, so a
    non-finite one it met is kept)."""
    if not isinstance(v, list | tuple):
        return f"expected a list of numbers, found {_kind(v)}"
    for i, x in enumerate(v):
        if not isinstance(x, float | int) or isinstance(x, bool):
            return f"item {i + 1} is {_short(x)}, not a number"
    return None


def _array(v: Any) -> str | None:
    if isinstance(v, np.ndarray) and v.dtype.kind in "biuf":
        return None
    return f"expected a numeric array, found {_kind(v)}"


def _inventory(v: Any) -> str | None:
    """The RPCL inventory M: trajectories (``inventory="states"``) or None (``"returns"``)."""
    from rpcl.rollout import Trajectory  # rollout imports the simulation: only when checked

    if not isinstance(v, list):
        return f"expected a list of trajectories, found {_kind(v)}"
    for i, item in enumerate(v):
        if item is not None and not isinstance(item, Trajectory):
            return f"item {i + 1} is {_short(item)}, not a trajectory (or null)"
        if item is not None and (
            not isinstance(item.obs, np.ndarray)
            or not isinstance(item.actions, np.ndarray)
            or item.obs.ndim != 2
            or len(item.obs) != len(item.actions) + 1
        ):
            return f"item {i + 1} is a trajectory whose observations do not match its actions"
    return None


# -- the tables -----------------------------------------------------------------------------
# What every policy-network checkpoint holds (rpcl.checkpoint.load_policy reads these).
_POLICY = {
    "task": Field(_text, evaluate=True),
    "config": Field(_table, evaluate=True),
    "episode": Field(_count),
    "policy": Field(_weights),  # its absence is load_policy's to name
}
SNAPSHOT: dict[str, Field] = {**_POLICY, "reward": Field(_optional(_weights))}

# rpcl.actor_critic.ActorCritic.state_dict
ACTOR_CRITIC: dict[str, Field] = {
    **_POLICY,
    "seed": Field(_integer),
    "critic": Field(_weights),
    "policy_opt": Field(_optimizer),
    "critic_opt": Field(_optimizer),
    "rng": Field(_numpy_rng),
    "s0_rng": Field(_numpy_rng),
    "torch_rng": Field(_torch_rng),
    "env_steps": Field(_count),
    "demonstrator_env_steps": Field(_optional(_count)),  # absent from older checkpoints
    "demonstrations_used": Field(_count),
}

# rpcl.sb3.SB3PolicyLearner.state_dict beside RPCL's own fields: the SB3 policy's tensors,
# its optimisers, counters and generators (never SB3's pickled zip)
SB3_POLICY: dict[str, Field] = {
    **_POLICY,
    "seed": Field(_integer),
    "sb3_optimizers": Field(
        lambda v: (
            None
            if isinstance(v, dict) and all(_optimizer(o) is None for o in v.values())
            else "expected a table of optimiser states"
        )
    ),
    "sb3_log_ent_coef": Field(
        _optional(lambda v: None if isinstance(v, torch.Tensor) else "expected a tensor")
    ),
    "sb3_num_timesteps": Field(_count),
    "sb3_n_updates": Field(_count),
    "rng": Field(_numpy_rng),
    "s0_rng": Field(_numpy_rng),
    "torch_rng": Field(_torch_rng),
    "env_steps": Field(_count),
    "demonstrator_env_steps": Field(_optional(_count)),
    "demonstrations_used": Field(_count),
}

# rpcl.learner.RewardLearner.state_dict: φ, its optimiser, F's index, ρ, D and M
REWARD_LEARNER: dict[str, Field] = {
    "reward": Field(_weights),
    "reward_opt": Field(_optimizer),
    "schedule_index": Field(_int_in(0, MAX_SCHEDULE_INDEX)),
    "rho": Field(_probability),
    "reward_updates": Field(_count),
    "margins": Field(_numbers),
    "inventory": Field(_inventory),
    "inventory_position": Field(_count),
}

# rpcl.learner.RPCL (also the policy learners on the env reward and the controls): its
# policy learner's fields (``config.policy_learner``) and the reward learner's
RPCL_BY_POLICY_LEARNER: dict[str, dict[str, Field]] = {
    "ac": {**ACTOR_CRITIC, **REWARD_LEARNER},
    **{name: {**SB3_POLICY, **REWARD_LEARNER} for name in ("ppo", "sac", "dqn")},
}

LEARNER_KINDS: dict[str, dict[str, Field]] = {
    "ActorCritic": ACTOR_CRITIC,  # the shared actor-critic on its own
    "RPCL": RPCL_BY_POLICY_LEARNER["ac"],  # with another policy learner: by its name
    # rpcl.baselines.gail.GAIL
    "GAIL": {
        **ACTOR_CRITIC,
        "settings": Field(_table),
        "discriminator": Field(_weights),
        "disc_opt": Field(_optimizer),
        "disc_updates": Field(_count),
        "disc_accuracy": Field(_numbers),
    },
    # rpcl.baselines.max_margin.MaxMargin
    "MaxMargin": {
        **ACTOR_CRITIC,
        "settings": Field(_table),
        "train_policy": Field(_weights),
        "best_policy": Field(_weights),
        "mu_bar": Field(_optional(_array)),
        "w": Field(_array),
        "iteration": Field(_count),
        "margins": Field(_numbers),
        "mu_distances": Field(_numbers),
    },
    # rpcl.baselines.bc.BehaviourCloning
    "BehaviourCloning": {
        **_POLICY,
        "settings": Field(_table),
        "seed": Field(_integer),
        "optimizer": Field(_optimizer),
        "rng": Field(_numpy_rng),
        "torch_rng": Field(_torch_rng),
        "last": Field(_table),
    },
    # rpcl.baselines.maxent.MaxEntIRL: a tabular policy (evaluation_state), then training's
    "maxent": {
        "task": Field(_text, evaluate=True),
        "config": Field(_table, evaluate=True),
        "episode": Field(_count),
        "settings": Field(_table),
        "grid": Field(_table),
        "q": Field(_array),
        "seed": Field(_integer),
        "theta": Field(lambda v: None if isinstance(v, torch.Tensor) else "expected a tensor"),
        "optimizer": Field(_optimizer),
        "env_steps": Field(_count),
        "last": Field(_table),
    },
}


def check_learner_state(state: Mapping[str, Any], resume: bool = False) -> str | None:
    """Why ``state`` (a checkpoint's ``learner`` table) is not a learner state, or None.

    Parameters
    ----------
    state
        The ``learner`` table, arrays and trajectories already rebuilt.
    resume
        Every field of its kind's table must be there (training resumes from it); otherwise
        only those that evaluation reads.

    Returns
    -------
    str or None
        One line naming the field and what is wrong (``learner.episode must be in ...``).
    """
    kind = state.get("kind")
    if kind is None:
        if resume:
            return "learner has no 'kind': a policy snapshot, not a training checkpoint"
        table = SNAPSHOT
    elif not isinstance(kind, str) or kind not in LEARNER_KINDS:
        return (
            f"learner.kind {_short(kind)} is not a learner this package knows; known: "
            f"{', '.join(sorted(LEARNER_KINDS))}"
        )
    else:
        table = LEARNER_KINDS[kind]
    config = state.get("config")
    if kind == "RPCL" and isinstance(config, dict) and "policy_learner" in config:
        learner = config["policy_learner"]
        if not isinstance(learner, str) or learner not in RPCL_BY_POLICY_LEARNER:
            return (
                f"learner.config.policy_learner {_short(learner)} is not a policy learner "
                f"this package knows; known: {', '.join(sorted(RPCL_BY_POLICY_LEARNER))}"
            )
        table = RPCL_BY_POLICY_LEARNER[learner]
    for name, spec in table.items():
        if name not in state:
            if resume or spec.evaluate:
                return f"learner.{name} is missing (a {kind or 'snapshot'} state holds it)"
            continue
        if (why := spec.check(state[name])) is not None:
            return f"learner.{name}: {why}"
    return None


def _kind(value: Any) -> str:
    return "null" if value is None else f"{type(value).__name__} {_short(value)}"


def _short(value: Any, width: int = 40) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[: width - 3] + "..."
