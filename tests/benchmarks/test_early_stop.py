"""Early stopping on validation states: the rule, a real run, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

import benchmarks.cell as cell
import benchmarks.early_stop as early_stop
import benchmarks.scoring as scoring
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


# -- the choice never reads the evaluation states -------------------------------------------
def test_the_choice_reads_validation_states_only(run_dir, monkeypatch):
    task = load_task("cartpole")
    calls = []
    real_validation = task.validation_states

    def validation(n):
        calls.append(n)
        return real_validation(n)

    def evaluation(*args, **kwargs):
        raise AssertionError("the early-stop choice read the evaluation states")

    monkeypatch.setattr(task, "validation_states", validation)
    monkeypatch.setattr(task, "evaluation_states", evaluation)
    scored, best = early_stop.choose_on_validation(task, run_dir)
    assert len(calls) == len(candidates(run_dir)) == len(scored)  # one validation set each
    assert best in scored
    # A score already known (a cell's final checkpoint, validated once) is not rolled out again.
    final = candidates(run_dir)[-1][1]
    v = {k: scored[-1][k] for k in ("n", "score_mean", "success_rate")}
    calls.clear()
    again, best_again = early_stop.choose_on_validation(task, run_dir, known={final: v})
    assert len(calls) == len(scored) - 1
    assert again == scored and best_again == best
    # The evaluation states are read only after the choice, to evaluate the chosen policy.
    with pytest.raises(AssertionError, match="read the evaluation states"):
        best_on_validation(task, run_dir, eval_states=5)


# -- the suite option ------------------------------------------------------------------------
SUITE = """
name = "tiny-early-stop"
seeds = [0]
eval_states = 6
checkpoint_every_s = 30
{top}

[[group]]
methods = ["ac-env"]
{group}

[[robot]]
task = "cartpole"
demonstrator = "lqr-paper"
episodes = 3
"""


def test_the_option_parses_per_suite_and_per_group():
    from benchmarks.suite import expand, parse_suite

    def cells(top="", group=""):
        suite = parse_suite(SUITE.format(top=top, group=group))
        return {c.kind: c for c in expand(suite).cells}

    off, on = cells(), cells(top="early_stop = true")
    assert not off["train"].early_stop and on["train"].early_stop
    assert not on["demonstrator"].early_stop  # a demonstrator has no snapshots to choose
    assert cells(top="early_stop = true", group="early_stop = false")["train"].early_stop is False
    assert cells(group="early_stop = true")["train"].early_stop
    # It enters the key only when on: every cell without it keeps the hash it had.
    assert "early_stop" not in off["train"].identity()
    assert on["train"].identity() == {**off["train"].identity(), "early_stop": True}
    assert on["train"].config_hash("src") != off["train"].config_hash("src")
    assert on["demonstrator"].config_hash("src") == off["demonstrator"].config_hash("src")
    old = {k: v for k, v in off["train"].to_dict().items() if k != "early_stop"}
    assert type(off["train"]).from_dict(old) == off["train"]  # a cell stored before it


def test_two_groups_asking_for_one_cell_give_it_early_stopping():
    from benchmarks.suite import expand, parse_suite

    text = SUITE.format(top="", group="") + '[[group]]\nmethods = ["ac-env"]\nearly_stop = true\n'
    (train,) = [c for c in expand(parse_suite(text)).cells if c.kind == "train"]
    assert train.early_stop


@pytest.mark.parametrize(
    ("top", "group", "message"),
    [
        ('early_stop = "yes"', "", 'my.toml: early_stop = "yes": expected true or false'),
        ("early_stop = 1", "", "my.toml: early_stop = 1: expected true or false"),
        ("", "early_stop = 0", "[[group]] #1: early_stop = 0: expected true or false"),
    ],
)
def test_bad_values_are_refused(top, group, message, tmp_path, run_cli):
    from benchmarks.suite import SuiteError, parse_suite

    text = SUITE.format(top=top, group=group)
    with pytest.raises(SuiteError) as err:
        parse_suite(text, source="my.toml")
    assert message in str(err.value) and "\n" not in str(err.value)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "results"
    rc, _, err_text = run_cli("bench", "--preset", path, "--out", out)
    assert rc == 2 and "early_stop" in err_text and "Traceback" not in err_text
    assert len(err_text.strip().splitlines()) == 1
    assert not out.exists()  # nothing written


def test_a_suite_stores_the_early_stopped_policy_reports_it_and_resumes_it(tmp_path):
    from benchmarks.report import write_report
    from benchmarks.results import collect
    from benchmarks.runner import run_suite
    from benchmarks.store import EARLY_STOP, ResultStore
    from benchmarks.suite import parse_suite

    out = tmp_path / "es"
    suite = parse_suite(SUITE.format(top="early_stop = true", group=""))
    stats = run_suite(suite, out, workers=1, report=False, progress=False)
    assert (stats.done, stats.failed) == (2, 0)
    with ResultStore(out, readonly=True) as store:
        (rec,) = [r for r in store.records() if r.kind == "train"]
    ev, final = rec.early_stop, rec.final
    assert ev is not None and ev.which == EARLY_STOP
    assert ev.initial_states == final.initial_states and len(ev.scores) == 6  # same states
    choice = ev.summary["early_stop"]
    assert [c["episode"] for c in choice["validation"]] == [1, 2, 3, None]  # snapshots, final
    assert all(c["n"] == scoring.VALIDATION_STATES for c in choice["validation"])
    best = max(
        choice["validation"],
        key=lambda c: (c["success_rate"], c["score_mean"], -choice["validation"].index(c)),
    )  # cart-pole: higher is better
    assert choice["chosen_episode"] == best["episode"] and choice["final_episode"] == 3
    # The chosen policy's scores are those of its snapshot (or of the final policy).
    same = final if best["episode"] is None else rec_snapshot(rec, best["episode"])
    np.testing.assert_array_equal(ev.scores, same.scores)
    assert rec.train["early_stop_s"] >= 0

    # The report: the early-stopped table beside the final policy, clearly labelled.
    write_report(out, figures=False)
    report = (out / "report.md").read_text()
    assert "Early stopping on validation states (experimenter's selection)" in report
    assert "not the paper's protocol" in report
    table = (out / "tables" / "early_stop.md").read_text()
    assert "early-stopped on validation" in table
    chosen = "final (3)" if best["episode"] is None else f"{best['episode']} of 3"
    assert chosen in table
    res = collect(out)
    key = ("cartpole", "ac-env", "default")
    assert res.groups[key].scores.tolist() == [final.scores.tolist()]  # the verdict's: final
    assert res.early_stop[key].scores.tolist() == [ev.scores.tolist()]

    # Resume: nothing runs again and the stored early-stop result is kept.
    again = run_suite(suite, out, workers=1, report=False, progress=False)
    assert (again.skipped, again.done) == (2, 0)
    with ResultStore(out, readonly=True) as store:
        (kept,) = [r for r in store.records() if r.kind == "train"]
    assert kept.early_stop is not None and kept.early_stop.summary == ev.summary


def rec_snapshot(rec, episode):
    return next(s for s in rec.snapshots if s.episode == episode)


def test_a_cell_stored_without_early_stopping_is_not_reported_with_it(tmp_path):
    from benchmarks.report import write_report
    from benchmarks.results import collect
    from benchmarks.runner import run_suite
    from benchmarks.store import ResultStore
    from benchmarks.suite import parse_suite

    out = tmp_path / "es"
    plain = parse_suite(SUITE.format(top="", group=""))
    assert run_suite(plain, out, workers=1, report=False, progress=False).done == 2
    write_report(out, figures=False)
    assert not (out / "tables" / "early_stop.md").exists() and not collect(out).early_stop
    # Turned on later, the training cell has another key: it runs again (the demonstrator
    # cell is the same and is kept), and only the new record has an early-stopped result.
    on = parse_suite(SUITE.format(top="early_stop = true", group=""))
    stats = run_suite(on, out, workers=1, report=False, progress=False)
    assert (stats.skipped, stats.done) == (1, 1)
    with ResultStore(out, readonly=True) as store:
        trains = [r for r in store.records() if r.kind == "train"]
    assert [r.early_stop is not None for r in trains] == [False, True]
    assert len(collect(out).early_stop) == 1


def test_chosen_text_says_when_every_candidate_tied():
    """A choice among candidates that all scored the same is the rule's tie-break, not a
    selection: the table says so."""
    from types import SimpleNamespace

    from benchmarks.tables.early_stop import chosen_text

    def record(validation):
        choice = {"chosen_episode": 500, "final_episode": 5000, "validation": validation}
        ev = SimpleNamespace(summary={"early_stop": choice})
        return SimpleNamespace(early_stop=ev, cell={"episodes": 5000}, snapshots=[])

    tie = [{"episode": e, "success_rate": 0.0, "score_mean": 1000.0} for e in (500, 1000, None)]
    assert chosen_text(record(tie)) == "500 of 5000 (all tie)"
    apart = [*tie[:2], {"episode": None, "success_rate": 0.5, "score_mean": 400.0}]
    assert chosen_text(record(apart)) == "500 of 5000"


def test_a_failed_early_stop_keeps_the_final_result(tmp_path, monkeypatch):
    from benchmarks.suite import expand, parse_suite

    suite = parse_suite(SUITE.format(top="early_stop = true", group=""))
    (train,) = [c for c in expand(suite).cells if c.kind == "train"]

    def broken(*args, **kwargs):
        raise RuntimeError("no candidate could be loaded")

    monkeypatch.setattr(cell, "evaluate_early_stop", broken)
    evaluations, summary = cell._execute(train, tmp_path / "run")
    assert [e.which for e in evaluations] == ["final"]
    assert "RuntimeError: no candidate could be loaded" in summary["early_stop_error"]
    assert summary["validation"]["n"] == scoring.VALIDATION_STATES
