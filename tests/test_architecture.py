"""The import directions of docs/architecture.md ("Which way imports go") hold.

Statically: every contract of ``.importlinter`` (what ``tox -e lint`` runs), function-level
imports included. At run time: importing every module of rpcl's library loads neither
``controllers`` nor ``benchmarks``, which also covers imports by name (``importlib``) that
no static analysis sees.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WIRING = (
    "rpcl.__main__",
    "rpcl.cli",
    "rpcl.robot_commands",
    "rpcl.train",
)  # the rpcl modules that may import them


def test_import_contracts_hold():
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        "sys.exit(lint_imports(config_filename='.importlinter', no_cache=True, no_logo=True))"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "0 broken" in run.stdout


def test_the_library_loads_no_controller_and_no_benchmark():
    code = f"""
import importlib, pkgutil, sys
import rpcl
for info in pkgutil.walk_packages(rpcl.__path__, "rpcl."):
    if info.name not in {WIRING!r}:
        importlib.import_module(info.name)
import rpcl.baselines as b
for method in b.BASELINES:
    b.baseline_class(method)
up = sorted(m for m in sys.modules if m.split(".")[0] in ("controllers", "benchmarks"))
sys.exit(", ".join(up) or None)
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
