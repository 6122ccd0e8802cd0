"""The report's tables (see :mod:`benchmarks.report` for what each holds).

``format`` (cell texts and shared notes), ``table`` (:class:`Table`: Markdown through
``tabulate``, CSV, LaTeX), ``paper`` (Tables 1-3), ``ablation`` (the ablation and the
demonstrators), ``seeds`` (how many seeds succeed, per row and task), ``stability`` (final
vs best snapshot per seed), ``early_stop`` (final vs early-stopped on validation states, for
the cells run with ``early_stop = true``).
"""

from __future__ import annotations

from benchmarks.results import Results
from benchmarks.tables.ablation import table_ablation, table_demonstrators
from benchmarks.tables.early_stop import table_early_stop
from benchmarks.tables.paper import table1, table2, table3
from benchmarks.tables.seeds import table_seeds
from benchmarks.tables.stability import table_stability
from benchmarks.tables.table import Table, write_tables

__all__ = [
    "Table",
    "build_tables",
    "table1",
    "table2",
    "table3",
    "table_ablation",
    "table_demonstrators",
    "table_early_stop",
    "table_seeds",
    "table_stability",
    "write_tables",
]


def build_tables(res: Results) -> list[Table]:
    """All tables of the report, in the report's order (``early_stop`` only where some
    cell has an early-stopped result)."""
    return [
        table1(res),
        table2(res),
        table3(res),
        table_ablation(res),
        table_seeds(res),
        table_stability(res),
        *([table_early_stop(res)] if res.early_stop else []),
        table_demonstrators(res),
    ]
