"""``rpcl bench check``: expectations against a result store; degraded results fail."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.check import CheckError, check, format_outcomes, load_reference
from benchmarks.report import write_report
from tests.helpers import REPO_ROOT, fake_store, write_reference


def test_check_passes_on_good_results(tmp_path, run_cli):
    out = tmp_path / "results"
    fake_store(out, [np.full(10, 1000.0), np.full(10, 1000.0)])
    ok, outcomes = check(out, write_reference(tmp_path), reps=50)
    assert ok, format_outcomes(outcomes)
    rc, stdout, _ = run_cli("bench", "check", "--against", write_reference(tmp_path), "--out", out)
    assert rc == 0, stdout
    assert "all 4 expectations hold" in stdout


def test_check_fails_on_degraded_results(tmp_path, run_cli):
    out = tmp_path / "results"
    degraded = np.array([1000.0, 20, 30, 40, 50, 60, 70, 80, 90, 100])
    fake_store(out, [degraded, degraded])
    ok, outcomes = check(out, write_reference(tmp_path), reps=50)
    assert not ok
    status = {o.expectation.index: o.passed for o in outcomes}
    assert status == {1: False, 2: False, 3: False, 4: True}
    rc, stdout, stderr = run_cli(
        "bench", "check", "--against", write_reference(tmp_path), "--out", out
    )
    assert rc == 1
    assert "3 of 4 expectations FAILED" in stderr
    line = next(ln for ln in stdout.splitlines() if ln.startswith("FAIL") and "#1" in ln)
    assert "154" in line and ">= 790" in line  # measured mean, required (demonstrator mean)


def test_missing_results_and_bad_reference(tmp_path):
    out = tmp_path / "results"
    fake_store(out, [np.full(10, 1000.0)])
    ref = tmp_path / "r.toml"
    ref.write_text('[[expect]]\nrobot = "mountaincar"\nmethod = "rpcl"\nop = ">"\nvalue = 1\n')
    ok, outcomes = check(out, ref, reps=20)
    assert not ok and "no results" in outcomes[0].detail
    ref.write_text('[[expect]]\nrobot = "cartpole"\nmetric = "mean"\n')
    with pytest.raises(CheckError, match="exactly one of"):
        load_reference(ref)
    with pytest.raises(CheckError, match="no results store"):
        check(tmp_path / "empty", write_reference(tmp_path))


def test_a_ratio_bound_on_a_reference_not_above_zero_fails(tmp_path):
    """measured ≥ 0.7 · reference bounds the wrong side of a negative reference (the walker's
    scores): such an expectation fails with a reason instead of checking nothing sensible."""
    out = tmp_path / "results"
    fake_store(out, [np.full(10, 1000.0)])
    ref = tmp_path / "r.toml"
    ref.write_text(
        '[[expect]]\nrobot = "cartpole"\nmethod = "rpcl"\nmetric = "mean"\n'
        "reference = -0.46\nmin_ratio = 0.7\n"
    )
    ok, outcomes = check(out, ref, reps=20)
    assert not ok and "reference > 0" in outcomes[0].detail


def test_report_from_a_store(tmp_path):
    out = tmp_path / "results"
    fake_store(out, [np.full(10, 1000.0), np.full(10, 900.0)])
    path = write_report(out, figures=False, reps=50)
    text = path.read_text()
    assert "Table 1" in text and "950 ± 50" in text
    assert "measured against `lqr-paper`" in text
    assert "40.0 %" in text  # the demonstrator is capped on 4 of 10 states: max win 60 %
    for name in ("table1", "table2", "table3", "ablation"):
        for ext in ("md", "csv", "tex"):
            assert (out / "tables" / f"{name}.{ext}").exists()
    assert "\\pm" in (out / "tables" / "table1.tex").read_text()


def test_shipped_reference_parses():
    path = REPO_ROOT / "benchmarks" / "reference" / "quick.toml"
    meta, expectations = load_reference(path)
    assert meta["results"] == "results/quick"
    assert len(expectations) >= 10
    assert {e.robot for e in expectations} >= {"cartpole", "mountaincar"}


def test_an_expectation_can_read_the_early_stopped_policies(tmp_path):
    from benchmarks.store import EARLY_STOP, Evaluation, ResultStore

    out = tmp_path / "results"
    fake_store(out, [np.full(10, 100.0)])
    with ResultStore(out) as store:  # the same cell again, with an early-stopped result

        def ev(which, score):
            scores = np.full(10, score)
            return Evaluation(which, "states-hash", scores, scores.astype(int), scores >= 1000, {})

        final, early = ev("final", 100.0), ev(EARLY_STOP, 1000.0)
        store.write_cell(
            key=("cartpole", "rpcl", "default", 0, "h"),
            cell_id="rpcl0",
            kind="train",
            status="done",
            cell={"demonstrator": "lqr-paper", "config": {"gammas": [0.9, 0.995]}},
            evaluations=[final, early],
        )
    ref = tmp_path / "r.toml"
    block = '[[expect]]\nrobot = "cartpole"\nmethod = "rpcl"\nmetric = "mean"\nop = ">="\n'
    ref.write_text(block + 'value = 900\npolicy = "early-stop"\n' + block + "value = 900\n")
    ok, outcomes = check(out, ref, reps=20)
    assert not ok and [o.passed for o in outcomes] == [True, False]
    assert outcomes[0].measured == 1000.0 and outcomes[1].measured == 100.0
    assert "(early-stop)" in outcomes[0].expectation.describe()
    ref.write_text(block + 'value = 1\npolicy = "best"\n')
    with pytest.raises(CheckError, match="policy 'best'"):
        load_reference(ref)
    ref.write_text(block.replace('"mean"', '"failed"') + 'value = 0\npolicy = "early-stop"\n')
    with pytest.raises(CheckError, match="takes no policy"):
        load_reference(ref)
