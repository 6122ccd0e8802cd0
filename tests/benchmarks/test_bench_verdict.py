"""The report's verdict table, the degenerate-reward marks and the validation-only
selection rule (benchmarks.verdict, benchmarks.select)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from benchmarks.report import write_report
from benchmarks.results import collect
from benchmarks.select import main as select_main
from benchmarks.select import rank_variants, validation_rows
from benchmarks.store import Evaluation, ResultStore
from benchmarks.verdict import reward_text, verdict_rows

SHAPED = {
    "reward_saturated_frac": 0.0,
    "reward_spread": 0.4,
    "reward_degenerate": False,
    "reward_rank_corr": 0.6,
}
FLAT = {
    "reward_saturated_frac": 1.0,
    "reward_spread": 0.0,
    "reward_degenerate": True,
    "reward_rank_corr": None,
}


def _ev(scores):
    scores = np.asarray(scores, dtype=float)
    return Evaluation("final", "states", scores, scores.astype(int), scores >= 1000, {})


def write_fake_cell(store, method, seed, scores, variant="default", diag=None, val=None):
    """One done cart-pole cell (hash "h") evaluated on the given per-state scores."""
    train = None
    if not method.startswith("demonstrator:"):
        train = {"reward_diagnostics": diag, "validation": val, "episodes": 10}
    store.write_cell(
        key=("cartpole", method, variant, seed, "h"),
        cell_id=f"{method}-{variant}-{seed}",
        kind="demonstrator" if method.startswith("demonstrator:") else "train",
        status="done",
        cell={"config": {"reward_source": "learned"}, "demonstrator": "lqr-paper"},
        evaluations=[_ev(scores)],
        train=train,
        error=None,
        snapshots=[],
    )


def fake_store(out):
    """Cart-pole: a demonstrator; RPCL default (flat reward) and recommended (shaped, better
    than the demonstrator on 3 of 4 states); constant reward as its control."""
    demo = np.array([500.0, 500.0, 1000.0, 500.0])
    with ResultStore(out) as store:
        cell = partial(write_fake_cell, store)
        cell("demonstrator:lqr-paper", 0, demo)
        for seed in (0, 1):
            cell(
                "rpcl",
                seed,
                [900, 800, 1000, 700],
                "recommended",
                SHAPED,
                {"score_mean": 900.0, "success_rate": 0.95},
            )
            cell(
                "rpcl",
                seed,
                [5, 5, 5, 5],
                "default",
                FLAT,
                {"score_mean": 25.0, "success_rate": 0.0},
            )
            cell("constant-reward", seed, [10, 20, 10, 20], "default", FLAT)


def test_reward_text_marks_degenerate_rewards(tmp_path):
    fake_store(tmp_path)
    res = collect(tmp_path)
    assert reward_text(res.groups[("cartpole", "rpcl", "default")].records).startswith(
        "degenerate 2/2 (saturated 100 %"
    )
    assert "shaped 2/2" in reward_text(res.groups[("cartpole", "rpcl", "recommended")].records)


def test_verdict_uses_the_recommended_variant_and_its_best_control(tmp_path):
    fake_store(tmp_path)
    header, rows = verdict_rows(collect(tmp_path))
    assert len(rows) == 1
    row = dict(zip(header, rows[0], strict=True))
    assert row["RPCL"].startswith("recommended")
    assert row["policy learner"] == "ac"
    assert row["win / tie / loss vs demo [95 % CI of win]"].startswith("75 / 25 / 0 %")
    assert row["best control (same seeds)"].startswith("constant-reward")
    assert row["RPCL beats it? [95 % CI of Δ]"].startswith("yes")
    assert row["learned reward"].startswith("shaped")
    report = (tmp_path / "report.md") if write_report(tmp_path, figures=False) else None
    text = report.read_text()
    assert text.index("## Verdict") < text.index("## Tables")
    assert "(g degenerate)" not in text.split("## Tables")[0]  # recommended is shaped


def test_selection_reads_validation_states_only(tmp_path, capsys):
    fake_store(tmp_path)
    rows = validation_rows(tmp_path)
    assert {(r["variant"], r["seed"]) for r in rows} == {
        (v, s) for v in ("default", "recommended") for s in (0, 1)
    }
    ranking = rank_variants(rows)
    assert [e["variant"] for e in ranking] == ["recommended", "default"]
    assert ranking[0]["successes"] == 2 and ranking[1]["degenerate"] == 2
    # the rule follows the validation results alone: with default's validation results
    # better (its evaluation scores unchanged and poor) and its reward shaped, default wins
    for r in rows:
        if r["variant"] == "default":
            r.update(validation_score=990.0, validation_success=1.0, reward_degenerate=False)
    assert rank_variants(rows)[0]["variant"] == "default"
    assert select_main([str(tmp_path)]) == 0
    assert "chosen by the rule: recommended" in capsys.readouterr().out
    assert select_main([str(tmp_path / "nowhere")]) == 2


def test_reference_built_from_a_run_holds_on_it_and_catches_a_regression(tmp_path):
    from benchmarks.check import check
    from benchmarks.reference import main as reference_main

    fake_store(tmp_path / "run")
    ref = tmp_path / "ref.toml"
    assert reference_main([str(tmp_path / "run"), "--out", str(ref)]) == 0
    text = ref.read_text()
    assert "rpcl [default]" in text and "no score expectation" in text  # at the worst score
    assert check(tmp_path / "run", ref)[0]
    with ResultStore(tmp_path / "run") as store:  # RPCL recommended collapses on seed 1
        store.write_cell(
            key=("cartpole", "rpcl", "recommended", 1, "h"),
            cell_id="rpcl-recommended-1",
            kind="train",
            status="done",
            cell={"config": {"reward_source": "learned"}, "demonstrator": "lqr-paper"},
            evaluations=[_ev([10, 10, 10, 10])],
            train={"reward_diagnostics": SHAPED},
            error=None,
            snapshots=[],
        )
    assert not check(tmp_path / "run", ref)[0]


def test_a_suite_can_name_the_variant_its_verdict_shows(tmp_path):
    from benchmarks.suite import SuiteError, parse_suite

    text = """
name = "named"
verdict_variant = "{name}"
[variants]
l2-horizon = {{ reward_step_scale = "horizon", reward_l2 = 100.0 }}
[[group]]
methods = ["rpcl"]
variants = ["l2-horizon"]
[[robot]]
task = "cartpole"
demonstrator = "lqr-paper"
"""
    assert parse_suite(text.format(name="l2-horizon")).verdict_variant == "l2-horizon"
    unnamed = text.format(name="x").replace('verdict_variant = "x"\n', "")
    assert parse_suite(unnamed).verdict_variant == "recommended"
    with pytest.raises(SuiteError, match='verdict_variant = "best": no such variant'):
        parse_suite(text.format(name="best"), source="my.toml")
    fake_store(tmp_path)  # RPCL default and recommended
    res = collect(tmp_path)
    res.suite = parse_suite(text.format(name="default").replace("l2-horizon", "default", 2))
    header, rows = verdict_rows(res)
    assert dict(zip(header, rows[0], strict=True))["RPCL"].startswith("default")


PHASED_SUITE = """
name = "phased"
seeds = [0, 1]
eval_states = 4

[variants]
recommended = {}

[[group]]
methods = ["rpcl"]
variants = ["recommended"]

[[robot]]
task = "cartpole"
demonstrator = "lqr-paper"
episodes = 10
"""


def test_report_of_a_store_filled_in_phases_holds_the_whole_suite(tmp_path, capsys):
    """``benchmarks.report DIR --suite FILE``: cells stored by earlier runs from other code
    (other hashes) count beside the last run's, none marked stale; a cell of the suite that
    no run stored is missing. Without the option only the last run's cells count."""
    import json

    from benchmarks.report import main as report_main
    from benchmarks.results import suite_cells
    from benchmarks.suite import load_suite

    fake_store(tmp_path)  # every cell under hash "h"
    with ResultStore(tmp_path) as store:  # a last run of seed 1 only, from other code
        store.set_meta(
            "expected_keys",
            [
                ["cartpole", "rpcl", "recommended", 1, "h"],
                ["cartpole", "demonstrator:lqr-paper", "default", 0, "h2"],
            ],
        )
    last_run = collect(tmp_path)
    assert [r.seed for r in last_run.group("cartpole", "rpcl", "recommended").records] == [1]
    assert last_run.group("cartpole", "demonstrator:lqr-paper").stale

    suite_file = tmp_path / "phased.toml"
    suite_file.write_text(PHASED_SUITE.replace("seeds = [0, 1]", "seeds = [0, 1, 2]"))
    assert report_main([str(tmp_path), "--suite", str(suite_file), "--no-figures"]) == 0
    capsys.readouterr()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["missing"] == [["cartpole", "rpcl", "recommended", 2]]
    assert summary["groups"]["cartpole|rpcl|recommended"]["n_seeds"] == 2
    assert "cartpole|rpcl|default" not in summary["groups"]  # not a cell of the suite
    whole = collect(tmp_path, cells=suite_cells(load_suite(suite_file)))
    assert [r.seed for r in whole.group("cartpole", "rpcl", "recommended").records] == [0, 1]
    assert not any(g.stale for g in whole.groups.values())

    assert report_main([str(tmp_path), "--suite", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml does not exist" in capsys.readouterr().err


def test_seeds_table_counts_the_seeds_that_succeed(tmp_path):
    """The seeds table: per row and task, the seeds whose final policy succeeds from ≥ 90 %
    of the states. Recommended's seeds 0 and 1 succeed on 1 state of 4, a third seed on all
    4: one seed of three, whatever the mean success rate (50 %)."""
    from benchmarks.tables import build_tables
    from benchmarks.tables.seeds import succeeding_seeds

    fake_store(tmp_path)
    with ResultStore(tmp_path) as store:  # a third seed of recommended succeeding everywhere
        write_fake_cell(store, "rpcl", 2, [1000, 1000, 1000, 1000], "recommended", SHAPED)
    res = collect(tmp_path)
    assert succeeding_seeds(res.group("cartpole", "rpcl", "recommended")) == [2]
    table = next(t for t in build_tables(res) if t.name == "seeds")
    cells = {row[0]: row[1:] for row in table.rows}
    assert cells["RPCL [recommended]"] == ["1 / 3"]
    assert cells["RPCL"] == ["0 / 2"]
    csv = {(r["method"], r["variant"]): r for r in table.csv_rows()}
    assert csv[("rpcl", "recommended")]["seeds_succeeding"] == "2"
    assert "Seeds that succeed" in write_report(tmp_path, figures=False).read_text()


def test_verdict_has_a_row_per_policy_learner_with_its_own_controls(tmp_path):
    """A ``recommended-ppo`` RPCL group gets its own row naming PPO; the actor-critic's
    controls are not its controls."""
    fake_store(tmp_path)
    with ResultStore(tmp_path) as store:
        for seed in (0, 1):
            store.write_cell(
                key=("cartpole", "rpcl", "recommended-ppo", seed, "h"),
                cell_id=f"rpcl-ppo-{seed}",
                kind="train",
                status="done",
                cell={"config": {"policy_learner": "ppo"}, "demonstrator": "lqr-paper"},
                evaluations=[_ev([600, 600, 600, 600])],
                train={"reward_diagnostics": SHAPED, "validation": None, "episodes": 10},
                error=None,
                snapshots=[],
            )
    header, rows = verdict_rows(collect(tmp_path))
    by_learner = {r[header.index("policy learner")]: r for r in rows}
    assert set(by_learner) == {"ac", "ppo"}
    ppo = dict(zip(header, by_learner["ppo"], strict=True))
    assert ppo["RPCL"].startswith("recommended-ppo")
    assert ppo["best control (same seeds)"] == "– (no control run)"


def test_table1_shows_the_variant_a_task_ran_where_it_ran_no_default(tmp_path):
    """A task with RPCL only as ``recommended-ppo`` and AC with env reward only as ``ppo``
    gets both in Table 1, each marked with its variant, instead of "–"."""
    from benchmarks.tables.paper import table1

    with ResultStore(tmp_path) as store:
        write_fake_cell(store, "demonstrator:lqr-paper", 0, [500.0, 500.0])
        write_fake_cell(store, "rpcl", 0, [600.0, 800.0], "recommended-ppo", SHAPED)
        write_fake_cell(store, "ac-env", 0, [300.0, 100.0], "ppo")
    table = table1(collect(tmp_path))
    row = dict(zip(table.header, table.rows[0], strict=True))
    assert row["RPCL"] == "700 ± 100 [recommended-ppo]"
    assert row["AC with env reward"] == "200 ± 100 [ppo]"
    assert row["Demonstrator"].startswith("500")
