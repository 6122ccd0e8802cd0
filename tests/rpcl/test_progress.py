"""Progress of long work (rpcl/progress.py): shown after a few seconds, an estimate only once
there is something to go on, and the evaluation's per-step hook."""

from __future__ import annotations

import io

import numpy as np
import pytest

from robots import load_task
from rpcl.evaluation import evaluate
from rpcl.progress import NO_ESTIMATE, Progress, format_duration, remaining_s


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_short_work_shows_nothing_and_long_work_shows_lines() -> None:
    clock, out = Clock(), io.StringIO()
    with Progress("eval x", 100, after_s=3.0, every_s=10.0, stream=out, clock=clock) as p:
        clock.now = 1.0
        p.update(50)
    assert out.getvalue() == ""  # done within a few seconds: silent

    clock, out = Clock(), io.StringIO()
    with Progress("eval x", 100, after_s=3.0, every_s=10.0, stream=out, clock=clock) as p:
        clock.now = 4.0
        p.update(1)  # the first step carries the setup: nothing to go on yet
        clock.now = 6.0
        p.update(10)  # within every_s of the last line: no new line
        clock.now = 14.0
        p.update(21, note="3/8 episodes ended")  # 20 steps in 10 s since the first
    lines = out.getvalue().splitlines()
    assert lines[0] == f"eval x: 1/100 steps; elapsed 0:04, remaining {NO_ESTIMATE}"
    assert lines[1] == "eval x: 21/100 steps; 3/8 episodes ended; elapsed 0:14, remaining ~0:39"
    assert len(lines) == 3 and lines[2].startswith("eval x: 21/100 steps")  # the closing line


def test_the_estimate_needs_work_done() -> None:
    assert remaining_s(10.0, 0, 100) is None
    assert remaining_s(10.0, 25, 100) == pytest.approx(30.0)
    assert format_duration(None) == "?" and format_duration(3725) == "1:02:05"


def test_evaluation_reports_every_step() -> None:
    task = load_task("cartpole")

    class Push:
        def reset(self, observation, state) -> None: ...

        def act(self, observation, state):
            return np.ones(len(state), dtype=np.int64)  # always right: every episode fails

    calls: list[tuple[int, int]] = []
    result = evaluate(task, Push(), 4, on_step=lambda steps, ended: calls.append((steps, ended)))
    assert [s for s, _ in calls] == list(range(1, len(calls) + 1))
    assert len(calls) == int(result.lengths.max()) and calls[-1][1] == 4
    assert [e for _, e in calls] == sorted(e for _, e in calls)


def test_rpcl_eval_shows_progress_and_a_wall_time_covering_the_videos(
    run_cli, tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import re

    import rpcl.progress

    monkeypatch.setattr(rpcl.progress, "SHOW_AFTER_S", 0.0)  # as if every step took long
    monkeypatch.setattr(rpcl.progress, "LINE_EVERY_S", 0.0)
    monkeypatch.delenv("DISPLAY", raising=False)
    rc, out, err = run_cli(
        "eval", "mountaincar", "--policy", "energy", "--episodes", "2", "--video", tmp_path
    )
    assert rc == 0, err
    assert re.search(r"eval energy on mountaincar: \d+/1000 steps; 2/2 episodes ended", err)
    assert re.search(r"video mountaincar: \d+/\d+ frames; episode 2/2", err)
    total, evaluation, video = map(
        float,
        re.search(
            r"wall time +([\d.]+) s +\(evaluation ([\d.]+) s, videos ([\d.]+) s", out
        ).groups(),
    )
    assert video > 0 and total >= evaluation + video
