"""Write a reference file of expectations (``benchmarks/check.py``) from a measured run.

``python -m benchmarks.reference DIR --out benchmarks/reference/quick.toml [--note TEXT]``
reads the store of a finished suite run and writes one expectation per measured fact, by
these rules (stated again in the file it writes):

* No cell crashed, none is missing; the diverged trainings are counted as measured.
* Each learning group keeps its number of seeds; its mean score must stay within
  ``min_ratio`` of the measured one (0.7 with two or more seeds, 0.5 with one;
  direction-aware). A group whose mean is at the task's worst score (within 2 % of the
  distance from the worst to the reference demonstrator: nothing learned) gets no score
  expectation, since there is nothing to regress from; nor does a group whose mean is
  ≤ 0, where a ratio would bound the wrong side.
* Demonstrators are deterministic: their mean is held to 1 % (and their share of states
  already at the task's best score, where the task has one).
* RPCL (any variant) where it strictly beats the demonstrator on part of the states: its
  win rate must stay at least half the measured one.
* Where a learned reward was shaped on every seed (``rpcl.diagnostics``), the verdict's
  ``degenerate`` count must stay 0 — recorded as a comment, since ``bench check`` reads
  scores, not diagnostics.
"""

from __future__ import annotations

import sys
from pathlib import Path

from benchmarks.commands import on_store, results_parser
from benchmarks.results import collect
from benchmarks.suite import DEMONSTRATOR_PREFIX
from benchmarks.verdict import reward_text
from rpcl.files import write_atomic


def _expect(**fields: object) -> str:
    lines = ["[[expect]]"]
    for key, value in fields.items():
        text = f'"{value}"' if isinstance(value, str) else repr(value)
        lines.append(f"{key} = {text}")
    return "\n".join(lines) + "\n"


def build_reference(out: str | Path, note: str = "") -> str:
    """The reference file's text for the run stored in ``out``."""
    res = collect(out)
    name = res.suite.name if res.suite else "?"
    diverged = [r for r in res.failed if r.divergence]
    summary, blocks = [], []
    blocks.append(
        _expect(
            robot="*",
            metric="crashed",
            op="==",
            value=0,
            note="no cell failed for another reason than a diverged training",
        )
    )
    blocks.append(
        _expect(
            robot="*", metric="missing", op="==", value=0, note="every cell of the suite is stored"
        )
    )
    listed = ", ".join(f"{r.robot} {r.method} [{r.variant}] s{r.seed}" for r in diverged)
    blocks.append(
        _expect(
            robot="*",
            metric="diverged",
            op="==",
            value=len(diverged),
            note=f"diverged trainings: {listed or 'none'}",
        )
    )
    for (robot, method, variant), g in sorted(res.groups.items()):
        info, s = res.tasks[robot], g.stats
        key = {"robot": robot, "method": method, "variant": variant}
        seeds = ", ".join(f"{m:.4g}" for m in s["seed_means"])
        win = f", win {100 * s['win']:.1f} %" if "win" in s else ""
        summary.append(
            f"#   {robot:<32} {method + ' [' + variant + ']':<34} "
            f"{s['mean']:.4g} ± {s['std']:.3g}  [{seeds}]{win}; "
            f"reward {reward_text(g.records)}"
        )
        if not g.kind_is_train():
            tol = round(max(0.01 * abs(s["mean"]), 1e-6), 6)
            blocks.append(
                _expect(
                    **key,
                    metric="mean",
                    op="==",
                    value=round(s["mean"], 6),
                    tolerance=tol,
                    note="deterministic demonstrator",
                )
            )
            continue
        blocks.append(
            _expect(
                **key, metric="n_seeds", op="==", value=len(g.records), note="seeds of this cell"
            )
        )
        demo = res.group(robot, DEMONSTRATOR_PREFIX + (info.demonstrator or ""))
        worst = info.worst
        if worst is not None and demo is not None:
            scale = abs(demo.stats["mean"] - worst)
            if abs(s["mean"] - worst) <= 0.02 * scale:
                summary[-1] += "  (at the worst score: no score expectation)"
                continue
        if s["mean"] <= 0:  # a ratio of a score ≤ 0 bounds the wrong side (the walker's)
            summary[-1] += "  (score <= 0: a ratio bound is undefined; no score expectation)"
            continue
        ratio = 0.7 if len(g.records) >= 2 else 0.5
        blocks.append(
            _expect(
                **key,
                metric="mean",
                reference=round(s["mean"], 6),
                min_ratio=ratio,
                note=f"measured {s['mean']:.4g} ({seeds})",
            )
        )
        if method == "rpcl" and s.get("win", 0.0) > 0:
            blocks.append(
                _expect(
                    **key,
                    metric="win",
                    op=">=",
                    value=round(s["win"] / 2, 4),
                    note=f"RPCL beats the demonstrator on part of the states "
                    f"(measured {100 * s['win']:.1f} %)",
                )
            )
    sessions = res.sessions
    wall = sum((x["finished_at"] or x["started_at"]) - x["started_at"] for x in sessions)
    header = [
        "# Expectations for `rpcl bench check`, built from a real run by",
        f"# `python -m benchmarks.reference {out}` (rules: benchmarks/reference.py).",
        "#",
        f"# Suite `{name}`: {len(sessions)} session(s), wall time {wall / 60:.1f} min; "
        f"{sum(len(g.records) for g in res.groups.values())} cells done, "
        f"{len(res.failed)} failed ({len(diverged)} diverged).",
        *([f"# {line}" for line in note.splitlines()] if note else []),
        "#",
        "# Measured (mean ± std over seeds x states, per-seed means, win vs demonstrator):",
        *summary,
        "",
        "[meta]",
        f'results = "results/{name}"',
        f'preset = "{name}"',
        f'description = "{name} preset: see the comments for the measured numbers"',
        "",
    ]
    return "\n".join(header) + "\n" + "\n".join(blocks)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.reference DIR --out FILE``: expectations from a measured run."""
    prog = "python -m benchmarks.reference"
    p = results_parser(prog, __doc__, dest="results", help="a finished suite's output folder")
    p.add_argument("--out", required=True, metavar="FILE", help="the reference file to write")
    p.add_argument("--note", default="", help="a line for the header (machine, load, commit)")
    args = p.parse_args(argv)

    def write() -> int:
        text = build_reference(args.results, args.note)
        try:
            write_atomic(Path(args.out), text)
        except OSError as exc:  # a full disk, a read-only place: one line, no .tmp left
            print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 1
        print(f"wrote {args.out}")
        return 0

    return on_store(prog, args.results, write)


if __name__ == "__main__":
    sys.exit(main())
