"""benchmarks.perf runs on minimal sizes and returns its keys (no timing is asserted)."""

from __future__ import annotations

import json

import pytest

from benchmarks import perf


def test_run_perf_tiny_writes_table_and_files(tmp_path):
    fig = perf.run_perf(
        tmp_path,
        quick=True,
        sections=("eval", "training", "hot_path", "control"),
        sizes={
            "eval": {"episodes": 4, "repeats": 1, "robots": [("cartpole", "lqr"), ("nope", "x")]},
            "training": {"episodes": 3, "profile_episodes": 2, "raw_steps": 500},
            "hot_path": {"steps": 200, "repeats": 1},
            "control": {"mpc_states": 1, "walker_steps": 5},
        },
    )
    assert fig["errors"] == {}
    ev = fig["eval"]["robots"]["cartpole"]
    for key in ("eval_wall_time_s", "raw_wall_time_s", "ratio", "eval_steps_per_s", "cpu_share"):
        assert key in ev
    assert any("nope" in s for s in fig["eval"]["skipped"])
    tr = fig["training"]
    keys = ["steps_per_s", "raw_single_steps_per_s", "ratio_to_raw", "wall_for_target_s"]
    keys += ["wall_for_target_upper_s", "cpu_for_target_s", "cpu_ratio_to_raw", "profile"]
    assert set(keys) <= set(tr)
    shares = [tr["profile"][f"{g}_share"] for g in ("physics", "acting", "learning", "bookkeeping")]
    assert abs(sum(shares) - 1.0) < 1e-9 and all(s >= 0 for s in shares[:3])
    assert set(fig["hot_path"]["in_raw_steps"]) >= {"acting", "task_step", "run_episode"}
    # The cart-pole's roll-outs run compiled (rpcl.fast): timed, and split in the profile.
    assert "compiled_episode" in fig["hot_path"]["in_raw_steps"]
    p = tr["profile"]
    assert 0 < p["compiled_physics_estimate_s"] <= p["compiled_rollout_s"]
    ctl = fig["control"]
    assert ("mpc" in ctl) or ctl["skipped"]
    if "mpc" in ctl:
        assert {"median_ms", "worst_ms", "median_ratio", "worst_ratio"} <= set(ctl["mpc"])
    if "walker_gait" in ctl:
        assert {"median_ms", "worst_ratio"} <= set(ctl["walker_gait"])
    row_keys = {"figure", "value", "unit", "limit", "ratio", "target", "met", "note"}
    assert fig["rows"] and all(set(r) == row_keys for r in fig["rows"])
    assert json.loads((tmp_path / "perf.json").read_text())["rows"]
    assert (tmp_path / "perf.md").read_text().count("| figure ") == 1  # the table's header
    assert "figure" in perf.format_table(fig["rows"])


@pytest.mark.slow  # one suite per backend configuration and two memory children
def test_suite_scaling_and_memory_tiny():
    su = perf.suite_scaling(cells=1, episodes=2, eval_states=2, configs=[("local", 1)])
    run = su["runs"]["local-1"]
    assert run["cells"] == 1 and run["failed"] == 0
    for key in ("wall_s", "sum_cell_s", "overhead_per_cell_s", "speedup_vs_local_1", "cores_used"):
        assert key in run
    mem = perf.memory_figures(train_episodes=1, worker_episodes=1, inventory_n=20, samples=50)
    assert mem["train"]["vm_hwm_kb"] > 0 and mem["worker"]["worker_hwm_kb"] > 0
    inv = mem["inventory"]
    assert inv["identity"] is True and inv["stored"] == 20
    rows = perf.build_rows({"suite": su, "memory": mem})
    assert any(r["figure"].startswith("inventory") for r in rows)


def test_unknown_section_is_a_value_error():
    try:
        perf.run_perf(None, sections=("nope",))
    except ValueError as exc:
        assert "nope" in str(exc)
    else:
        raise AssertionError("expected ValueError")


@pytest.mark.slow  # trains on every robot
def test_throughput_section_tiny():
    """The throughput section on tiny runs: every control step counted, the quick-mode budget
    row marked not measured, MountainCar's batch faster than gymnasium's envs."""
    tp = perf.throughput_figures(
        runs={"crazyflie": ("pi", 1, {}), "walker": ("gait", 1, {"reward_steps": 2})},
        raw_steps=300,
        mountaincar_states=50,
    )
    for robot in ("crazyflie", "walker"):
        r = tp["runs"][robot]
        assert r["control_steps"] == r["learner_steps"] + r["demonstrator_steps"]
        assert r["demonstrator_steps"] > 0 and r["cpu_ratio_to_raw"] > 0
        assert r["paper_budget"] is False
    assert tp["runs"]["walker"]["demonstrations"] >= 2  # one batch of K = 2
    for m in tp["mountaincar_eval"].values():
        assert m["states"] == 50 and m["control_steps"] >= 50
        assert m["speedup_vs_gym"] > 1.0
    rows = perf.build_rows({"throughput": tp})
    budget = [r for r in rows if "paper's" in r["figure"]]
    assert len(budget) == 2 and all(r["value"] is None and r["met"] is None for r in budget)
    assert sum("all control steps" in r["figure"] for r in rows) == 2
