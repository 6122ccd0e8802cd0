"""Benchmark suites as data: a TOML file expands into cells (robot, method, variant, seed).

A suite file (``benchmarks/presets/<name>.toml``, or any path) reads::

    name = "quick"
    description = "..."
    seeds = [0, 1]            # every learning cell runs once per seed
    eval_states = 1000        # the first N states of each task's fixed evaluation set
    checkpoint_every_s = 30   # how often training cells save a resumable checkpoint

    [variants]                # named hyper-parameter override sets (rpcl --set)
    default = {}
    "gamma-0.9" = { gammas = [0.9] }
    paper-literal = { paper_literal = true }    # expands to rpcl.config.PAPER_LITERAL

    [[group]]                 # methods x variants, crossed with every robot and seed
    methods = ["rpcl", "ac-env"]
    variants = ["default"]
    seeds = [0]               # optional: these seeds instead of the suite's (fewer, for
                              # the expensive extras of a small preset)
    robots = ["cartpole"]     # optional: only on these tasks (default: every robot)
    episodes = "default"      # optional: E of these cells instead of the robot's: an int,
                              # a table {task = int}, or "default" (the method's own default,
                              # e.g. BC's 100 epochs, MaxEnt's 200 iterations)

    [[robot]]                 # one block per task; add robots by adding blocks
    task = "cartpole"         # task id: robot or robot-variant
    demonstrator = "lqr-paper"            # RPCL learns from it; tables measure against it
    demonstrators = ["lqr-paper", "lqr"]  # evaluated only (default: [demonstrator])
    episodes = 600            # the budget E of this robot's learning cells
    overrides = {}            # config overrides for every learning cell of this robot
    methods = ["rpcl"]        # optional: only these methods on this robot
    surface = { x = "x", y = "theta", x_range = [-2.4, 2.4], y_range = [-0.21, 0.21] }
    episode_s = 0.2           # optional: rough seconds per training episode (only orders
                              # the cells, longest first, and seeds the time estimate)
    eval_states = 50          # optional: this robot's evaluation states (default: suite's)

Every value is checked against one typed schema before any work (:func:`parse_suite`:
strict types, finite numbers, evaluation sizes within the fixed set, hyper-parameters and
baseline settings typed by their fields), and every name is resolved (:func:`expand`): an
unknown robot, method or demonstrator, a demonstrator that does not drive its task, a group
naming a robot with no block, or a suite that would run no cell is a :class:`SuiteError`
reporting the file, the key, the value and why. Methods that do not apply to a robot
(MaxEnt IRL needs the tabular model of the discrete MountainCar) are skipped with a note.
A ``[[robot]]`` block with ``methods = []`` only evaluates its demonstrators. Two variants
that resolve to the same configuration on a robot (``gamma-0.9-0.995`` is the cart-pole's
default Γ) run once; the cell records the other names as aliases.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from robots import RobotError
from rpcl.schema import SchemaError, check_value

PRESET_DIR = Path(__file__).with_name("presets")
SOURCE_PACKAGES = ("rpcl", "robots", "controllers")
DEMONSTRATOR_PREFIX = "demonstrator:"
DEFAULT_VARIANT = "default"


class SuiteError(RobotError):
    """A suite file is malformed or names something inconsistent. The message says what."""


@dataclass(frozen=True)
class RobotEntry:
    """One ``[[robot]]`` block of a suite."""

    task: str
    demonstrator: str | None = None
    demonstrators: tuple[str, ...] = ()
    episodes: int | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    methods: tuple[str, ...] | None = None
    eval_states: int | None = None
    surface: dict[str, Any] = field(default_factory=dict)
    episode_s: float | None = None


@dataclass(frozen=True)
class Group:
    """One ``[[group]]`` block: these methods with these variants."""

    methods: tuple[str, ...]
    variants: tuple[str, ...] = (DEFAULT_VARIANT,)
    seeds: tuple[int, ...] | None = None  # None: the suite's seeds
    episodes: int | str | dict[str, int] | None = None  # None: the robot's E
    robots: tuple[str, ...] | None = None  # None: every robot of the suite

    def budget(self, task_id: str, robot_episodes: int | None) -> int | str | None:
        """E of this group's cells on ``task_id``: an int, None (the config's default E),
        or ``"default"`` (the method's own default, no override)."""
        e = self.episodes
        if e is None:
            return robot_episodes
        if isinstance(e, dict):
            return e.get(task_id, robot_episodes)
        return e


@dataclass
class Suite:
    """A parsed suite file (see the module docstring for the format)."""

    name: str
    robots: list[RobotEntry]
    groups: list[Group]
    variants: dict[str, dict[str, Any]]
    seeds: tuple[int, ...] = (0,)
    eval_states: int = 1000
    checkpoint_every_s: float = 60.0
    description: str = ""
    workers: int | None = None
    source: str = ""  # the file it was read from
    text: str = ""  # the TOML text, kept with the results

    @property
    def learning_methods(self) -> list[str]:
        """Every learning method named by a group, in order of first mention."""
        seen: dict[str, None] = {}
        for g in self.groups:
            seen.update(dict.fromkeys(g.methods))
        return list(seen)


@dataclass(frozen=True)
class Cell:
    """One unit of work: a training run then its evaluation, or a demonstrator evaluation.

    Attributes
    ----------
    robot
        Task id (``cartpole``, ``mountaincar-continuous``).
    method
        A training method (``rpcl``, ``ac-env``, ...) or ``demonstrator:NAME``.
    variant
        Name of the hyper-parameter variant (``default`` for demonstrators).
    seed
        Training seed (demonstrator cells: 0; they are deterministic).
    kind
        ``"train"`` or ``"demonstrator"``.
    demonstrator
        The demonstrator learned from (train) or evaluated (demonstrator cells).
    episodes
        The training budget E (None for demonstrators).
    overrides
        The config overrides handed to ``train_run`` (robot's, then the variant's).
    config
        The resolved configuration (``RPCLConfig.as_dict()``) of a training cell.
    eval_states
        Number of states of the fixed evaluation set.
    aliases
        Other variant names that resolve to this same cell.
    """

    robot: str
    method: str
    variant: str
    seed: int
    kind: str
    demonstrator: str | None
    episodes: int | None
    overrides: dict[str, Any]
    config: dict[str, Any]
    eval_states: int
    checkpoint_every_s: float = 60.0
    aliases: tuple[str, ...] = ()

    @property
    def cell_id(self) -> str:
        """A file-system friendly, human-readable name of the cell."""
        raw = f"{self.robot}__{self.method}__{self.variant}__s{self.seed}"
        return re.sub(r"[^A-Za-z0-9_.=-]+", "-", raw)

    @property
    def label(self) -> str:
        return f"{self.robot} {self.method} [{self.variant}] s{self.seed}"

    def identity(self) -> dict[str, Any]:
        """What defines the cell's result (hashed with the source code into its key)."""
        return {
            "robot": self.robot,
            "method": self.method,
            "variant": self.variant,
            "seed": self.seed,
            "kind": self.kind,
            "demonstrator": self.demonstrator,
            "episodes": self.episodes,
            "overrides": self.overrides,
            "config": self.config,
            "eval_states": self.eval_states,
        }

    def config_hash(self, source_hash: str) -> str:
        """Hash of the cell's configuration and the package source (16 hex digits)."""
        blob = json.dumps({"cell": self.identity(), "source": source_hash}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["aliases"] = list(self.aliases)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Cell:
        d = dict(d)
        d["aliases"] = tuple(d.get("aliases", ()))
        return cls(**d)


@dataclass
class Expansion:
    """The cells of a suite on this installation, and what was skipped and why."""

    cells: list[Cell]
    notes: list[str]


# -- source hash ----------------------------------------------------------------------------
def source_hash(root: Path | None = None, packages: tuple[str, ...] = SOURCE_PACKAGES) -> str:
    """SHA-256 (16 hex digits) over the ``.py`` and ``.xml`` files of the packages.

    The robot models (``model.xml``) are included: they are the physics, the single source
    of truth of every result.
    """
    root = root or Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for pkg in packages:
        base = root / pkg
        files = sorted(p for p in base.rglob("*") if p.suffix in (".py", ".xml") and p.is_file())
        for p in files:
            if "__pycache__" in p.parts:
                continue
            h.update(str(p.relative_to(root)).encode())
            h.update(b"\0")
            h.update(p.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:16]


# -- parsing --------------------------------------------------------------------------------
def preset_names() -> list[str]:
    """Presets shipped in ``benchmarks/presets``."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def resolve_preset(preset: str | Path) -> Path:
    """A preset name (``quick``) or the path of a TOML file."""
    path = Path(preset)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise SuiteError(f"suite file {path} {what}")
        return path
    candidate = PRESET_DIR / f"{preset}.toml"
    if not candidate.is_file():
        raise SuiteError(
            f"unknown preset {preset!r}: choose one of {preset_names()} or give a .toml path"
        )
    return candidate


def load_suite(preset: str | Path) -> Suite:
    """Read a suite from a preset name or a TOML path."""
    path = resolve_preset(preset)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SuiteError(f"{path}: cannot read the suite file ({exc})") from None
    return parse_suite(text, source=str(path))


_TOP_KEYS = (
    "name",
    "description",
    "seeds",
    "eval_states",
    "checkpoint_every_s",
    "workers",
    "variants",
    "group",
    "robot",
)
_GROUP_KEYS = ("methods", "variants", "seeds", "episodes", "robots")


class _Reader:
    """Typed reads of one suite file's values; the first problem raises a
    :class:`SuiteError` naming the file, the key, the value and why."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, value: Any, why: str) -> SuiteError:
        shown = "(missing)" if value is _MISSING else _show(value)
        return SuiteError(f"{self.source}: {where} = {shown}: {why}")

    def table(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, value, "expected a table")
        return value

    def keys(self, table: dict[str, Any], known: tuple[str, ...] | set[str], where: str) -> None:
        for key in table:
            if key not in known:
                raise self.fail(
                    f"{where}{key}", table[key], f"unknown key; known: {', '.join(sorted(known))}"
                )

    def get(
        self,
        table: dict[str, Any],
        key: str,
        annotation: Any,
        where: str,
        default: Any = None,
        check: Callable[[Any], str | None] | None = None,
    ) -> Any:
        """``table[key]`` checked against ``annotation`` (and ``check``: a reason or None)."""
        if key not in table:
            return default
        value = table[key]
        try:
            typed = check_value(value, annotation)
        except SchemaError as exc:
            raise self.fail(f"{where}{key}", value, str(exc)) from None
        why = check(typed) if check is not None else None
        if why:
            raise self.fail(f"{where}{key}", value, why)
        return typed

    def overrides(self, table: Any, where: str) -> dict[str, Any]:
        """A table of hyper-parameters / baseline settings, each typed by its field."""
        table = self.table(table, where)
        types = override_types()
        for key, value in table.items():
            if key not in types:
                raise self.fail(
                    f"{where}.{key}",
                    value,
                    "unknown hyper-parameter or baseline setting; known: "
                    + ", ".join(sorted(types)),
                )
        return {k: self.get(table, k, types[k], f"{where}.") for k in table}

    def surface(self, table: Any, where: str) -> dict[str, Any]:
        """A reward-surface spec: two observation names and their ranges (and ``fixed``
        values of the other features); the names are resolved by :func:`resolve_names`."""
        table = self.table(table, where)
        if not table:
            return {}
        self.keys(table, _SURFACE_KEYS, f"{where}.")
        for key in ("x", "y", "x_range", "y_range"):
            if key not in table:
                raise self.fail(
                    f"{where}.{key}", _MISSING, "a surface needs x, y, x_range, y_range"
                )
        out = {k: self.get(table, k, str, f"{where}.") for k in ("x", "y")}
        for key in ("x_range", "y_range"):
            out[key] = list(self.get(table, key, tuple[float, float], f"{where}.", check=_range))
        if "fixed" in table:
            out["fixed"] = self.get(table, "fixed", dict[str, float], f"{where}.")
        return out


_MISSING = object()
_SURFACE_KEYS = ("x", "y", "x_range", "y_range", "fixed")


def _range(r: tuple[float, float]) -> str | None:
    return None if r[0] < r[1] else "a range [low, high] needs low < high"


def _show(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_show(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _positive(x: Any) -> str | None:
    return None if x > 0 else "must be positive"


def _at_least_1(x: int) -> str | None:
    return None if x >= 1 else "must be at least 1"


def _eval_size(x: int) -> str | None:
    from robots import EVALUATION_SIZE

    if 1 <= x <= EVALUATION_SIZE:
        return None
    return f"must be in [1, {EVALUATION_SIZE}] (the states of the fixed evaluation set)"


def _seeds(xs: tuple[int, ...]) -> str | None:
    if not xs:
        return "seeds must be a non-empty list of distinct integers"
    if len(set(xs)) != len(xs):
        return "seeds must be distinct"
    if min(xs) < 0:
        return "seeds must be >= 0"
    return None


def _non_empty(xs: tuple[Any, ...]) -> str | None:
    return None if xs else "must not be empty"


def override_types() -> dict[str, Any]:
    """Every key a variant or a robot's ``overrides`` may set, with its type: the fields of
    :class:`rpcl.config.RPCLConfig`, ``paper_literal``, and every baseline's settings."""
    from rpcl import baselines
    from rpcl.config import config_types

    types = config_types(switches=True)
    for method in baselines.BASELINES:
        types.update(baselines.setting_types(method))
    return types


def parse_suite(text: str, source: str = "<string>") -> Suite:
    """Parse the TOML text of a suite against its typed schema.

    Every value is checked strictly (no string or float becomes an int, numbers finite,
    evaluation sizes within the fixed set, hyper-parameters typed by their fields); names
    of robots, methods and demonstrators are resolved by :func:`expand`.

    Raises
    ------
    SuiteError
        The first problem, as ``file: key = value: why``.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError(f"{source}: not valid TOML: {exc}") from exc
    r = _Reader(source)
    for key in data:
        if key not in _TOP_KEYS:
            raise r.fail(key, data[key], f"unknown top-level key; known: {', '.join(_TOP_KEYS)}")
    variants: dict[str, dict[str, Any]] = {DEFAULT_VARIANT: {}}
    for name, overrides in r.table(data.get("variants", {}), "variants").items():
        variants[name] = r.overrides(overrides, f"variants.{name}")
    groups = []
    group_tables = r.get(data, "group", list[dict[str, Any]], "", [])
    for i, g in enumerate(group_tables):
        where = f"[[group]] #{i + 1}: "
        r.keys(g, _GROUP_KEYS, where)
        if "methods" not in g:
            raise r.fail(f"{where}methods", _MISSING, "a group needs a non-empty list 'methods'")
        methods = r.get(g, "methods", tuple[str, ...], where, check=_non_empty)
        names = r.get(g, "variants", tuple[str, ...], where, (DEFAULT_VARIANT,), _non_empty)
        for v in names:
            if v not in variants:
                raise r.fail(
                    f"{where}variants",
                    list(names),
                    f"names undefined variant {v!r}; defined: {', '.join(sorted(variants))}",
                )
        g_seeds = r.get(g, "seeds", tuple[int, ...], where, check=_seeds)
        g_eps = g.get("episodes")
        if g_eps is not None and g_eps != "default":
            ok = (isinstance(g_eps, int) and not isinstance(g_eps, bool) and g_eps >= 1) or (
                isinstance(g_eps, dict)
                and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1
                        for v in g_eps.values())
            )  # fmt: skip
            if not ok:
                raise r.fail(
                    f"{where}episodes",
                    g_eps,
                    'episodes must be a positive int, a table {task = int} or "default"',
                )
        g_robots = r.get(g, "robots", tuple[str, ...], where, check=_non_empty)
        groups.append(Group(methods, names, g_seeds, g_eps, g_robots))
    robots = []
    robot_tables = r.get(data, "robot", list[dict[str, Any]], "", [])
    for i, t in enumerate(robot_tables):
        where = f"[[robot]] #{i + 1}: "
        if "task" not in t:
            raise r.fail(f"{where}task", _MISSING, "a robot block needs 'task'")
        task = r.get(t, "task", str, where)
        where = f"[[robot]] #{i + 1} ({task}): "
        r.keys(t, set(RobotEntry.__dataclass_fields__), where)
        demonstrator = r.get(t, "demonstrator", str, where)
        demos = r.get(t, "demonstrators", tuple[str, ...], where, ())
        demos = demos or ((demonstrator,) if demonstrator else ())
        if demonstrator and demonstrator not in demos:
            demos = (demonstrator, *demos)
        robots.append(
            RobotEntry(
                task=task,
                demonstrator=demonstrator,
                demonstrators=demos,
                episodes=r.get(t, "episodes", int, where, check=_at_least_1),
                overrides=r.overrides(t.get("overrides", {}), f"{where}overrides"),
                methods=r.get(t, "methods", tuple[str, ...], where),
                eval_states=r.get(t, "eval_states", int, where, check=_eval_size),
                surface=r.surface(t.get("surface", {}), f"{where}surface"),
                episode_s=r.get(t, "episode_s", float, where, check=_positive),
            )
        )
    if not robots:
        raise SuiteError(f"{source}: a suite needs at least one [[robot]] block")
    tasks = [e.task for e in robots]
    for task in tasks:
        if tasks.count(task) > 1:
            raise r.fail("[[robot]] task", task, "two robot blocks name the same task")
    return Suite(
        name=r.get(data, "name", str, "", None) or Path(source).stem,
        description=r.get(data, "description", str, "", ""),
        robots=robots,
        groups=groups,
        variants=variants,
        seeds=r.get(data, "seeds", tuple[int, ...], "", (0,), _seeds),
        eval_states=r.get(data, "eval_states", int, "", 1000, _eval_size),
        checkpoint_every_s=r.get(data, "checkpoint_every_s", float, "", 60.0, _positive),
        workers=r.get(data, "workers", int, "", None, _at_least_1),
        source=source,
        text=text,
    )


# -- expansion ------------------------------------------------------------------------------
@cache
def _registered_tasks() -> tuple[str, ...]:
    from robots import task_ids

    return tuple(task_ids())


def available_methods() -> list[str]:
    """Training methods ``rpcl.train.train_run`` knows (its ``METHODS`` registry)."""
    import rpcl.train as train

    names = list(getattr(train, "METHODS", {}))
    extra = getattr(train, "available_methods", None)
    if callable(extra):
        names += [m for m in extra() if m not in names]
    return names


def method_supports(method: str, task: Any) -> str | None:
    """Why ``method`` cannot run on ``task`` (None when it can).

    A trainer class may say so itself with a ``supports(task) -> bool`` classmethod; MaxEnt
    IRL (``rpcl.baselines.maxent``) builds a tabular model of the discrete MountainCar and
    refuses any other task when it is constructed, so it is checked here by name.
    """
    from rpcl import baselines

    if method not in baselines.BASELINES:
        return None
    cls = baselines.baseline_class(method)
    supports = getattr(cls, "supports", None)
    if callable(supports):
        return None if supports(task) else f"{method} does not support {task.task_id}"
    if method == "maxent" and not (task.name == "mountaincar" and task.action_spec.discrete):
        return "maxent needs a tabular model: it runs on the discrete mountaincar only"
    return None


def variant_overrides(overrides: dict[str, Any]) -> dict[str, Any]:
    """A variant's (or robot's) override table as ``train_run`` overrides: ``paper_literal``
    expanded (:func:`rpcl.config.expand_switches`), lists as tuples."""
    from rpcl.config import expand_switches

    out = expand_switches(overrides)
    return {k: tuple(v) if isinstance(v, list) else v for k, v in out.items()}


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(d, sort_keys=True))


def expand(suite: Suite) -> Expansion:
    """The suite's cells on this installation; methods that do not apply are noted.

    Configurations are resolved (and validated) here, before any work starts, so that a
    misspelt hyper-parameter fails the suite at once rather than one cell at a time.
    """
    from rpcl.train import build_config

    notes: list[str] = []
    cells: list[Cell] = []
    tasks = resolve_names(suite)
    methods_known = available_methods()
    for entry in suite.robots:
        task = tasks[entry.task]
        n_eval = int(entry.eval_states or suite.eval_states)
        drivable = _drivable_demonstrators(task)
        for demo in entry.demonstrators:
            cells.append(
                Cell(
                    robot=task.task_id,
                    method=DEMONSTRATOR_PREFIX + demo,
                    variant=DEFAULT_VARIANT,
                    seed=0,
                    kind="demonstrator",
                    demonstrator=demo,
                    episodes=None,
                    overrides={},
                    config={},
                    eval_states=n_eval,
                    checkpoint_every_s=suite.checkpoint_every_s,
                )
            )
        learn_from = entry.demonstrator if entry.demonstrator in drivable else None
        seen: dict[tuple, list[int]] = {}  # (method, config json) -> indices into cells
        for group in suite.groups:
            for method in group.methods:
                if method not in methods_known:
                    continue
                if entry.methods is not None and method not in entry.methods:
                    continue
                if group.robots is not None and entry.task not in group.robots:
                    continue
                why = method_supports(method, task)
                if why:
                    note = f"{entry.task}: {method} skipped ({why})"
                    if note not in notes:
                        notes.append(note)
                    continue
                seeds = group.seeds or suite.seeds
                budget = group.budget(task.task_id, entry.episodes)
                for variant in group.variants:
                    overrides = {
                        **variant_overrides(entry.overrides),
                        **variant_overrides(suite.variants[variant]),
                    }
                    if isinstance(budget, int):
                        overrides["episodes"] = budget
                    try:
                        config = build_config(task, method, overrides)
                    except RobotError as exc:
                        raise SuiteError(
                            f"{suite.source}: [[robot]] {entry.task}, method {method}, variant "
                            f"{variant}: bad configuration: {exc}"
                        ) from None
                    needs_demo = config.reward_source == "learned" and config.rho > 0
                    if needs_demo and learn_from is None:
                        raise SuiteError(
                            f"{suite.source}: [[robot]] {entry.task}: demonstrator = "
                            f"(missing): {method} [{variant}] learns from demonstrations; name "
                            f"one of {', '.join(drivable) or 'none'}"
                        )
                    cfg = _jsonable(config.as_dict())
                    ident = (method, json.dumps(cfg, sort_keys=True))
                    if ident in seen:
                        for i in seen[ident]:
                            old = cells[i]
                            if variant not in old.aliases and variant != old.variant:
                                cells[i] = Cell.from_dict(
                                    {**old.to_dict(), "aliases": [*old.aliases, variant]}
                                )
                        continue
                    seen[ident] = list(range(len(cells), len(cells) + len(seeds)))
                    for seed in seeds:
                        cells.append(
                            Cell(
                                robot=task.task_id,
                                method=method,
                                variant=variant,
                                seed=seed,
                                kind="train",
                                demonstrator=learn_from if needs_demo else None,
                                episodes=config.episodes,
                                overrides=_jsonable(overrides),
                                config=cfg,
                                eval_states=n_eval,
                                checkpoint_every_s=suite.checkpoint_every_s,
                            )
                        )
    if not cells:
        raise SuiteError(
            f"{suite.source}: the suite has no cell to run"
            + (f" ({'; '.join(notes)})" if notes else "")
        )
    return Expansion(cells=cells, notes=notes)


def resolve_names(suite: Suite) -> dict[str, Any]:
    """Check that every robot, method, demonstrator and group robot the suite names exists
    on this installation; return the built tasks by id.

    Raises
    ------
    SuiteError
        The first unknown name, with the known ones.
    """
    from controllers import demonstrator_classes
    from robots import load_task

    src = suite.source
    registered = _registered_tasks()
    known_methods = available_methods()
    known_demos = sorted(demonstrator_classes())
    tasks: dict[str, Any] = {}
    for i, entry in enumerate(suite.robots):
        where = f"[[robot]] #{i + 1}"
        if entry.task not in registered:
            raise SuiteError(
                f"{src}: {where}: task = {json.dumps(entry.task)}: unknown robot; registered: "
                f"{', '.join(registered)}"
            )
        try:
            tasks[entry.task] = task = load_task(entry.task)
        except RobotError as exc:
            raise SuiteError(f"{src}: {where}: task = {json.dumps(entry.task)}: {exc}") from None
        drivable = _drivable_demonstrators(task)
        for demo in entry.demonstrators:
            if demo not in known_demos:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): demonstrator {json.dumps(demo)}: unknown "
                    f"demonstrator; registered: {', '.join(known_demos)}"
                )
            if demo not in drivable:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): demonstrator {json.dumps(demo)} does not "
                    f"drive this task; it is driven by: {', '.join(drivable) or 'none'}"
                )
        names = task.observation_names
        for key in ("x", "y", *(entry.surface.get("fixed") or {})):
            name = entry.surface.get(key, key)  # x / y name a feature; fixed's keys are one
            if entry.surface and name not in names:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): surface: {json.dumps(name)} is not an "
                    f"observation of {entry.task}; its observations: {', '.join(names)}"
                )
        for m in entry.methods or ():
            if m not in known_methods:
                raise SuiteError(
                    f"{src}: {where} ({entry.task}): methods: {json.dumps(m)}: unknown method; "
                    f"known: {', '.join(known_methods)}"
                )
    for i, group in enumerate(suite.groups):
        where = f"[[group]] #{i + 1}"
        for m in group.methods:
            if m not in known_methods:
                raise SuiteError(
                    f"{src}: {where}: methods: {json.dumps(m)}: unknown method; known: "
                    f"{', '.join(known_methods)}"
                )
        robots = [*(group.robots or ()), *(group.episodes if isinstance(group.episodes, dict)
                                            else ())]  # fmt: skip
        for r in robots:
            if r not in tasks:
                raise SuiteError(
                    f"{src}: {where}: robot {json.dumps(r)} has no [[robot]] block; the suite's "
                    f"robots: {', '.join(tasks)}"
                )
    return tasks


def _drivable_demonstrators(task: Any) -> list[str]:
    from controllers import demonstrators_for

    return demonstrators_for(task.name, task.variant)


def robot_entry(suite: Suite, task_id: str) -> RobotEntry | None:
    """The ``[[robot]]`` block of ``task_id`` in ``suite``."""
    for entry in suite.robots:
        if entry.task == task_id:
            return entry
    return None
