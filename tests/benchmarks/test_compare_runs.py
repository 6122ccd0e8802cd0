"""benchmarks.compare_runs: paired differences of `rpcl eval --json` records."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks.compare_runs import main as compare_main


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Cart-pole's two LQR demonstrators on the first 8 evaluation states, and `lqr` on 4."""
    from rpcl.cli import main

    d = tmp_path_factory.mktemp("records")
    for name, policy, n in (("lqr", "lqr", 8), ("paper", "lqr-paper", 8), ("lqr4", "lqr", 4)):
        rc = main(
            ["eval", "cartpole", "--policy", policy, "--episodes", str(n), "--json", f"{d}/{name}"]
        )
        assert rc == 0
    return {name: d / name for name in ("lqr", "paper", "lqr4")}


def _row(out: str, name: str) -> list[str]:
    line = next(ln for ln in out.splitlines() if ln.startswith(f"| {name} "))
    return [c.strip() for c in line.strip("|").split("|")]


def test_the_first_minus_each_other_paired_by_state(records, capsys) -> None:
    assert compare_main([f"lqr={records['lqr']}", f"paper={records['paper']}"]) == 0
    out = capsys.readouterr().out
    a = np.array(json.loads(records["lqr"].read_text())["scores"])
    b = np.array(json.loads(records["paper"].read_text())["scores"])
    assert not np.array_equal(a, b)  # the two controllers differ on these states
    row = _row(out, "paper")
    mean, ci = row[4].split(" [")
    assert float(mean) == pytest.approx((a - b).mean(), rel=1e-3)
    low, high = (float(x) for x in ci.rstrip("]").split(", "))
    assert low <= (a - b).mean() <= high
    shares = [float(x) for x in row[5].rstrip(" %").split(" / ")]
    assert shares == pytest.approx(
        [100 * np.mean(a > b), 100 * np.mean(a == b), 100 * np.mean(a < b)], abs=0.06
    )
    assert _row(out, "lqr")[2].startswith(f"{a.mean():.4g} ± ")


def test_a_record_against_itself_ties_everywhere(records, capsys) -> None:
    assert compare_main([f"a={records['lqr']}", f"b={records['lqr']}"]) == 0
    row = _row(capsys.readouterr().out, "b")
    assert row[4].startswith("+0 [+0, +0]")
    assert row[5] == "0.0 / 100.0 / 0.0 %"


@pytest.mark.parametrize(
    ("entries", "message"),
    [
        (lambda r: [f"lqr={r['lqr']}", f"short={r['lqr4']}"], "other initial states than lqr"),
        (lambda r: [f"lqr={r['lqr']}", str(r["paper"])], "expected NAME=FILE"),
        (lambda r: [f"lqr={r['lqr']}", "x=/nonexistent.json"], "/nonexistent.json: not a readable"),
        (lambda r: [f"lqr={r['lqr']},{r['lqr4']}", f"p={r['paper']}"], "other initial states"),
    ],
)
def test_bad_input_exits_2_naming_it(records, capsys, entries, message) -> None:
    assert compare_main(entries(records)) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_versions_of_a_task_pair_with_it_and_other_robots_do_not(records, tmp_path, capsys):
    """A reward version or the termination-free suffix is scored as the task is; another
    action variant or robot is not the same comparison."""
    record = json.loads(records["lqr"].read_text())
    for robot in ("cartpole-absorbing", "cartpole-continuous", "mountaincar"):
        (tmp_path / robot).write_text(json.dumps(dict(record, robot=robot)))
    assert compare_main([f"lqr={records['lqr']}", f"held={tmp_path}/cartpole-absorbing"]) == 0
    assert _row(capsys.readouterr().out, "held")[5] == "0.0 / 100.0 / 0.0 %"
    for robot in ("cartpole-continuous", "mountaincar"):
        assert compare_main([f"lqr={records['lqr']}", f"x={tmp_path}/{robot}"]) == 2
        assert "another robot or other initial states" in capsys.readouterr().err


def test_walker_records_count_the_episodes_that_walked(tmp_path, capsys) -> None:
    """`gait` walks from the first two evaluation states; standing still walks from neither."""
    from rpcl.cli import main

    assert (
        main(["eval", "walker", "--policy", "gait", "--episodes", "2", "--json", f"{tmp_path}/g"])
        == 0
    )
    record = json.loads((tmp_path / "g").read_text())
    still = dict(
        record, scores=[0.0, 0.0], final_states=[[0.0] * len(s) for s in record["final_states"]]
    )
    (tmp_path / "still").write_text(json.dumps(still))
    assert compare_main([f"gait={tmp_path}/g", f"still={tmp_path}/still"]) == 0
    out = capsys.readouterr().out
    assert "walked ≥ 5 m" in out
    assert _row(out, "gait")[4] == "100.0 %"
    assert _row(out, "still")[4] == "0.0 %"


def test_a_measured_run_keeps_its_evaluation_record_for_comparison(tmp_path, capsys) -> None:
    """benchmarks.measure_policy_learners writes `rpcl eval --json`'s record of its greedy
    final policy on the 1000 evaluation states; compare_runs pairs it with a demonstrator's."""
    from benchmarks.measure_policy_learners import EVALUATION_RECORD
    from benchmarks.measure_policy_learners import main as measure_main
    from rpcl.cli import main

    run = tmp_path / "run"
    argv = ["cartpole", "ac-env", "ac", "0", "--episodes", "2", "--out", str(run)]
    assert measure_main([*argv, "--versus", "lqr"]) == 0
    row = json.loads(capsys.readouterr().out)
    paired = row["paired"]
    record = json.loads((run / EVALUATION_RECORD).read_text())
    assert record["n_episodes"] == 1000 and record["policy"] == str(run / "checkpoint.pt")
    assert row["evaluation"]["score_mean"] == pytest.approx(np.mean(record["scores"]))
    assert main(["eval", "cartpole", "--policy", "lqr", "--json", f"{tmp_path}/lqr"]) == 0
    assert compare_main([f"lqr={tmp_path}/lqr", f"run={run / EVALUATION_RECORD}"]) == 0
    row = _row(capsys.readouterr().out, "run")
    assert row[1] == "1 × 1000" and float(row[4].split(" [")[0]) > 0  # LQR balances longer
    lqr_loses = float(row[5].rstrip(" %").split(" / ")[2])  # where the run scores more
    assert paired["versus"] == "lqr" and 100 * paired["win"] == pytest.approx(lqr_loses, abs=0.06)
