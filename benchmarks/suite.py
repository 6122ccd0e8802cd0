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

Robots that are not registered (not installed yet), demonstrators that do not drive a task,
methods the trainer does not know and methods that do not apply to a robot (MaxEnt IRL
needs the tabular model of the discrete MountainCar) are skipped with a note, never a
crash, so a preset may name robots other engineers are still adding. A ``[[robot]]`` block
with ``methods = []`` only evaluates its demonstrators. Two variants that resolve to the same
configuration on a robot (``gamma-0.9-0.995`` is the cart-pole's default Γ) run once; the
cell records the other names as aliases.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

PRESET_DIR = Path(__file__).with_name("presets")
SOURCE_PACKAGES = ("rpcl", "robots", "controllers")
DEMONSTRATOR_PREFIX = "demonstrator:"
DEFAULT_VARIANT = "default"


class SuiteError(ValueError):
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
            raise SuiteError(f"suite file {path} does not exist")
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
    text = path.read_text()
    return parse_suite(text, source=str(path))


def parse_suite(text: str, source: str = "<string>") -> Suite:
    """Parse the TOML text of a suite; malformed content raises :class:`SuiteError`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError(f"{source}: not valid TOML: {exc}") from exc
    known = {
        "name",
        "description",
        "seeds",
        "eval_states",
        "checkpoint_every_s",
        "workers",
        "variants",
        "group",
        "robot",
    }
    unknown = sorted(set(data) - known)
    if unknown:
        raise SuiteError(f"{source}: unknown top-level key(s) {unknown}; known: {sorted(known)}")
    variants = {DEFAULT_VARIANT: {}}
    for name, overrides in (data.get("variants") or {}).items():
        if not isinstance(overrides, dict):
            raise SuiteError(f"{source}: variant {name!r} must be a table of overrides")
        variants[name] = dict(overrides)
    groups = []
    for i, g in enumerate(data.get("group") or []):
        methods = g.get("methods")
        if not methods or not isinstance(methods, list):
            raise SuiteError(f"{source}: group {i + 1} needs a non-empty list 'methods'")
        names = tuple(g.get("variants") or (DEFAULT_VARIANT,))
        missing = [v for v in names if v not in variants]
        if missing:
            raise SuiteError(
                f"{source}: group {i + 1} names undefined variant(s) {missing}; "
                f"defined: {sorted(variants)}"
            )
        extra = sorted(set(g) - {"methods", "variants", "seeds", "episodes", "robots"})
        if extra:
            raise SuiteError(f"{source}: group {i + 1} has unknown key(s) {extra}")
        g_seeds = g.get("seeds")
        if g_seeds is not None:
            if not isinstance(g_seeds, list) or not g_seeds or len(set(g_seeds)) != len(g_seeds):
                raise SuiteError(f"{source}: group {i + 1}: seeds must be distinct integers")
            g_seeds = tuple(int(x) for x in g_seeds)
        g_eps = g.get("episodes")
        ok_eps = (
            g_eps is None
            or g_eps == "default"
            or (isinstance(g_eps, int) and g_eps >= 1)
            or (
                isinstance(g_eps, dict)
                and all(isinstance(v, int) and v >= 1 for v in g_eps.values())
            )
        )
        if not ok_eps:
            raise SuiteError(
                f"{source}: group {i + 1}: episodes must be a positive int, a table "
                '{task = int} or "default"'
            )
        g_robots = g.get("robots")
        if g_robots is not None and not (
            isinstance(g_robots, list) and all(isinstance(r, str) for r in g_robots)
        ):
            raise SuiteError(f"{source}: group {i + 1}: robots must be a list of task ids")
        groups.append(
            Group(tuple(methods), names, g_seeds, g_eps, tuple(g_robots) if g_robots else None)
        )
    robots = []
    for i, r in enumerate(data.get("robot") or []):
        if "task" not in r:
            raise SuiteError(f"{source}: robot block {i + 1} needs 'task'")
        fields_ = set(RobotEntry.__dataclass_fields__)
        extra = sorted(set(r) - fields_)
        if extra:
            raise SuiteError(f"{source}: robot {r['task']!r} has unknown key(s) {extra}")
        demonstrator = r.get("demonstrator")
        demos = tuple(r.get("demonstrators") or ([demonstrator] if demonstrator else []))
        if demonstrator and demonstrator not in demos:
            demos = (demonstrator, *demos)
        episodes = r.get("episodes")
        if episodes is not None and (not isinstance(episodes, int) or episodes < 1):
            raise SuiteError(f"{source}: robot {r['task']!r}: episodes must be a positive int")
        episode_s = r.get("episode_s")
        if episode_s is not None and (not isinstance(episode_s, (int, float)) or episode_s <= 0):
            raise SuiteError(f"{source}: robot {r['task']!r}: episode_s must be positive")
        robots.append(
            RobotEntry(
                task=str(r["task"]),
                demonstrator=demonstrator,
                demonstrators=demos,
                episodes=episodes,
                overrides=dict(r.get("overrides") or {}),
                methods=tuple(r["methods"]) if "methods" in r else None,
                eval_states=r.get("eval_states"),
                surface=dict(r.get("surface") or {}),
                episode_s=float(episode_s) if episode_s is not None else None,
            )
        )
    if not robots:
        raise SuiteError(f"{source}: a suite needs at least one [[robot]] block")
    seeds = tuple(int(s) for s in data.get("seeds", [0]))
    if not seeds or len(set(seeds)) != len(seeds):
        raise SuiteError(f"{source}: seeds must be a non-empty list of distinct integers")
    eval_states = int(data.get("eval_states", 1000))
    if eval_states < 1:
        raise SuiteError(f"{source}: eval_states must be >= 1")
    return Suite(
        name=str(data.get("name") or Path(source).stem),
        description=str(data.get("description", "")),
        robots=robots,
        groups=groups,
        variants=variants,
        seeds=seeds,
        eval_states=eval_states,
        checkpoint_every_s=float(data.get("checkpoint_every_s", 60.0)),
        workers=data.get("workers"),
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
    """A variant's TOML table as ``train_run`` overrides (``paper_literal`` expanded)."""
    from rpcl.config import PAPER_LITERAL

    out: dict[str, Any] = {}
    for key, value in overrides.items():
        if key == "paper_literal":
            if value:
                out.update(PAPER_LITERAL)
            continue
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(d, sort_keys=True))


def expand(suite: Suite) -> Expansion:
    """The suite's cells on this installation; skipped robots/methods are noted.

    Configurations are resolved (and validated) here, before any work starts, so that a
    misspelt hyper-parameter fails the suite at once rather than one cell at a time.
    """
    from robots import load_task
    from rpcl.train import build_config

    notes: list[str] = []
    cells: list[Cell] = []
    registered = _registered_tasks()
    methods_known = available_methods()
    for m in suite.learning_methods:
        if m not in methods_known:
            notes.append(
                f"method {m!r} is not available in rpcl.train (known: {methods_known}); skipped"
            )
    for entry in suite.robots:
        if entry.task not in registered:
            notes.append(
                f"robot {entry.task!r} is not registered on this installation "
                f"(registered: {', '.join(registered)}); skipped"
            )
            continue
        try:
            task = load_task(entry.task)
        except Exception as exc:
            notes.append(f"robot {entry.task!r} cannot be built ({exc}); skipped")
            continue
        n_eval = int(entry.eval_states or suite.eval_states)
        drivable = _drivable_demonstrators(task)
        for demo in entry.demonstrators:
            if demo not in drivable:
                notes.append(
                    f"{entry.task}: demonstrator {demo!r} does not drive this task "
                    f"(available: {drivable}); skipped"
                )
                continue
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
                    overrides = {**entry.overrides, **variant_overrides(suite.variants[variant])}
                    if isinstance(budget, int):
                        overrides["episodes"] = budget
                    try:
                        config = build_config(task, method, overrides)
                    except Exception as exc:
                        raise SuiteError(
                            f"{entry.task} {method} [{variant}]: bad configuration: {exc}"
                        ) from exc
                    needs_demo = config.reward_source == "learned" and config.rho > 0
                    if needs_demo and learn_from is None:
                        notes.append(
                            f"{entry.task}: {method} [{variant}] needs a demonstrator "
                            f"(suite names {entry.demonstrator!r}, available {drivable}); "
                            "skipped"
                        )
                        continue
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
    return Expansion(cells=cells, notes=notes)


def _drivable_demonstrators(task: Any) -> list[str]:
    from controllers import demonstrators_for

    return demonstrators_for(task.name, task.variant)


def robot_entry(suite: Suite, task_id: str) -> RobotEntry | None:
    """The ``[[robot]]`` block of ``task_id`` in ``suite``."""
    for entry in suite.robots:
        if entry.task == task_id:
            return entry
    return None
