"""Helpers shared by the test modules: ``from tests.helpers import ...``.

``tests`` and its folders are packages (``__init__.py``), so pytest (import mode
"prepend") puts the repository root on ``sys.path`` and imports ``tests.rpcl.test_learner``
and this module by their full names, with ``python -m pytest`` and the ``pytest`` script
alike. Fixtures stay in ``tests/conftest.py``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from benchmarks.store import Evaluation, ResultStore
from robots import ActionSpec, Simulator, StepResult, Task
from rpcl.config import default_config

REPO_ROOT = Path(__file__).resolve().parents[1]
PLUGIN_ROBOT = REPO_ROOT / "tests" / "plugin_robot"  # a robot distribution of its own


# -- MJCF edits ---------------------------------------------------------------------------


def strip_block(xml: str, tag: str) -> str:
    """Remove the ``<tag> ... </tag>`` block from an MJCF text."""
    out, n = re.subn(rf"<{tag}>.*?</{tag}>", "", xml, flags=re.S)
    assert n == 1, f"no <{tag}> block"
    return out


# -- a 1-D point task and its demonstrator (the learner's tests) -------------------------


class PointSim(Simulator):
    def __init__(self, batch_size: int) -> None:
        self.batch_size = batch_size
        self.state = np.zeros((batch_size, 1))

    def get_state(self) -> np.ndarray:
        return self.state.copy()

    def set_state(self, state: np.ndarray, rows: np.ndarray | None = None) -> None:
        if rows is None:
            self.state[:] = state
        else:
            self.state[rows] = state[rows]


class PointTask(Task):
    """A 1-D walk of at most 5 steps: push left/right by 0.1, fail beyond |x| > 0.25."""

    name = "point"
    env_name = "Point"
    observation_names = ("x",)
    state_names = ("x",)
    actions = {"discrete": ActionSpec("discrete", n=2)}  # noqa: RUF012
    time_limit = 5
    control_period = 1.0
    survival = True

    def sample_initial_states(self, rng, n):
        return rng.uniform(-0.05, 0.05, size=(n, 1))

    def make_simulator(self, batch_size):
        return PointSim(batch_size)

    def observe(self, state):
        return state.copy()

    def step(self, sim, action):
        sim.state[:, 0] += np.where(action == 1, 0.1, -0.1)
        failed = np.abs(sim.state[:, 0]) > 0.25
        ones = np.ones(sim.batch_size)
        return StepResult(reward=ones, score=ones, failed=failed, reached=np.zeros_like(failed))


class Alternate:
    """Demonstrator that stays near 0: push towards the origin."""

    def reset(self, observation, state):
        pass

    def act(self, observation, state):
        return (observation[:, 0] < 0).astype(np.int64)


def small_config(**kw):
    base = {"policy_hidden": (8,), "reward_hidden": (8,), "critic_hidden": (8,)}
    return default_config("point", **{**base, **kw})


# -- a result store and a reference as `rpcl bench` leaves them (the check's tests) --------

REFERENCE = """
[meta]
description = "test"

[[expect]]
robot = "cartpole"
method = "rpcl"
metric = "mean"
op = "no-worse"
value_of = "demonstrator:lqr-paper"

[[expect]]
robot = "cartpole"
method = "rpcl"
metric = "iqm"
reference = 1000.0
min_ratio = 0.95

[[expect]]
robot = "cartpole"
method = "rpcl"
metric = "win"
op = ">="
value = 0.3

[[expect]]
robot = "*"
metric = "failed"
op = "=="
value = 0
"""


def _ev(scores: np.ndarray) -> Evaluation:
    return Evaluation(
        which="final",
        initial_states="states-hash",
        scores=scores,
        lengths=scores.astype(int),
        success=scores >= 1000,
        summary={"higher_is_better": True},
    )


def fake_store(out: Path, rpcl_scores: list[np.ndarray]) -> None:
    """A store as a suite would leave it: a demonstrator and two RPCL seeds, 10 states."""
    demo = np.array([1000.0, 1000, 500, 600, 700, 1000, 800, 900, 1000, 400])
    with ResultStore(out) as store:
        store.write_cell(
            key=("cartpole", "demonstrator:lqr-paper", "default", 0, "h"),
            cell_id="demo",
            kind="demonstrator",
            status="done",
            cell={"demonstrator": "lqr-paper"},
            evaluations=[_ev(demo)],
        )
        for seed, scores in enumerate(rpcl_scores):
            store.write_cell(
                key=("cartpole", "rpcl", "default", seed, "h"),
                cell_id=f"rpcl{seed}",
                kind="train",
                status="done",
                cell={"demonstrator": "lqr-paper", "config": {"gammas": [0.9, 0.995]}},
                evaluations=[_ev(scores)],
            )


def write_reference(tmp_path: Path) -> Path:
    path = tmp_path / "reference.toml"
    path.write_text(REFERENCE)
    return path


def tiny_suite(
    *,
    name: str = "tiny",
    eval_states: int = 3,
    methods: tuple[str, ...] = (),
    demonstrator: str = "lqr",
    episodes: int | None = None,
    checkpoint_every_s: float | None = None,
    evaluate_demonstrators: bool = True,
) -> str:
    """The TOML of a one-robot cart-pole suite with one seed, small enough for a test.

    ``methods`` are the learner cells (none: the demonstrator's cell alone), each trained
    for ``episodes``; ``evaluate_demonstrators=False`` leaves the demonstrator's own cell
    out (``demonstrators = []``).
    """
    lines = [f'name = "{name}"', "seeds = [0]", f"eval_states = {eval_states}"]
    if checkpoint_every_s is not None:
        lines.append(f"checkpoint_every_s = {checkpoint_every_s}")
    if methods:
        lines += ["", "[[group]]", "methods = [" + ", ".join(f'"{m}"' for m in methods) + "]"]
    lines += ["", "[[robot]]", 'task = "cartpole"', f'demonstrator = "{demonstrator}"']
    if not methods:
        lines.append("methods = []")
    if not evaluate_demonstrators:
        lines.append("demonstrators = []")
    if episodes is not None:
        lines.append(f"episodes = {episodes}")
    return "\n".join(lines) + "\n"
