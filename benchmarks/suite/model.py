"""A suite as data: its robots, groups and variants, the cells it expands into, and the
source hash that keys a cell's results."""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from robots import RobotError

PRESET_DIR = Path(__file__).parents[1] / "presets"  # benchmarks/presets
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
    early_stop: bool | None = None  # None: the suite's ``early_stop``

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
    early_stop: bool = False  # learner cells also report their snapshot best on validation
    # The RPCL variant the report's verdict shows per task (then the default where a task
    # lacks it): a suite whose chosen configuration has another name than `recommended`.
    verdict_variant: str = "recommended"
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
    early_stop
        A training cell also chooses, after training, its policy best on validation states
        among its snapshots and final checkpoint, and evaluates that one on the same
        evaluation states (:func:`benchmarks.early_stop.choose_on_validation`).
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
    early_stop: bool = False

    @property
    def cell_id(self) -> str:
        """A file-system friendly, human-readable name of the cell."""
        raw = f"{self.robot}__{self.method}__{self.variant}__s{self.seed}"
        return re.sub(r"[^A-Za-z0-9_.=-]+", "-", raw)

    @property
    def label(self) -> str:
        return f"{self.robot} {self.method} [{self.variant}] s{self.seed}"

    def identity(self) -> dict[str, Any]:
        """What defines the cell's result (hashed with the source code into its key).

        ``early_stop`` enters only when it is on: it adds a result (the early-stopped
        policy's), so a cell stored without one is never taken for a cell that has it,
        and every cell without the option keeps the key it always had.
        """
        ident = {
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
        if self.early_stop:
            ident["early_stop"] = True
        return ident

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
    root = root or Path(__file__).resolve().parents[2]  # the repository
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


def robot_entry(suite: Suite, task_id: str) -> RobotEntry | None:
    """The ``[[robot]]`` block of ``task_id`` in ``suite``."""
    for entry in suite.robots:
        if entry.task == task_id:
            return entry
    return None
