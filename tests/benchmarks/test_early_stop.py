"""Early stopping on validation states: the rule, a real run, and bad input."""

from __future__ import annotations

import json

import pytest

import benchmarks.early_stop as early_stop
from benchmarks.early_stop import best_on_validation, candidates, main
from robots import RobotError, load_task
from rpcl.train import train_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "cartpole-ac"
    train_run("cartpole", method="ac-env", seed=0, episodes=6, out=out, snapshots=3, progress=False)
    return out


def test_candidates_are_the_snapshots_then_the_final_checkpoint(run_dir):
    found = candidates(run_dir)
    episodes = [ep for ep, _ in found]
    assert episodes[-1] is None and episodes[:-1] == sorted(episodes[:-1])
    assert len(found) >= 2


def test_rule_success_first_then_score_in_the_task_direction(run_dir, monkeypatch):
    task = load_task("cartpole")  # higher is better
    n = len(candidates(run_dir))
    # validation results in candidate order: the second has the best success, the third
    # the best score; success decides
    fake = iter(
        [
            {"n": 5, "score_mean": 50.0, "success_rate": 0.2},
            {"n": 5, "score_mean": 40.0, "success_rate": 0.8},
            {"n": 5, "score_mean": 90.0, "success_rate": 0.6},
        ]
        + [{"n": 5, "score_mean": 10.0, "success_rate": 0.0}] * n
    )
    monkeypatch.setattr(early_stop, "validation_score", lambda task, policy: next(fake))
    result = best_on_validation(task, run_dir, eval_states=5)
    assert result["chosen"]["path"] == result["validation"][1]["path"]
    assert result["evaluation"]["n"] == 5


def test_real_run_chooses_on_validation_and_writes_json(run_dir, tmp_path, capsys):
    out = tmp_path / "es.json"
    assert main(["cartpole", str(run_dir), "--json", str(out)]) == 0
    (record,) = json.loads(out.read_text())
    best = max(
        record["validation"], key=lambda c: (c["success_rate"], c["score_mean"], -c["order"])
    )
    assert record["chosen"]["path"] == best["path"]
    assert 0 <= record["evaluation"]["success_rate"] <= 1
    assert "chosen" in capsys.readouterr().out


def test_not_a_run_directory_is_refused(tmp_path, capsys):
    assert main(["cartpole", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    with pytest.raises(RobotError):
        candidates(tmp_path)
    assert main(["no-such-robot", str(tmp_path)]) == 2
