"""No import cycle among the modules of ``benchmarks/`` (function-level imports included).

The same rule as ``.importlinter``'s ``no-cycles-benchmarks`` contract (``tox -e lint``),
checked here with ``grimp`` (import-linter's graph) directly, so that a plain ``pytest``
fails on a cycle too; the second test shows that the check finds one.
"""

from __future__ import annotations

import sys
from pathlib import Path

import grimp
import pytest


def _cycle(edges: dict[str, list[str]]) -> list[str] | None:
    """A cycle of the directed graph ``edges`` (node: the nodes it points to), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    for start in edges:
        if start in state:
            continue
        path, todo = [start], [iter(edges[start])]
        state[start] = 1
        while todo:
            nxt = next(todo[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                todo.pop()
            elif state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                todo.append(iter(edges[nxt]))
    return None


def sibling_cycle(package: str) -> list[str] | None:
    """A cycle of imports between sibling modules of ``package`` or of any package inside
    it (a sub-package counts as one module with everything inside it), or None.

    Parameters
    ----------
    package
        An importable top-level package.

    Returns
    -------
    list of str or None
        The modules of the cycle, its first module repeated at the end.
    """
    graph = grimp.build_graph(package, cache_dir=None)
    for parent in sorted(m for m in graph.modules if graph.find_children(m)):
        children = sorted(graph.find_children(parent))
        edges = {
            a: [
                b
                for b in children
                if a != b and graph.direct_import_exists(importer=a, imported=b, as_packages=True)
            ]
            for a in children
        }
        if found := _cycle(edges):
            return found
    return None


def test_benchmarks_has_no_import_cycle():
    assert sibling_cycle("benchmarks") is None


def test_a_cycle_is_found(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A package whose ``a`` imports ``b`` at the top and ``b`` imports ``a`` inside a
    function (the kind of circle a function-level import hides)."""
    pkg = tmp_path / "circle_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from circle_pkg import b\n")
    (pkg / "b.py").write_text("def f():\n    from circle_pkg import a\n\n    return a\n")
    (pkg / "c.py").write_text("from circle_pkg import a\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert sibling_cycle("circle_pkg") == ["circle_pkg.a", "circle_pkg.b", "circle_pkg.a"]
    finally:
        sys.modules.pop("circle_pkg", None)
