"""``rpcl bench check``: compare a result store with a reference file of expectations.

A reference file is TOML::

    [meta]
    results = "results/quick"       # default results folder (``--results``/``--out`` win)
    description = "..."

    [[expect]]                      # a value measured against another method's
    robot = "cartpole"
    method = "rpcl"                 # or "demonstrator:lqr-paper"
    variant = "default"             # optional
    metric = "mean"                 # see METRICS
    op = ">="                       # >=, <=, >, <, ==, !=, or "no-worse" / "better"
    value_of = "demonstrator:lqr-paper"   # same metric of that method (same robot)
    factor = 1.0                    # optional: compare with factor * that value + offset
    offset = 0.0

    [[expect]]                      # a ratio to a reference number
    robot = "cartpole"
    method = "ac-env"
    metric = "mean"
    reference = 1000.0
    min_ratio = 0.95                # at least 95 % of it (direction-aware: for a score
                                    # where lower is better, at most reference / 0.95)

    [[expect]]                      # an absolute bound
    robot = "*"                     # any robot / method: counts over the whole store
    metric = "crashed"              # failed = diverged (training blew up: a result) +
    op = "=="                       # crashed (any other error)
    value = 0

``collapses`` counts a group's seeds whose final policy collapsed late
(:func:`benchmarks.results.late_collapse`).

``policy = "early-stop"`` reads a score or rate metric of the group's early-stopped policies
(suite option ``early_stop``: chosen on validation states) instead of its final ones
(``"final"``, the default); ``value_of`` always reads the other method's final policies (a
demonstrator has only those). Count metrics read the cells, so they take no ``policy``.

``no-worse`` and ``better`` follow the task's score direction (``>=`` / ``>`` where higher
is better, ``<=`` / ``<`` where lower is). The check exits 1 with a readable table of
every expectation, measured value and requirement when any expectation fails.
"""

from __future__ import annotations

import math
import operator
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.results import collect, demonstrator_scale, seed_stability
from benchmarks.suite import MAX_SUITE_BYTES, SuiteError, read_toml
from benchmarks.tabular import text_table
from rpcl.schema import SchemaError, check_values, dataclass_types

SCORE_METRICS = ("mean", "median", "iqm", "iqm_low", "iqm_high", "min", "max")
RATE_METRICS = ("win", "tie", "loss", "success_rate", "cap_share", "demo_cap_share")
COUNT_METRICS = ("failed", "diverged", "crashed", "missing", "n_seeds", "n_states", "collapses")
METRICS = (*SCORE_METRICS, *RATE_METRICS, *COUNT_METRICS, "std", "seed_std")
POLICIES = ("final", "early-stop")  # which of a learner group's policies a metric reads
OPS = {
    ">=": operator.ge,
    "<=": operator.le,
    ">": operator.gt,
    "<": operator.lt,
    "==": operator.eq,
    "!=": operator.ne,
}
DEFAULT_RESULTS = "results/quick"


class CheckError(ValueError):
    """A reference file is malformed."""


@dataclass
class Expectation:
    """One ``[[expect]]`` block."""

    robot: str
    metric: str = "mean"
    method: str = "*"
    variant: str = "default"
    op: str | None = None
    value: float | None = None
    value_of: str | None = None
    factor: float = 1.0
    offset: float = 0.0
    reference: float | None = None
    min_ratio: float | None = None
    max_ratio: float | None = None
    tolerance: float = 0.0
    policy: str = "final"  # or "early-stop": the group's early-stopped policies
    note: str = ""
    index: int = 0

    def describe(self) -> str:
        who = f"{self.robot} {self.method}" + (
            f" [{self.variant}]" if self.variant != "default" else ""
        )
        early = f" ({self.policy})" if self.policy != "final" else ""
        return f"#{self.index} {who} {self.metric}{early}"


@dataclass
class Outcome:
    """The result of checking one expectation."""

    expectation: Expectation
    passed: bool
    measured: float | None
    required: str
    detail: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def load_reference(path: str | Path) -> tuple[dict[str, Any], list[Expectation]]:
    """Read a reference file: its ``[meta]`` table and its expectations."""
    path = Path(path)
    if not path.is_file():
        raise CheckError(f"reference file {path} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CheckError(f"{path}: cannot read the reference file ({exc})") from None
    if len(text) > MAX_SUITE_BYTES:  # a reference file is a suite's companion: same bound
        raise CheckError(f"{path}: {len(text)} characters; at most {MAX_SUITE_BYTES}")
    try:
        data = read_toml(text, str(path), "reference file")
    except SuiteError as exc:
        raise CheckError(str(exc)) from None
    known = set(Expectation.__dataclass_fields__) - {"index"}
    types = dataclass_types(Expectation, exclude=("index",))
    blocks = data.get("expect") or []
    if not isinstance(blocks, list) or not all(isinstance(b, dict) for b in blocks):
        raise CheckError(f"{path}: expect = {_short(blocks)}: expected [[expect]] tables")
    if not isinstance(data.get("meta") or {}, dict):
        raise CheckError(f"{path}: meta = {_short(data['meta'])}: expected a [meta] table")
    out = []
    for i, block in enumerate(blocks, start=1):
        extra = sorted(set(block) - known)
        if extra:
            raise CheckError(f"{path}: expectation {i} has unknown key(s) {extra}")
        if "robot" not in block:
            raise CheckError(f"{path}: expectation {i} needs 'robot'")
        try:
            typed = check_values(block, types, "key")
        except SchemaError as exc:
            raise CheckError(f"{path}: expectation {i}: {exc}") from None
        e = Expectation(**typed, index=i)
        if e.metric not in METRICS:
            raise CheckError(f"{path}: expectation {i}: metric {e.metric!r}; choose {METRICS}")
        if e.policy not in POLICIES:
            raise CheckError(f"{path}: expectation {i}: policy {e.policy!r}; choose {POLICIES}")
        if e.policy != "final" and e.metric in COUNT_METRICS:
            raise CheckError(
                f"{path}: expectation {i}: metric {e.metric!r} counts cells and takes no policy"
            )
        modes = [e.value is not None, e.value_of is not None, e.reference is not None]
        if sum(modes) != 1:
            raise CheckError(
                f"{path}: expectation {i} needs exactly one of value, value_of, reference"
            )
        if e.reference is not None and e.min_ratio is None and e.max_ratio is None:
            raise CheckError(f"{path}: expectation {i}: reference needs min_ratio or max_ratio")
        if e.reference is None and e.op is None:
            raise CheckError(f"{path}: expectation {i} needs 'op'")
        if e.op is not None and e.op not in (*OPS, "no-worse", "better"):
            raise CheckError(f"{path}: expectation {i}: unknown op {e.op!r}")
        out.append(e)
    if not out:
        raise CheckError(f"{path}: no [[expect]] blocks")
    return dict(data.get("meta") or {}), out


def _short(value: Any) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _metric(
    res: Any, robot: str, method: str, variant: str, metric: str, policy: str = "final"
) -> float | None:
    if metric in ("failed", "diverged", "crashed", "missing"):
        if method == "*":
            variant = "*"
        if metric == "missing":
            items = [k[:3] for k in res.missing]
        else:
            keep = {
                "failed": lambda r: True,
                "diverged": lambda r: r.divergence is not None,
                "crashed": lambda r: r.divergence is None,
            }[metric]
            items = [(r.robot, r.method, r.variant) for r in res.failed if keep(r)]
        n = 0
        for r, m, v in items:
            if robot in ("*", r) and method in ("*", m) and variant in ("*", v):
                n += 1
        return float(n)
    if policy == "early-stop":
        g = res.early_stop.get((robot, method, variant))
        final = res.group(robot, method, variant)  # a variant stored under another name
        if g is None and final is not None:
            g = res.early_stop.get((final.robot, final.method, final.variant))
    else:
        g = res.group(robot, method, variant)
    if g is None:
        return None
    if metric == "collapses":
        scale = demonstrator_scale(res, robot)
        seeds = [seed_stability(r, res.tasks[robot], scale) for r in g.records]
        return float(sum(1 for st in seeds if st is not None and st.collapse))
    value = g.stats.get(metric)
    return None if value is None else float(value)


def _op(e: Expectation, higher_is_better: bool) -> str:
    if e.op == "no-worse":
        return ">=" if higher_is_better else "<="
    if e.op == "better":
        return ">" if higher_is_better else "<"
    return e.op or ">="


def evaluate_expectation(res: Any, e: Expectation) -> Outcome:
    """Check one expectation against collected results (:func:`benchmarks.results.collect`)."""
    info = res.tasks.get(e.robot)
    hib = info.higher_is_better if info else True
    if e.metric not in SCORE_METRICS:
        hib = e.metric not in (
            "loss",
            "std",
            "seed_std",
            "failed",
            "diverged",
            "crashed",
            "missing",
            "collapses",
        )
    measured = _metric(res, e.robot, e.method, e.variant, e.metric, e.policy)
    if measured is None:
        which = f" ({e.policy} policies)" if e.policy != "final" else ""
        return Outcome(e, False, None, "-", f"no results for this robot/method/variant{which}")
    if isinstance(measured, float) and math.isnan(measured):
        return Outcome(e, False, measured, "-", "the metric is undefined (NaN) here")
    if e.reference is not None:
        if e.reference <= 0:  # measured * ratio would move the bound past the reference
            return Outcome(e, False, measured, "-", "a ratio bound needs a reference > 0")
        checks = []
        if e.min_ratio is not None:
            bound = e.reference * e.min_ratio if hib else e.reference / e.min_ratio
            checks.append((">=" if hib else "<=", bound))
        if e.max_ratio is not None:
            bound = e.reference * e.max_ratio if hib else e.reference / e.max_ratio
            checks.append(("<=" if hib else ">=", bound))
        ok = all(OPS[o](measured, b) for o, b in checks)
        required = " and ".join(f"{o} {b:.4g}" for o, b in checks)
        return Outcome(e, ok, measured, required, f"ratio to reference {e.reference:g}")
    op = _op(e, hib)
    if e.value_of is not None:
        other_method, _, other_variant = e.value_of.partition("@")
        other = _metric(res, e.robot, other_method, other_variant or "default", e.metric)
        if other is None:
            return Outcome(e, False, measured, "-", f"no results for {e.value_of}")
        target = e.factor * other + e.offset
        source = f"{e.value_of}.{e.metric}"
        if e.factor != 1.0 or e.offset:
            source = f"{e.factor:g} × {source} + {e.offset:g}"
    else:
        target = float(e.value)  # type: ignore[arg-type]
        source = "value"
    if op in ("==", "!=") and e.tolerance:
        close = abs(measured - target) <= e.tolerance
        ok = close if op == "==" else not close
        required = f"{op} {target:.4g} ± {e.tolerance:g}"
    else:
        ok = OPS[op](measured, target)
        required = f"{op} {target:.4g}"
    return Outcome(e, bool(ok), measured, required, f"({source})")


def format_outcomes(outcomes: list[Outcome]) -> str:
    """A fixed-width table: status, expectation, measured, required, difference."""
    rows = []
    for o in outcomes:
        m = "-" if o.measured is None else f"{o.measured:.4g}"
        rows.append(
            [
                "ok" if o.passed else "FAIL",
                o.expectation.describe(),
                m,
                o.required,
                o.detail + (f"  # {o.expectation.note}" if o.expectation.note else ""),
            ]
        )
    header = ["", "expectation", "measured", "required", "detail"]
    return text_table(header, rows)


def check(
    results_dir: str | Path, reference: str | Path, reps: int = 500
) -> tuple[bool, list[Outcome]]:
    """Check every expectation of ``reference`` against the store in ``results_dir``."""
    results_dir = Path(results_dir)
    if not (results_dir / "results.sqlite").exists():
        raise CheckError(f"no results store in {results_dir} (run `rpcl bench` first)")
    _, expectations = load_reference(reference)
    res = collect(results_dir, reps=reps)
    outcomes = [evaluate_expectation(res, e) for e in expectations]
    return all(o.passed for o in outcomes), outcomes


def cli_check(args: Any) -> int:
    """Entry of ``rpcl bench check --against FILE [--results DIR | --out DIR]``."""
    meta, _ = load_reference(args.against)
    results = (
        getattr(args, "results", None)
        or getattr(args, "out", None)
        or meta.get("results")
        or DEFAULT_RESULTS
    )
    _, outcomes = check(results, args.against)
    failed = [o for o in outcomes if not o.passed]
    print(f"rpcl bench check: {results} against {args.against}")
    print(format_outcomes(outcomes))
    if failed:
        print(
            f"rpcl bench check: {len(failed)} of {len(outcomes)} expectations FAILED",
            file=sys.stderr,
        )
        return 1
    print(f"rpcl bench check: all {len(outcomes)} expectations hold")
    return 0
