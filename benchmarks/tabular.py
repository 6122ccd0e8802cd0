"""Every table of ``benchmarks/`` rendered by one library (``tabulate``).

Cells arrive as finished strings: number parsing is off, so ``tabulate`` never re-formats
a score or aligns it as a number, and the text of every cell is exactly what its table
built. Markdown is GitHub's pipe table; a ``|`` inside a cell is escaped so it cannot split
the cell.
"""

from __future__ import annotations

from collections.abc import Sequence

from tabulate import tabulate


def _escaped(cells: Sequence[object]) -> list[str]:
    return [str(c).replace("|", "\\|") for c in cells]


def markdown_table(header: Sequence[object], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table (no trailing newline).

    Parameters
    ----------
    header
        The column titles.
    rows
        The body, one sequence of cells per row (as many as ``header``).

    Returns
    -------
    str
        ``| a | b |`` lines: the header, the ``|---|`` rule, the rows; columns padded to
        their widest cell.
    """
    return tabulate(
        [_escaped(r) for r in rows],
        headers=_escaped(header),
        tablefmt="github",
        disable_numparse=True,
    )


def text_table(header: Sequence[object], rows: Sequence[Sequence[object]]) -> str:
    """A plain-text table for a terminal: columns two spaces apart, a rule of dashes under
    the header (``tabulate``'s ``simple`` format, every column left-aligned)."""
    return tabulate(
        [[str(c) for c in r] for r in rows],
        headers=[str(h) for h in header],
        tablefmt="simple",
        disable_numparse=True,
    )
