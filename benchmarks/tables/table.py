"""One report table (:class:`Table`): the paper layout and its long form, as Markdown, CSV
and LaTeX; and writing every table into a folder."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.results import GroupResult, Results
from benchmarks.tables.format import iqm_ci, mean_std, num_text, pct_text, training_counts, win_text
from benchmarks.tabular import markdown_table
from rpcl.files import write_atomic


@dataclass
class Table:
    """One table: the paper layout (``header``/``rows`` of strings) and its long form."""

    name: str
    title: str
    header: list[str]
    rows: list[list[str]]
    groups: list[tuple[str, str, GroupResult]]  # (row label, column label, group)
    notes: list[str]
    extra_csv: list[dict[str, Any]] = field(default_factory=list)  # rows without a group
    details_title: str = "Details: median, IQM, win rate"

    def markdown(self) -> str:
        lines = [f"### {self.title}", ""]
        if not self.rows:
            lines.append("_No results for this table in this suite._")
            lines += ["", *[f"* {n}" for n in self.notes]]
            return "\n".join(lines) + "\n"
        lines.append(markdown_table(self.header, self.rows))
        notes = list(self.notes)
        if any(g.stale for _, _, g in self.groups):
            notes.append(
                "† produced by other code than the last run started with (an older result, "
                "or the package changed while the suite ran; see the notes)"
            )
        lines += ["", *[f"* {n}" for n in notes], ""]
        lines += [f"<details><summary>{self.details_title}</summary>", ""]
        long_header, long_rows = self.long_form()
        lines.append(markdown_table(long_header, long_rows))
        lines += ["", "</details>", ""]
        return "\n".join(lines)

    def long_form(self) -> tuple[list[str], list[list[str]]]:
        header = [
            "row",
            "task",
            "method [variant]",
            "seeds",
            "states",
            "mean ± std",
            "median",
            "IQM [95% CI]",
            "CI, seeds resampled too",
            "per-seed means",
            "win / tie / loss vs demo",
            "demo at cap",
            "max win",
        ]
        rows = []
        for row, _col, g in self.groups:
            s = g.stats
            rows.append(
                [
                    row,
                    g.robot,
                    f"{g.method} [{g.variant}]",
                    str(s["n_seeds"]),
                    str(s["n_states"]),
                    mean_std(g),
                    num_text(s["median"]),
                    iqm_ci(g),
                    f"[{num_text(s['iqm_seeds_low'])}, {num_text(s['iqm_seeds_high'])}]",
                    ", ".join(num_text(m) for m in s["seed_means"]),
                    win_text(g),
                    pct_text(s.get("demo_cap_share")),
                    pct_text(s.get("max_win")) if "max_win" in s else "–",
                ]
            )
        return header, rows

    def csv_rows(self) -> list[dict[str, Any]]:
        out = []
        for row, col, g in self.groups:
            s = g.stats
            out.append(
                {
                    "table": self.name,
                    "row": row,
                    "column": col,
                    "robot": g.robot,
                    "method": g.method,
                    "variant": g.variant,
                    "aliases": ";".join(g.aliases),
                    "seeds": ";".join(str(x) for x in g.seeds),
                    "n_seeds": s["n_seeds"],
                    "n_states": s["n_states"],
                    "mean": s["mean"],
                    "std": s["std"],
                    "median": s["median"],
                    "iqm": s["iqm"],
                    "iqm_ci_low": s["iqm_low"],
                    "iqm_ci_high": s["iqm_high"],
                    "iqm_ci_seeds_low": s["iqm_seeds_low"],
                    "iqm_ci_seeds_high": s["iqm_seeds_high"],
                    "seed_means": ";".join(f"{m:.6g}" for m in s["seed_means"]),
                    "seed_std": s["seed_std"],
                    "success_rate": s.get("success_rate"),
                    "win": s.get("win"),
                    "tie": s.get("tie"),
                    "loss": s.get("loss"),
                    "demo_cap_share": s.get("demo_cap_share"),
                    "max_win": s.get("max_win"),
                    "stale": g.stale,
                    **self._csv_extra(row, col, g),
                }
            )
        return out + list(self.extra_csv)

    def _csv_extra(self, row: str, col: str, g: GroupResult) -> dict[str, Any]:
        """Columns a table adds to its CSV rows (Table 3: demonstrations, env steps)."""
        if self.name != "table3" or not g.kind_is_train():
            return {}
        return training_counts(g)

    def latex(self) -> str:
        cols = "l" + "c" * (len(self.header) - 1)
        lines = [
            "% generated by benchmarks/report.py",
            "\\begin{table}[t]",
            "\\centering",
            f"\\caption{{{_tex(self.title)}}}",
            f"\\begin{{tabular}}{{{cols}}}",
            "\\toprule",
            " & ".join(_tex(h) for h in self.header) + " \\\\",
            "\\midrule",
        ]
        lines += [" & ".join(_tex(c) for c in r) + " \\\\" for r in self.rows]
        lines += ["\\bottomrule", "\\end{tabular}", "\\end{table}", ""]
        long_header, long_rows = self.long_form()
        lines += [
            "\\begin{table}[t]",
            "\\centering\\scriptsize",
            f"\\caption{{{_tex(self.title)}: details}}",
            f"\\begin{{tabular}}{{{'l' * len(long_header)}}}",
            "\\toprule",
            " & ".join(_tex(h) for h in long_header) + " \\\\",
            "\\midrule",
        ]
        lines += [" & ".join(_tex(c) for c in r) + " \\\\" for r in long_rows]
        lines += ["\\bottomrule", "\\end{tabular}", "\\end{table}", ""]
        return "\n".join(lines)


def _tex(text: str) -> str:
    repl = {
        "\\": "\\textbackslash{}",
        "&": "\\&",
        "%": "\\%",
        "_": "\\_",
        "#": "\\#",
        "$": "\\$",
        "{": "\\{",
        "}": "\\}",
    }
    out = "".join(repl.get(ch, ch) for ch in text)
    return (
        out.replace("±", "$\\pm$")
        .replace("Γ", "$\\Gamma$")
        .replace("ρ", "$\\rho$")
        .replace("–", "--")
        .replace("†", "$^\\dagger$")
    )


# -- writing --------------------------------------------------------------------------------
def write_tables(res: Results, tables: list[Table], folder: Path) -> dict[str, dict[str, Path]]:
    """Write each table as ``.md``, ``.csv`` and ``.tex`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths: dict[str, dict[str, Path]] = {}
    for t in tables:
        p = {ext: folder / f"{t.name}.{ext}" for ext in ("md", "csv", "tex")}
        write_atomic(p["md"], t.markdown())
        write_atomic(p["tex"], t.latex())
        rows = t.csv_rows()
        text = io.StringIO(newline="")
        fields = list(dict.fromkeys(k for r in rows for k in r)) or ["table", "row", "column"]
        w = csv.DictWriter(text, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
        write_atomic(p["csv"], text.getvalue())
        paths[t.name] = p
    return paths
