"""Hyper-parameters of RPCL, with the paper's per-robot defaults and validation.

Symbols follow the paper (Section 4 and Algorithm 1): ρ (``rho``), η (``eta``), γ
(``gamma``), Γ (``gammas``), e (``min_episodes``), K (``reward_steps``), E (``episodes``),
ε₁ (``reward_lr``), ε₂ (``policy_lr``), n (``n_samples``), N (``capacity``).

The paper leaves several choices open (docs/protocol.md, "What the paper leaves open"). Each is
an option here with a documented default; :data:`PAPER_LITERAL` is the setting that reads
the text as literally as it can be read.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
from dataclasses import dataclass, field
from typing import Any, Literal

from robots import RobotError
from rpcl.schema import (
    SchemaError,
    attribute_docs,
    bad_choice,
    check_values,
    dataclass_types,
    describe,
    parse_assignments,
    parse_text,
    written,
)


class ConfigError(RobotError):
    """A hyper-parameter is out of range or unknown. The message names it."""


@dataclass(frozen=True)
class RPCLConfig:
    """All settings of one training run. Every field can be overridden with ``--set``.

    Each field's docstring (the string below it, as CleanRL's ``Args``) is its help in
    ``rpcl train --help`` (:func:`hyperparameter_help`); a choice is a ``Literal`` whose
    values are the ones :mod:`rpcl.schema` accepts.
    """

    # -- Algorithm 1 and eq. 6-8 ----------------------------------------------------------
    rho: float = 0.99
    """ρ: weight of the demonstration margin in eq. 6, in [0, 1)."""
    eta: float = 0.99
    """η: decay of ρ after every reward step (Algorithm 1, line 32)."""
    gamma: float = 0.995
    """γ of the policy step and of G in the first term of eq. 6."""
    gammas: tuple[float, ...] = (0.9, 0.995)
    """Γ of the stereo utility (eq. 3)."""
    min_episodes: int = 200
    """e: no stop before this episode (line 12)."""
    reward_steps: int = 1
    """K: φ updates per scheduled reward step (lines 24-31)."""
    episodes: int = 5000
    """E: maximum learning episodes (line 11)."""
    reward_lr: float = 0.1
    """ε₁: learning rate of φ."""
    policy_lr: float = 0.01
    """ε₂: learning rate of θ."""
    n_samples: int = 1
    """n: inventory trajectories per φ step (line 25)."""
    capacity: int = 1000
    """N: capacity of the inventory M (line 2)."""
    policy_hidden: tuple[int, ...] = (32,)
    """Hidden layer sizes of the policy π_θ."""
    reward_hidden: tuple[int, ...] = (32,)
    """Hidden layer sizes of the reward g(·|φ) (empty: a linear reward)."""
    reward_input: Literal["state", "state_action"] = "state"
    """g's input: the state (eq. 1), or state and action (BipedalWalker, 28 inputs)."""

    # -- what the paper leaves open -------------------------------------------------------
    reward_optimizer: Literal["sgd", "adam"] = "sgd"
    """φ's optimiser: "sgd" is Algorithm 1 line 30 verbatim (φ ← φ − ε₁ ∇); "adam"
    rescales it."""
    policy_optimizer: Literal["sgd", "adam"] = "adam"
    """θ's optimiser: "adam" (A2C practice) or "sgd" (line 18 verbatim: θ ← θ + ε₂ Σ ∇logπ
    Â)."""
    critic_lr: float = 0.01
    """Learning rate of the critic V̂."""
    critic_hidden: tuple[int, ...] = (32,)
    """Hidden layer sizes of the critic V̂."""
    reward_scale: Literal["none", "tanh", "weight_decay"] = "tanh"
    """Scale of g: "none" (the text), "tanh" (bounded output in (-1, 1)), "weight_decay" (L2
    on φ, ``reward_weight_decay``).

    Eq. 6 is linear in g and unbounded below, so |g| can drift."""
    reward_weight_decay: float = 0.0
    """L2 weight decay on φ (with ``reward_scale=weight_decay``)."""
    # φ-update designs (each keeps eq. 8's gradient direction, or states how it departs)
    reward_step_scale: Literal["none", "horizon"] = "none"
    """φ step size: "horizon" divides ε₁ by H = 1/(1 − max(Γ ∪ {γ})); "none": ε₁ as given.

    The first φ step of the text saturates tanh at once: eq. 6 is linear in g, so its
    minimiser under a bound is g = ±1 everywhere, and ε₁ = 0.1 times a gradient that sums up
    to H discounted steps per trajectory moves g's pre-activation by ~20. H is the largest
    total weight Σ_j γ^(j−1) eq. 8 can give one trajectory, so with "horizon" a φ step's size
    no longer grows with the task's horizon. A scalar on the whole gradient: eq. 8's
    direction is kept exactly (dividing by each trajectory's own length would re-weight τ⁺
    against τ* and change the direction)."""
    reward_grad_clip: float | None = None
    """A trust region: rescale φ's gradient to this L2 norm when it is longer (None: off).

    The direction is kept; only the step length is bounded."""
    reward_l2: float = 0.0
    """λ of a scale regulariser λ · mean_s g(s)² over the states of the φ step (0: off, the
    text).

    Eq. 6 alone is linear in g and has no finite minimiser; with it, the minimiser of
    Σ_s c_s g(s) + λ/N Σ_s g(s)² is g(s) = −N c_s / (2λ): demonstrated states up, the
    learner's down, in proportion to eq. 8's weights."""
    reward_index: Literal["next", "current"] = "next"
    """Reward index: "next" scores the transition s_t -> s_{t+1} with g(s_{t+1}), as G sums
    g(s_1..s_T); "current" uses g(s_t) as Â_t is written in Section 3.3."""
    inventory: Literal["states", "returns"] = "states"
    """Inventory: "states" stores the state sequences and recomputes G with the current φ
    (eq. 8 needs ∇φ G); "returns" stores G values as the pseudocode says (line 20).

    With "returns" the gradient of G with respect to φ is zero, so eq. 8's first term
    vanishes."""
    terminal: Literal["zero", "absorbing"] = "zero"
    """Episode ends: after termination (failure, or reaching a goal) the value is zero
    ("zero") or the terminal state is absorbing and keeps earning its reward ("absorbing").

    With "zero" and a positive reward, ending early is a loss, so any positive reward acts
    as a survival bonus (and reaching a goal is avoided)."""
    bootstrap_truncation: bool = True
    """Time-limit truncation bootstraps V(s_T)."""
    advantage_norm: bool = True
    """Normalise each trajectory's advantages Â."""
    input_scaling: Literal["task", "none"] = "task"
    """Network inputs: "task" centres and scales each observation feature by the task's
    stated bounds (MountainCar's velocity is ~0.07 against a position range of 1.8); "none"
    feeds raw observations, as the paper is silent."""
    entropy_coef: float = 0.01
    """Weight of the policy's entropy bonus."""
    init_log_std: float | None = None
    """Initial log standard deviation of a continuous policy's Gaussian (the bias of its
    log-std outputs; None: the network's own initialisation, ≈ 0, i.e. std ≈ 1).

    Why: with std 1 the exploration of MountainCarContinuous rarely reaches its goal
    (docs/protocol.md, "A continuous policy's initial exploration")."""
    policy_loss: Literal["mean", "sum"] = "mean"
    """The policy loss over an episode's steps: "mean", or "sum" (line 18's Σ)."""
    policy_epochs: int = 1
    """Passes over an episode's steps for θ (1: Algorithm 1's one actor step, line 18).

    Algorithm 1 takes one actor and one critic step per episode (lines 17-18), so E
    episodes are E gradient steps: on the drone (E = 279) that is too few for the actor to
    learn a landing from the env reward (docs/protocol.md, "The actor-critic's step per
    episode"). The defaults of policy_epochs, ppo_clip, critic_epochs, policy_minibatches
    and gae_lambda (1, None, 1, 1, 1.0) are Algorithm 1's step."""
    ppo_clip: float | None = None
    """PPO's clip ε for the passes after the first (Schulman et al. 2017), so reuse stays
    near the policy that collected the data (None: every pass the plain policy gradient of
    line 18)."""
    critic_epochs: int = 1
    """Passes of the critic's regression to the returns."""
    policy_minibatches: int = 1
    """Random minibatches (torch's generator) per pass of the actor and the critic."""
    gae_lambda: float = 1.0
    """λ of GAE (Schulman et al. 2016) for Â_t, V̂ regressed to the λ-returns (1: Section
    3.3's Monte-Carlo return minus V̂)."""
    stop: Literal["none", "utility"] = "none"
    """The stop condition after episode e (line 12), never the env reward: "none" runs to E;
    "utility" stops once D = U(τ⁺) − U(τ*) ≥ 0 for ``stop_patience`` consecutive φ steps.

    D is read under the φ the policy was trained on (before each φ step, line 29): the
    learner's stereo utility has matched the demonstrations'."""
    stop_patience: int = 3
    """Consecutive φ steps with D ≥ 0 before ``stop=utility`` stops."""
    plus_rollout: Literal["sample", "greedy"] = "sample"
    """θ⁺ roll-out (line 27): "sample" from π or "greedy"."""
    reward_source: Literal["learned", "constant", "frozen", "env"] = "learned"
    """The rewards the policy learns from: "learned" (RPCL), or a control (docs/protocol.md):
    "constant" (``constant_reward`` per step, never updated), "frozen" (random reward net,
    never updated), "env" (AC with the env reward)."""
    constant_reward: float = 1.0
    """The constant control's reward per step, in [-1, 1] (the range of a tanh g): +1 pays
    for staying in the episode, −1 for ending it soon (where the only end is a goal, as on
    MountainCar, −1 is the minimum-time reward, so it tells g's shape from g's sign)."""
    demo_epsilon: float = 0.0
    """Probability a demonstrator's action is replaced at random."""
    demo_starts: Literal["initial", "visited"] = "initial"
    """Where a reward step's θ⁺ roll-out and demonstration start (lines 26-28): "initial",
    s0 from the training distribution (Algorithm 1); "visited", beyond the paper, also
    from states θ⁺ visited, as DAgger asks its expert where the learner goes (Ross et al.
    2011).

    With "visited", each s0 is replaced, with probability ``visited_fraction``, by a state
    drawn uniformly from the non-terminal states of a θ⁺ roll-out from it, and θ⁺ and the
    demonstrator both start there. A reward learned only from the demonstrations' own
    starts is unconstrained where the learner flies and the demonstrator never goes (the
    drone past its goal: docs/protocol.md)."""
    visited_fraction: float = 0.5
    """Probability a reward step's start is a visited state (``demo_starts="visited"``)."""
    reward_rollouts: Literal["batched", "sequential"] = "batched"
    """How a reward step with K > 1 runs its K θ⁺ roll-outs and K demonstrations (lines
    24-28): "batched" steps them together, then takes the K φ steps in order; "sequential"
    runs each just before its φ step, as the pseudocode is written.

    "batched" uses one K-copy simulator and one demonstrator batch. Both take the same
    inventory samples and s0 draws; a sampled θ⁺ roll-out (and a noisy demonstrator,
    demo_epsilon > 0) draws other, equally distributed noise in a batch, and a batch of
    MuJoCo copies with contacts agrees with one copy to rounding. With K = 1 both are the
    same code."""
    policy_learner: Literal["ac", "ppo", "sac", "dqn"] = "ac"
    """The policy learner (Algorithm 1, lines 15-18; rpcl.policy_learner): "ac" is Algorithm
    1's actor-critic; "ppo", "sac" (continuous actions) and "dqn" (discrete actions) are
    stable-baselines3's.

    SB3's learners use the same reward source and collect from the task's batched vector
    environment (rpcl.vec_env)."""
    sb3: dict[str, Any] = field(default_factory=dict, hash=False)  # a dict: not hashable
    """Keyword arguments of the stable-baselines3 learner (``--set sb3.n_steps=1024``),
    checked against the algorithm's constructor."""

    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        validate(self)

    def replace(self, **changes: Any) -> RPCLConfig:
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("extra")
        return d


# The documented maxima of every integer setting (README, "The command line"): a value
# beyond is refused before any work, never met as a failed allocation or a run without end.
# Hidden layers: at most MAX_LAYERS of MAX_LAYER_WIDTH units (the paper's widest is 256).
MAX_LAYER_WIDTH = 4096
MAX_LAYERS = 8
SIZE_MAXIMA: dict[str, int] = {
    "episodes": 10_000_000,  # E; also e (min_episodes) and stop_patience
    "min_episodes": 10_000_000,
    "stop_patience": 10_000_000,
    "reward_steps": 100_000,  # K (the walker's is 200)
    "n_samples": 1_000_000,  # n <= N
    "capacity": 1_000_000,  # N
    "policy_epochs": 10_000,
    "critic_epochs": 10_000,
    "policy_minibatches": 10_000,
    # the baselines' settings (rpcl.baselines)
    "demo_episodes": 100_000,
    "bins": 1_000,  # per axis of MaxEnt's grid: at most 10**6 cells
    "model_samples": 10_000,
}
SIZE_MAXIMUM = 1_000_000  # any other integer setting (a batch, a horizon, a step count)
MAX_SEED = 2**32 - 1  # training seeds are in [0, 2**32): --seed and a suite's seeds


def size_problem(name: str, value: Any) -> str | None:
    """Why the integer setting ``name = value`` is beyond its documented maximum, or None.

    ``*_hidden`` settings are layer sizes (:data:`MAX_LAYERS` layers of at most
    :data:`MAX_LAYER_WIDTH`); any other integer, or tuple of integers, is bounded by
    :data:`SIZE_MAXIMA` (:data:`SIZE_MAXIMUM` for a name it does not list). Values that are
    not integers are left to the type checks.
    """
    values = value if isinstance(value, tuple | list) else (value,)
    ints = [v for v in values if isinstance(v, int) and not isinstance(v, bool)]
    if len(ints) != len(values) or not ints:
        return None
    if name.endswith("_hidden"):
        if len(ints) > MAX_LAYERS:
            return f"at most {MAX_LAYERS} hidden layers"
        top = MAX_LAYER_WIDTH
        what = "units per layer"
    else:
        top = SIZE_MAXIMA.get(name, SIZE_MAXIMUM)
        what = ""
    if max(ints) > top:
        return f"must be at most {top}{' ' + what if what else ''} (the documented maximum)"
    return None


def validate(c: RPCLConfig) -> None:
    """Raise :class:`ConfigError` naming the first out-of-range hyper-parameter."""

    def bad(name: str, why: str) -> None:
        raise ConfigError(f"hyper-parameter {name}={_short(repr(getattr(c, name)))}: {why}")

    for f in dataclasses.fields(c):  # sizes first: nothing below allocates or loops on them
        if (why := size_problem(f.name, getattr(c, f.name))) is not None:
            bad(f.name, why)

    if not 0.0 <= c.rho < 1.0:
        bad("rho", "ρ must be in [0, 1)")
    if not -1.0 <= c.constant_reward <= 1.0:  # NaN fails too
        bad("constant_reward", "the constant control's reward must be in [-1, 1]")
    if not 0.0 < c.eta <= 1.0:
        bad("eta", "η must be in (0, 1]")
    if not 0.0 < c.gamma <= 1.0:
        bad("gamma", "γ must be in (0, 1]")
    if not c.gammas or any(not 0.0 < g <= 1.0 for g in c.gammas):
        bad("gammas", "Γ must be a non-empty set of discount factors in (0, 1]")
    for name in ("min_episodes",):
        if getattr(c, name) < 0:
            bad(name, "must be >= 0")
    for name in (
        "reward_steps",
        "episodes",
        "n_samples",
        "capacity",
        "stop_patience",
        "policy_epochs",
        "critic_epochs",
        "policy_minibatches",
    ):
        if getattr(c, name) < 1:
            bad(name, "must be >= 1")
    if c.n_samples > c.capacity:
        bad("n_samples", f"n must not exceed the inventory capacity N={c.capacity}")
    for name in ("reward_lr", "policy_lr", "critic_lr"):
        if not (getattr(c, name) > 0 and math.isfinite(getattr(c, name))):
            bad(name, "learning rates must be finite and positive")
    for name in ("reward_weight_decay", "entropy_coef", "reward_l2"):
        if not getattr(c, name) >= 0 or not math.isfinite(getattr(c, name)):
            bad(name, "must be a finite number >= 0")
    if c.init_log_std is not None and not (
        math.isfinite(c.init_log_std) and -5.0 <= c.init_log_std <= 2.0
    ):
        bad("init_log_std", "the initial log-std must lie in the policy's range [-5, 2]")
    if c.reward_grad_clip is not None and not (
        c.reward_grad_clip > 0 and math.isfinite(c.reward_grad_clip)
    ):
        bad("reward_grad_clip", "the gradient-norm bound must be a finite number > 0 (None: off)")
    if c.ppo_clip is not None and not (0.0 < c.ppo_clip < 1.0):
        bad("ppo_clip", "the ratio's clip ε must be in (0, 1) (None: no clip)")
    if not 0.0 <= c.gae_lambda <= 1.0:
        bad("gae_lambda", "λ must be in [0, 1] (1: Monte-Carlo returns)")
    if not 0.0 <= c.demo_epsilon <= 1.0:
        bad("demo_epsilon", "a probability must be in [0, 1]")
    if not 0.0 <= c.visited_fraction <= 1.0:
        bad("visited_fraction", "a probability must be in [0, 1]")
    for name in ("policy_hidden", "reward_hidden", "critic_hidden"):
        # A linear reward (reward_hidden = ()) is a design of its own; a linear actor or
        # critic is a misspelt list far more often than a choice.
        if not getattr(c, name) and name != "reward_hidden":
            bad(name, "at least one hidden layer (an empty list would train a linear network)")
        if any(int(h) < 1 for h in getattr(c, name)):
            bad(name, "layer sizes must be positive")
    if c.reward_step_scale == "horizon" and max(*c.gammas, c.gamma) >= 1.0:
        bad("reward_step_scale", "the horizon H = 1/(1 − max(Γ ∪ {γ})) needs every discount < 1")
    if (choice := bad_choice(c)) is not None:  # a Literal field's value (rpcl.schema)
        bad(*choice)


def _short(text: str, width: int = 60) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


# The paper's settings per robot (Section 4; docs/protocol.md). Drone: e and E are not
# given (the operator stopped at episode 279), so E = 279 and e = 0 reproduce that run.
PAPER_DEFAULTS: dict[str, dict[str, Any]] = {
    "cartpole": {},
    "mountaincar": {"policy_hidden": (128,), "critic_hidden": (128,)},
    "walker": {
        "gamma": 0.99,
        "gammas": (0.9, 0.99, 0.995),
        "reward_steps": 200,
        "episodes": 2000,
        "reward_lr": 0.001,
        "policy_lr": 0.0003,
        "policy_hidden": (256,),
        "critic_hidden": (256,),
        "reward_hidden": (64, 32),
        "reward_input": "state_action",
    },
    "crazyflie": {
        "gamma": 0.99,
        "reward_lr": 5e-5,
        "min_episodes": 0,
        "episodes": 279,
    },
}

# The text read as literally as it can be (docs/protocol.md): plain gradient steps with ε₁ and ε₂
# on the sums of Algorithm 1, unbounded reward, g(s_t) in Â_t, G values in the inventory,
# no advantage normalisation, no entropy bonus, no bootstrap at the time limit.
PAPER_LITERAL: dict[str, Any] = {
    "reward_optimizer": "sgd",
    "policy_optimizer": "sgd",
    "reward_scale": "none",
    "reward_index": "current",
    "inventory": "returns",
    "terminal": "zero",
    "bootstrap_truncation": False,
    "advantage_norm": False,
    "input_scaling": "none",
    "entropy_coef": 0.0,
    "policy_loss": "sum",
}


def default_config(robot: str, **overrides: Any) -> RPCLConfig:
    """The paper's configuration for ``robot`` (by ``Task.name``), with overrides."""
    values = dict(PAPER_DEFAULTS.get(robot, {}))
    values.update(overrides)
    return make_config(values)


PAPER_LITERAL_KEY = "paper_literal"  # a switch of --set and suites: true sets PAPER_LITERAL


def config_types(switches: bool = False) -> dict[str, Any]:
    """The type of every hyper-parameter: the fields of :class:`RPCLConfig`.

    Parameters
    ----------
    switches
        Also ``paper_literal`` (a bool that expands to :data:`PAPER_LITERAL`).
    """
    out = dataclass_types(RPCLConfig, exclude=("extra",))
    if switches:
        out[PAPER_LITERAL_KEY] = bool
    return out


def hyperparameter_help(width: int = 88) -> str:
    """The hyper-parameters as ``rpcl train --help`` lists them, from :class:`RPCLConfig`
    alone: each field's default, its type or choices (:func:`rpcl.schema.describe`) and the
    first paragraph of its docstring (:func:`rpcl.schema.attribute_docs`)."""
    docs, default = attribute_docs(RPCLConfig), RPCLConfig()
    literal = ", ".join(f"{k}={written(v)}" for k, v in PAPER_LITERAL.items())
    entries = [
        (f"{name}={written(getattr(default, name))}", annotation, docs.get(name, ""))
        for name, annotation in config_types().items()
    ]
    entries.append((f"{PAPER_LITERAL_KEY}=false", bool, f"true sets {literal}."))
    lines = ["hyper-parameters (--set NAME=VALUE; the paper's per-robot defaults differ):"]
    for head, annotation, doc in entries:
        lines.append(f"  {head}  ({describe(annotation)})")
        summary = " ".join(doc.split("\n\n")[0].split())  # the first paragraph
        lines += textwrap.wrap(summary, width, initial_indent=" " * 6, subsequent_indent=" " * 6)
    return "\n".join(lines)


def expand_switches(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with ``paper_literal`` replaced: ``true`` by :data:`PAPER_LITERAL` (keys
    given beside it win), ``false`` by nothing. The one place the switch is read."""
    values = dict(values)
    if PAPER_LITERAL_KEY not in values:
        return values
    literal = values.pop(PAPER_LITERAL_KEY)
    if not isinstance(literal, bool):
        raise ConfigError(f"{PAPER_LITERAL_KEY}={literal!r}: expected true or false")
    return {**PAPER_LITERAL, **values} if literal else values


def check_config_values(values: dict[str, Any]) -> dict[str, Any]:
    """Every key a hyper-parameter and every value of its field's type (strict: no string
    or float becomes an int, numbers finite); lists become tuples. Ranges are
    :func:`validate`'s."""
    try:
        return check_values(values, config_types(), "hyper-parameter")
    except SchemaError as exc:
        raise ConfigError(str(exc)) from None


# Options that are gone but that stored configurations (checkpoints, config.json of runs made
# before) still hold: each had one value, the behaviour that remains, so holding that value
# is dropped and the run still loads; any other value stays an unknown key.
RETIRED_OPTIONS: dict[str, Any] = {"s0": "sample"}


def make_config(values: dict[str, Any]) -> RPCLConfig:
    """An :class:`RPCLConfig` from ``{field: value}``, types and ranges checked.

    Raises
    ------
    ConfigError
        An unknown key, a value of the wrong type or out of range (the first, by name).
    """
    values = {
        k: v for k, v in values.items() if not (k in RETIRED_OPTIONS and v == RETIRED_OPTIONS[k])
    }
    return RPCLConfig(**check_config_values(values))


def parse_overrides(
    pairs: list[str] | None,
    extra_types: dict[str, Any] | None = None,
    what: str = "hyper-parameter",
) -> dict[str, Any]:
    """Parse ``--set key=value`` strings into typed hyper-parameters (:mod:`rpcl.schema`'s
    grammar: ``gammas=0.9,0.995``, ``stop=utility``, ``paper_literal=true``).

    Parameters
    ----------
    pairs
        The ``--set`` arguments.
    extra_types
        ``{name: type}`` of settings beside :class:`RPCLConfig`'s fields (a baseline's).
    what
        What the keys are, for messages.

    Raises
    ------
    ConfigError
        A malformed item, an unknown key, a value of the wrong type.
    """
    types = {**config_types(switches=True), **(extra_types or {})}
    plain, sb3 = split_sb3_assignments(pairs)
    try:
        values = parse_assignments(plain, types, what)
    except SchemaError as exc:
        raise ConfigError(str(exc)) from None
    if sb3:
        if "sb3" in values:
            raise ConfigError("--set sb3=... and --set sb3.KEY=... are both given; give one")
        values["sb3"] = sb3
    return expand_switches(values)


SB3_PREFIX = "sb3."


def split_sb3_assignments(pairs: list[str] | None) -> tuple[list[str], dict[str, Any]]:
    """``--set`` items apart from the ``sb3.KEY=VALUE`` ones, and those as ``{KEY: value}``.

    A value is JSON, or a bare string (:func:`rpcl.schema.parse_text` with any type); its
    type is checked against the stable-baselines3 algorithm's constructor when the run is
    built (:func:`rpcl.sb3.check_policy_learner`).
    """
    plain, sb3 = [], {}
    for pair in pairs or ():
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not key.startswith(SB3_PREFIX):
            plain.append(pair)
            continue
        name = key[len(SB3_PREFIX) :]
        if not sep or not name:
            raise ConfigError(f"--set expects sb3.KEY=VALUE, got {pair!r}")
        if name in sb3:
            raise ConfigError(f"--set {key} is given twice")
        try:
            sb3[name] = parse_text(raw, Any)
        except SchemaError as exc:
            raise ConfigError(f"--set {key}={raw.strip()[:60]}: {exc}") from None
    return plain, sb3
