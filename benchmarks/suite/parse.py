"""Reading a suite file: the presets, and every value checked against one typed schema
(:func:`parse_suite`)."""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.suite.model import (
    DEFAULT_VARIANT,
    PRESET_DIR,
    Group,
    RobotEntry,
    Suite,
    SuiteError,
)
from rpcl.config import MAX_SEED, SIZE_MAXIMA
from rpcl.schema import MAX_DEPTH, SchemaError, check_value, nesting_depth

# The documented limits of a suite file (benchmarks/README.md), each refused in one line
# before any work: its size, how many variants, seeds and workers it names.
MAX_SUITE_BYTES = 1_000_000  # the largest preset is ~6 KB
MAX_VARIANTS = 1_000
MAX_SEEDS = 1_000
MAX_WORKERS = 1_024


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
    "early_stop",
    "verdict_variant",
    "workers",
    "variants",
    "group",
    "robot",
)
_GROUP_KEYS = ("methods", "variants", "seeds", "episodes", "robots", "early_stop")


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


def _episodes(x: int) -> str | None:
    top = SIZE_MAXIMA["episodes"]
    return _at_least_1(x) or (None if x <= top else f"must be at most {top} (E's maximum)")


def _folder_name(name: str) -> str | None:
    """Why ``name`` cannot be the folder ``results/<name>`` (None when it can): the suite's
    results stay under ``results/``, never in a folder a path in the name points to."""
    if (
        name not in ("", ".", "..")
        and len(name) <= 100
        and name.isprintable()
        and not any(sep in name for sep in ("/", "\\"))
    ):
        return None
    return (
        "a suite name is one folder name under results/ (no '/' or '\\', not '.' or '..', "
        "printable, at most 100 characters)"
    )


def _workers(x: int) -> str | None:
    return _at_least_1(x) or (None if x <= MAX_WORKERS else f"must be at most {MAX_WORKERS}")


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
    if min(xs) < 0 or max(xs) > MAX_SEED:
        return f"seeds must be in [0, {MAX_SEED}]"
    if len(xs) > MAX_SEEDS:
        return f"at most {MAX_SEEDS} seeds"
    return None


def _non_empty(xs: tuple[Any, ...]) -> str | None:
    return None if xs else "must not be empty"


def read_toml(text: str, source: str, what: str) -> dict[str, Any]:
    """The TOML ``text`` of ``source`` (a suite or ``--against`` file), nested at most
    :data:`rpcl.schema.MAX_DEPTH` levels deep.

    Raises
    ------
    SuiteError
        Not TOML, or nested deeper (one line, before the recursive parser runs out of stack).
    """
    too_deep = SuiteError(
        f"{source}: nested more than {MAX_DEPTH} arrays or tables deep; a {what} nests a few"
    )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError(f"{source}: not valid TOML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise too_deep from None
    if nesting_depth(data) > MAX_DEPTH:
        raise too_deep
    return data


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
    if len(text) > MAX_SUITE_BYTES:
        raise SuiteError(
            f"{source}: {len(text)} characters; a suite file holds at most {MAX_SUITE_BYTES}"
        )
    data = read_toml(text, source, "suite file")
    r = _Reader(source)
    for key in data:
        if key not in _TOP_KEYS:
            raise r.fail(key, data[key], f"unknown top-level key; known: {', '.join(_TOP_KEYS)}")
    variants: dict[str, dict[str, Any]] = {DEFAULT_VARIANT: {}}
    variant_tables = r.table(data.get("variants", {}), "variants")
    if len(variant_tables) > MAX_VARIANTS:
        raise SuiteError(
            f"{source}: variants: {len(variant_tables)} variants; a suite defines at most "
            f"{MAX_VARIANTS}"
        )
    for name, overrides in variant_tables.items():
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
            counts = list(g_eps.values()) if isinstance(g_eps, dict) else [g_eps]
            if not all(isinstance(v, int) and not isinstance(v, bool) and _episodes(v) is None
                       for v in counts):  # fmt: skip
                raise r.fail(
                    f"{where}episodes",
                    g_eps,
                    'episodes must be a positive int, a table {task = int} or "default" '
                    f"(at most {SIZE_MAXIMA['episodes']} episodes)",
                )
        g_robots = r.get(g, "robots", tuple[str, ...], where, check=_non_empty)
        g_early = r.get(g, "early_stop", bool, where)
        groups.append(Group(methods, names, g_seeds, g_eps, g_robots, g_early))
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
                episodes=r.get(t, "episodes", int, where, check=_episodes),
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
    verdict_variant = r.get(data, "verdict_variant", str, "", "recommended")
    if verdict_variant not in (*variants, DEFAULT_VARIANT, "recommended"):
        raise r.fail(
            "verdict_variant", verdict_variant, f"no such variant; the suite's: {sorted(variants)}"
        )
    name = r.get(data, "name", str, "", None, _folder_name) or Path(source).stem
    if (why := _folder_name(name)) is not None:  # a file name that is no folder name
        raise r.fail("name (the file's stem)", name, why)
    return Suite(
        name=name,
        description=r.get(data, "description", str, "", ""),
        robots=robots,
        groups=groups,
        variants=variants,
        seeds=r.get(data, "seeds", tuple[int, ...], "", (0,), _seeds),
        eval_states=r.get(data, "eval_states", int, "", 1000, _eval_size),
        checkpoint_every_s=r.get(data, "checkpoint_every_s", float, "", 60.0, _positive),
        early_stop=r.get(data, "early_stop", bool, "", False),
        verdict_variant=verdict_variant,
        workers=r.get(data, "workers", int, "", None, _workers),
        source=source,
        text=text,
    )
