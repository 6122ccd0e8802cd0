"""Rendered filmstrips of an RPCL run beside its demonstrator (the report's robot figures)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rpcl import rendering

NO_GL = rendering.rendering_problem()


@pytest.mark.skipif(NO_GL is not None, reason=f"no GL backend here: {NO_GL}")
def test_rpcl_beside_its_demonstrator(tmp_path: Path, run_cli) -> None:
    from benchmarks.robot_figures import rpcl_filmstrips

    run = tmp_path / "run"
    rc, _, err = run_cli(
        "train", "cartpole", "--demonstrator", "lqr-paper", "--episodes", "2", "--out", run
    )
    assert rc == 0, err
    written = rpcl_filmstrips({"cartpole": run}, tmp_path / "figs", frames=3)
    [png] = [p for p in written["cartpole_filmstrip_rendered"] if p.suffix == ".png"]
    assert png.stat().st_size > 10_000  # a picture: 2 rows (lqr-paper, rpcl) x 3 frames
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.shape[0] > 100 and image.std() > 0.01
