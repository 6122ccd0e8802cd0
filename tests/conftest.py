"""Shared fixtures: built tasks, the CLI runner, and MJCF variants of the cart-pole."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # two shared cores: no BLAS thread pools

import pytest
from hypothesis import HealthCheck, settings

from robots import Task, load_task
from robots.cartpole.task import CartPole

# Property-based tests (hypothesis) are deterministic: the same examples on every run and
# machine, no example database left behind, and no per-example deadline on shared cores.
settings.register_profile(
    "rpcl",
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
settings.load_profile("rpcl")

CARTPOLE_XML = CartPole.model_path


@pytest.fixture(scope="session")
def cartpole() -> Task:
    return load_task("cartpole")


@pytest.fixture(scope="session")
def cartpole_continuous() -> Task:
    return load_task("cartpole-continuous")


@pytest.fixture(scope="session")
def mountaincar() -> Task:
    return load_task("mountaincar")


@pytest.fixture(scope="session")
def mountaincar_continuous() -> Task:
    return load_task("mountaincar-continuous")


@pytest.fixture
def run_cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str, str]]:
    """``run_cli("eval", "cartpole", ...)`` -> ``(exit code, stdout, stderr)`` via ``main()``."""
    from rpcl.cli import main

    def run(*argv: str) -> tuple[int, str, str]:
        capsys.readouterr()
        rc = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return rc, out, err

    return run


@pytest.fixture
def cartpole_mjcf(tmp_path: Path) -> Callable[[Callable[[str], str]], Path]:
    """Write an edited copy of the cart-pole MJCF: ``cartpole_mjcf(lambda xml: ...)``."""

    def write(edit: Callable[[str], str], name: str = "model.xml") -> Path:
        path = tmp_path / name
        path.write_text(edit(CARTPOLE_XML.read_text()))
        return path

    return write
