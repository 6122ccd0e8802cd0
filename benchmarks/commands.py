"""What the ``python -m benchmarks.<tool> DIR`` commands share (``report``, ``select``,
``reference``): the argument parser with its results folder, and the one-line refusal of a
folder without a store or with a damaged one (exit 2)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from benchmarks.store import STORE_NAME
from robots import RobotError


def results_parser(
    prog: str, description: str | None, dest: str = "out", help: str | None = None
) -> argparse.ArgumentParser:
    """An argument parser whose first argument is a suite's output folder ``DIR``.

    Parameters
    ----------
    prog
        The command, e.g. ``"python -m benchmarks.select"``.
    description
        The help text (the module's docstring, kept as written).
    dest
        The attribute the folder is parsed into.
    help
        The folder's help (default: a suite's output folder that holds the store).
    """
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        dest, metavar="DIR", help=help or f"a suite's output folder (holds {STORE_NAME})"
    )
    return parser


def on_store(prog: str, results_dir: str | Path, work: Callable[[], int]) -> int:
    """Run ``work`` on the store in ``results_dir``; refuse with one line and exit 2 when
    there is no store there, or when opening or reading it raises a :class:`RobotError`
    (a damaged or foreign store)."""
    if not (Path(results_dir) / STORE_NAME).exists():
        print(f"{prog}: no results store in {results_dir}", file=sys.stderr)
        return 2
    try:
        return work()
    except RobotError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
