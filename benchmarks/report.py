"""Tables (Markdown, CSV, LaTeX), figures and ``report.md`` from a suite's result store.

Tables
------
``table1``
    Per robot: RPCL vs the demonstrator it learns from vs AC with the environment reward
    (the paper's Table 1).
``table2``
    Effect of the discount set Γ of the stereo utility (the paper's Table 2): RPCL cells
    whose variant changes only ``gammas``, one row per Γ.
``table3``
    Methods as rows, robots as columns, the demonstrator last (the paper's Table 3 layout;
    the IRL baselines appear as soon as a suite runs them).
``ablation``
    RPCL against its controls (``rpcl-rho0``, ``constant-reward``, ``frozen-reward``,
    ``ac-env``) and its other variants (``paper-literal``).
``seeds``
    Per learner row and task, how many seeds succeed (from ≥ 90 % of the evaluation
    states), final policy and early-stopped: a mean success rate does not tell every seed
    half-way from half the seeds all the way.
``stability``
    Per seed, the final policy against its best snapshot (late collapses).
``early_stop``
    Only for cells run with the suite option ``early_stop = true``: the final policy
    beside the snapshot chosen on validation states (the experimenter's selection, not the
    paper's protocol), with each seed's chosen episode. The verdict and every other table
    report the final policy.
``demonstrators``
    Every demonstrator evaluated (e.g. ``lqr`` and the paper's ``lqr-paper``).

Each table comes twice: the paper's layout with mean ± std (over all seeds x initial
states), and a long form with median, IQM [95 % stratified-bootstrap CI], the per-seed
means and the paired win / tie / loss rates against the demonstrator on the same initial
states, with the share of states where that demonstrator already reaches the score cap.

Regenerate from the stored results alone with ``python -m benchmarks.report DIR``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from string import Template

from benchmarks.commands import on_store, results_parser
from benchmarks.figures import make_figures
from benchmarks.results import GroupResult, Results, collect, suite_cells
from benchmarks.stats import DEFAULT_REPS
from benchmarks.suite import DEFAULT_VARIANT, DEMONSTRATOR_PREFIX, Suite, load_suite
from benchmarks.tables import build_tables
from benchmarks.tables.table import Table, write_tables
from benchmarks.verdict import verdict_markdown
from rpcl.files import write_atomic


def write_report(
    out: str | Path,
    suite: Suite | None = None,
    figures: bool = True,
    reps: int = DEFAULT_REPS,
    cells: list[tuple[str, str, str, int]] | None = None,
) -> Path:
    """Write ``report.md``, ``tables/`` and ``figures/`` into the output folder ``out``.

    ``cells``: report these ``(robot, method, variant, seed)`` cells (e.g. a whole suite's,
    :func:`benchmarks.results.suite_cells`) instead of the store's last run's, as
    :func:`benchmarks.results.collect` reads them.
    """
    out = Path(out)
    res = collect(out, suite=suite, reps=reps, cells=cells)
    tables = build_tables(res)
    table_paths = write_tables(res, tables, out / "tables")
    figure_paths: dict[str, list[Path]] = {}
    figure_errors: list[str] = []
    if figures:
        figure_paths, figure_errors = make_figures(res, out / "figures")
    summary = {
        "groups": {
            f"{g.robot}|{g.method}|{g.variant}": {k: v for k, v in g.stats.items()}
            for g in res.groups.values()
        },
        "failed": [r.cell_id for r in res.failed],
        "missing": [list(k) for k in res.missing],
    }
    write_atomic(out / "summary.json", json.dumps(summary, indent=1))
    text = render_report(res, tables, table_paths, figure_paths, figure_errors)
    write_atomic(out / "report.md", text)
    return out / "report.md"


def _rel(path: Path, base: Path) -> str:
    try:
        return str(path.relative_to(base))
    except ValueError:
        return str(path)


TEMPLATE = Path(__file__).with_name("report_template.md")


def render_report(
    res: Results,
    tables: list[Table],
    table_paths: dict[str, dict[str, Path]],
    figure_paths: dict[str, list[Path]],
    figure_errors: list[str],
) -> str:
    """The text of ``report.md``: :data:`TEMPLATE` (``string.Template``) filled in.

    The template holds the report's fixed text and order; the blocks that repeat (verdict
    lines, budgets, notes, tables, figures, failed and missing cells, the suite file) are
    built here.
    """
    out = res.out
    suite = res.suite
    sessions = res.sessions
    last = sessions[-1] if sessions else {}
    machine = last.get("machine", {})
    wall = sum(
        (s["finished_at"] or s["started_at"]) - s["started_at"]
        for s in sessions
        if s.get("finished_at")
    )
    cell_time = sum(r.wall_time_s or 0 for g in res.groups.values() for r in g.records)
    cpu_times = [(r.worker or {}).get("cpu_time_s") for g in res.groups.values() for r in g.records]
    cell_cpu = (
        f"; cell CPU time {sum(cpu_times) / 60:.1f} min"
        if cpu_times and None not in cpu_times
        else ""  # stores written before workers recorded it
    )
    seeds = sorted({s for g in res.groups.values() for s in g.seeds if g.kind_is_train()})
    name = suite.name if suite else "?"
    preset_arg = (
        name
        if suite and suite.source.endswith(f"presets/{name}.toml")
        else (suite.source if suite else "?")
    )
    notes = ""
    if res.notes:
        notes = "## Notes\n\n" + "".join(f"* {n}\n" for n in res.notes) + "\n"
    table_files = "; ".join(
        f"{t.name} ("
        + ", ".join(f"[{ext}]({_rel(p, out)})" for ext, p in table_paths.get(t.name, {}).items())
        + ")"
        for t in tables
    )
    figures = [] if figure_paths else ["_No figures._"]
    for title, paths in figure_paths.items():
        for p in (p for p in paths if p.suffix == ".png"):
            pdf = p.with_suffix(".pdf")
            figures += [
                f"**{title}** ({_rel(p, out)}, [pdf]({_rel(pdf, out)}))",
                "",
                f"![{title}]({_rel(p, out)})",
                "",
            ]
    figures += [f"* figure skipped: {err}" for err in figure_errors]
    fields = {
        "name": name,
        "verdict": "".join(line + "\n" for line in verdict_markdown(res)),
        "description": suite.description.strip() if suite and suite.description else "",
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
        "store": _rel(out / "results.sqlite", out),
        "preset": preset_arg,
        "out": out,
        "cpus": machine.get("cpu_count", "?"),
        "platform": machine.get("platform", "?"),
        "python": machine.get("python", "?"),
        "host": machine.get("host", "?"),
        "packages": ", ".join(f"{k} {v}" for k, v in (machine.get("versions") or {}).items() if v),
        "seeds": ", ".join(map(str, seeds)) or "–",
        "states": ", ".join(f"{g.robot} {g.stats['n_states']}" for g in _one_per_robot(res)),
        "wall_min": f"{wall / 60:.1f}",
        "n_sessions": len(sessions),
        "backends": ", ".join(str(s["backend"]) + "×" + str(s["workers"]) for s in sessions),
        "cell_min": f"{cell_time / 60:.1f}",
        "cell_cpu": cell_cpu,
        "source_hash": last.get("source_hash", "?"),
        "command": last.get("command", "?"),
        "n_done": sum(len(g.records) for g in res.groups.values()),
        "n_failed": len(res.failed),
        "n_diverged": sum(1 for r in res.failed if r.divergence),
        "n_missing": len(res.missing),
        "budget": "".join(line + "\n" for line in budget_lines(res) + early_stop_lines(res)),
        "notes": notes,
        "table_files": table_files,
        "tables": "\n".join(t.markdown() for t in tables),
        "figures": "\n".join([*figures, ""]),
        "appendix": "".join("\n" + "\n".join(s) for s in _appendix(res) if s),
    }
    # The template file's final newline is not part of the report (the appendix, when
    # there is one, starts on a line of its own).
    return Template(TEMPLATE.read_text().removesuffix("\n")).substitute(fields)


def _appendix(res: Results) -> list[list[str]]:
    """The lines of the sections after the figures: failed cells (with their tracebacks),
    missing cells, the suite definition; an empty list for a section with nothing in it."""
    failed: list[str] = []
    if res.failed:
        failed = ["## Failed cells", ""]
        for r in res.failed:
            last_line = (r.error or "").strip().splitlines()[-1:] or ["?"]
            failed += [
                f"<details><summary>{r.robot} {r.method} [{r.variant}] seed {r.seed}: "
                f"{last_line[0]}</summary>",
                "",
                "```",
                (r.error or "").strip(),
                "```",
                "",
                "</details>",
                "",
            ]
    missing: list[str] = []
    if res.missing:
        missing = ["## Missing cells (not run yet, or interrupted)", ""]
        missing += [f"* {k[0]} {k[1]} [{k[2]}] seed {k[3]}" for k in res.missing]
        missing.append("")
    suite_text: list[str] = []
    if res.suite is not None:
        suite_text = ["## Suite definition", "", f"From `{res.suite.source}`:", "", "```toml"]
        suite_text += [res.suite.text.strip(), "```", ""]
    return [failed, missing, suite_text]


def budget_lines(res: Results) -> list[str]:
    """Per task: each learning method's seeds and budget E, as run (from the store)."""
    lines = []
    for robot in res.robots:
        parts = []
        keys = {(g.method, g.variant) for g in res.groups.values() if g.robot == robot}
        keys |= {(r.method, r.variant) for r in res.failed if r.robot == robot}
        for method, variant in sorted(keys):
            if method.startswith(DEMONSTRATOR_PREFIX):
                continue
            g = res.groups.get((robot, method, variant))
            recs = list(g.records if g else []) + res.failures(robot, method, variant)
            seeds = sorted({r.seed for r in recs})
            eps = sorted({r.cell.get("episodes") for r in recs if r.cell.get("episodes")})
            name = method + ("" if variant == DEFAULT_VARIANT else f" [{variant}]")
            e = "/".join(str(x) for x in eps) or "?"
            parts.append(f"{name} E={e} × {len(seeds)} seed{'s' if len(seeds) != 1 else ''}")
        if parts:
            n = next((g.stats["n_states"] for g in res.groups.values() if g.robot == robot), "?")
            lines.append(f"  * {robot} ({n} evaluation states): " + "; ".join(parts) + ".")
    if lines:
        lines.insert(0, "* Budgets as run (E: episodes, or BC epochs / MaxEnt iterations):")
    return lines


def early_stop_lines(res: Results) -> list[str]:
    """Which learner groups also report a policy early-stopped on validation states."""
    if not res.early_stop:
        return []
    variants: dict[tuple[str, str], list[str]] = {}
    for g in res.early_stop.values():
        variants.setdefault((g.robot, g.method), []).append(g.variant)
    names = [
        f"{robot} {method}" + ("" if vs == [DEFAULT_VARIANT] else f" [{', '.join(vs)}]")
        for (robot, method), vs in variants.items()
    ]
    return [
        "* Early stopping on validation states (suite option `early_stop`): "
        + "; ".join(names)
        + ". Table `early_stop` reports the chosen policy beside the final one: the "
        "experimenter's selection, not the paper's protocol; the verdict and every other "
        "table report the final policy."
    ]


def _one_per_robot(res: Results) -> list[GroupResult]:
    seen: dict[str, GroupResult] = {}
    for g in res.groups.values():
        seen.setdefault(g.robot, g)
    return [seen[r] for r in res.robots if r in seen]


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.report DIR [--no-figures] [--suite SUITE]``: rewrite the report
    of DIR.

    By default the report holds the cells of the store's last ``rpcl bench`` run. With
    ``--suite`` (a preset name or a suite file) it holds every cell of that suite, each from
    its newest stored record: for a store filled in phases, each phase a part of one suite
    run from its own commit."""
    prog = "python -m benchmarks.report"
    p = results_parser(prog, main.__doc__)
    p.add_argument("--no-figures", action="store_true")
    p.add_argument(
        "--suite",
        metavar="SUITE",
        help="report every cell of this suite (preset name or .toml), whichever run stored it",
    )
    args = p.parse_args(argv)

    def report() -> int:
        suite = load_suite(args.suite) if args.suite else None
        cells = suite_cells(suite) if suite is not None else None
        try:
            path = write_report(args.out, suite=suite, figures=not args.no_figures, cells=cells)
        except OSError as exc:  # a full disk, a read-only place: not the store's fault
            print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 1
        print(path)
        return 0

    return on_store(prog, args.out, report)


if __name__ == "__main__":
    sys.exit(main())
