"""``rpcl bench``'s live view: no number for the time left while no cell has finished."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from benchmarks.progress import Progress
from rpcl.progress import NO_ESTIMATE


def _job(i: int, run_dir: Path) -> SimpleNamespace:
    cell = SimpleNamespace(kind="train", episodes=100, robot="cartpole", label=f"cell {i}")
    return SimpleNamespace(cell=cell, key=(f"k{i}",), run_dir=run_dir / str(i), suspect=False)


def test_the_estimate_waits_for_a_finished_cell(tmp_path: Path) -> None:
    jobs = [_job(i, tmp_path) for i in range(3)]
    progress = Progress(jobs, workers=1, every_s=1e9, hints={"cartpole": 0.5})
    progress.started(jobs[0])
    # The running cell has episodes to extrapolate from, and the suite a hint: still
    # nothing finished, so no number.
    jobs[0].run_dir.mkdir()
    (jobs[0].run_dir / "curve.csv").write_text("episode\n" + "x\n" * 20)
    assert progress.remaining_s() is None
    assert f"remaining {NO_ESTIMATE} (no cell finished)" in progress.summary_line()
    progress.finished(jobs[0], {"status": "done"})
    assert progress.remaining_s() is not None
    assert "remaining ~" in progress.summary_line()
