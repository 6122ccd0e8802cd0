"""Scientific controls of the report: snapshot stability, late collapse, divergence rows,
Table 3's demonstration counts, and the snapshot scores a real cell stores."""

from __future__ import annotations

import csv
import sqlite3

import numpy as np

from benchmarks.report import write_report
from benchmarks.results import collect, late_collapse
from benchmarks.runner import run_suite
from benchmarks.store import Evaluation, ResultStore, Snapshot, divergence
from benchmarks.suite import parse_suite
from benchmarks.tables import table_stability
from tests.helpers import tiny_suite

DIVERGED = (
    "Traceback (most recent call last):\n  ...\nrobots.base.RobotError: training diverged at "
    "episode 12: actor loss is not finite (nan); no checkpoint had been written yet"
)


def test_late_collapse_rule_by_hand():
    # Higher is better, worst 0: best 1000 collapses below 500.
    assert late_collapse(400.0, 1000.0, 0.0, True) is True
    assert late_collapse(600.0, 1000.0, 0.0, True) is False
    assert late_collapse(1000.0, 1000.0, 0.0, True) is False
    # Lower is better (steps to goal), worst = time limit 1000: best 150, threshold 575.
    assert late_collapse(700.0, 150.0, 1000.0, False) is True
    assert late_collapse(500.0, 150.0, 1000.0, False) is False
    # A best no better than the worst has nothing to lose; undefined without a reference.
    assert late_collapse(0.0, 0.0, 0.0, True) is False
    assert late_collapse(1000.0, 1000.0, 1000.0, False) is False
    assert late_collapse(1.0, 2.0, None, False) is None
    assert late_collapse(1.0, None, 0.0, True) is None
    # With the demonstrator's distance from the worst as scale (822 steps): a best of 18
    # steps never got away from the worst, so ending at 8 is no collapse; 100 -> 40 is.
    assert late_collapse(8.0, 18.0, 0.0, True) is True
    assert late_collapse(8.0, 18.0, 0.0, True, scale=822.0) is False
    assert late_collapse(40.0, 100.0, 0.0, True, scale=822.0) is True


def test_divergence_reason():
    assert divergence(DIVERGED) == "at episode 12: actor loss is not finite (nan)"
    assert divergence("RuntimeError: boom") is None
    assert divergence(None) is None


def _ev(scores, which="final"):
    scores = np.asarray(scores, dtype=float)
    return Evaluation(which, "states", scores, scores.astype(int), scores >= 1000, {})


def _snaps(means: list[float], every: int = 100) -> list[Snapshot]:
    return [
        Snapshot((i + 1) * every, "states", np.full(4, m), None, {"same_as_final": False})
        for i, m in enumerate(means)
    ]


def fake_store(out):
    """Cart-pole: a demonstrator, RPCL (seed 1 collapses late), two controls, a diverged
    paper-literal seed, and behaviour cloning with its demonstration counts."""
    demo = np.array([1000.0, 500.0, 1000.0, 200.0])
    with ResultStore(out) as store:

        def cell(method, seed, scores, snaps=(), variant="default", train=None, **kw):
            store.write_cell(
                key=("cartpole", method, variant, seed, "h"),
                cell_id=f"{method}-{variant}-{seed}",
                kind="demonstrator" if method.startswith("demonstrator:") else "train",
                status=kw.get("status", "done"),
                cell={"config": {"reward_source": "learned"}, "demonstrator": "lqr-paper"},
                evaluations=[_ev(scores)] if scores is not None else [],
                train=train,
                error=kw.get("error"),
                snapshots=list(snaps),
            )

        cell("demonstrator:lqr-paper", 0, demo)
        counts = {"demonstrations": 20, "env_steps": 400000, "episodes": 1000}
        cell("rpcl", 0, np.full(4, 1000.0), _snaps([50, 400, 1000, 1000]), train=counts)
        cell("rpcl", 1, np.full(4, 8.0), _snaps([30, 1000, 900, 8]), train=counts)
        cell("rpcl-rho0", 0, np.full(4, 300.0), _snaps([100, 300]))
        cell("rpcl-rho0", 1, np.full(4, 200.0), _snaps([100, 200]))
        cell("constant-reward", 0, np.full(4, 1000.0), _snaps([1000]))
        cell("rpcl", 0, None, variant="paper-literal", status="failed", error=DIVERGED)
        bc = {"demonstrations": 20, "demo_transitions": 8200, "env_steps": 0, "epochs": 100}
        cell("bc", 0, np.full(4, 700.0), _snaps([600, 700]), train=bc)


def test_store_keeps_snapshots_and_opens_a_version_1_store(tmp_path):
    fake_store(tmp_path)
    with ResultStore(tmp_path) as store:
        rec = store.latest()[("cartpole", "rpcl", "default", 1)]
        assert [s.episode for s in rec.snapshots] == [100, 200, 300, 400]
        assert rec.snapshots[1].summary["score_mean"] == 1000.0
        np.testing.assert_array_equal(rec.snapshots[3].scores, np.full(4, 8.0))
        assert store.diverged_keys() == {("cartpole", "rpcl", "paper-literal", 0, "h")}
    # A store written before snapshots existed: no snapshots table, schema version 1.
    old = tmp_path / "old"
    old.mkdir()
    with sqlite3.connect(old / "results.sqlite") as conn:
        from benchmarks.store import database as store_module

        schema = store_module._SCHEMA.split("CREATE TABLE IF NOT EXISTS snapshots")[0]
        conn.executescript(schema)
        conn.execute("INSERT INTO meta VALUES ('schema_version', '1')")
        conn.execute(
            "INSERT INTO cells (robot, method, variant, seed, hash, cell_id, kind, status, "
            "cell_json, finished_at) VALUES ('cartpole', 'rpcl', 'default', 0, 'h', 'c', "
            "'train', 'done', '{}', 0)"
        )
    with ResultStore(old) as store:
        (rec,) = store.records()
        assert rec.snapshots == [] and store.get_meta("schema_version") == 2


def test_stability_ablation_and_table3_from_a_store(tmp_path):
    fake_store(tmp_path)
    res = collect(tmp_path, reps=50)
    t = table_stability(res)
    rows = {(r[0], r[1]): r for r in t.rows}
    rpcl = rows[("cartpole", "RPCL")]
    assert rpcl[3] == "1000, 8.00" and rpcl[4] == "1000 @ 300, 1000 @ 200"
    assert rpcl[7] == "1 of 2"  # seed 1: best 1000, final 8 < 500
    assert rows[("cartpole", "RPCL, ρ = 0 (no demonstrations)")][7] == "0 of 2"
    literal = rows[("cartpole", "RPCL [paper-literal]")]
    assert literal[-1].startswith("diverged (seed 0 diverged at episode 12")
    per_seed = {(r["method"], r["seed"]): r for r in t.csv_rows() if "seed" in r}
    assert per_seed[("rpcl", 1)]["late_collapse"] is True
    assert per_seed[("rpcl", 0)]["late_collapse"] is False

    path = write_report(tmp_path, figures=True, reps=50)
    text = path.read_text()
    ablation = (tmp_path / "tables" / "ablation.md").read_text()

    # Common seeds of the ablation rows: constant-reward has only seed 0, so every row is
    # computed on seed 0; RPCL over both seeds is given beside it.
    def cells(line: str) -> list[str]:  # a Markdown table row's cells, padding stripped
        return [c.strip() for c in line.strip().strip("|").split("|")]

    row = next(cells(ln) for ln in ablation.splitlines() if cells(ln)[:2] == ["cartpole", "RPCL"])
    assert row[2:4] == ["0", "1000 ± 0"] and "504 ± 496 (seeds 0, 1)" in row[-1]
    assert "diverged (seed 0 diverged at episode 12: actor loss is not finite" in ablation
    assert "win / tie / loss" in ablation and "IQM" in ablation
    table3 = (tmp_path / "tables" / "table3.md").read_text()
    assert "700 ± 0 (20 demos (8.2k transitions), 0 env steps)" in table3
    assert "504 ± 496 (20 demos, 400k env steps)" in table3
    with (tmp_path / "tables" / "table3.csv").open() as fh:
        bc = next(r for r in csv.DictReader(fh) if r["method"] == "bc")
    assert float(bc["demo_transitions"]) == 8200 and float(bc["env_steps"]) == 0
    assert "Late collapse" in text and "stability" in text
    assert (tmp_path / "figures" / "snapshot_scores.png").exists()
    assert (tmp_path / "figures" / "snapshot_scores.pdf").exists()
    assert (tmp_path / "tables" / "stability.tex").exists()


TINY = tiny_suite(
    name="tiny-snapshots",
    eval_states=6,
    methods=("ac-env",),
    demonstrator="lqr-paper",
    episodes=3,
    checkpoint_every_s=30,
    evaluate_demonstrators=False,
)


def test_a_real_cell_stores_its_snapshot_scores(tmp_path):
    suite = parse_suite(TINY)
    stats = run_suite(suite, tmp_path, workers=1, report=False, progress=False)
    assert (stats.done, stats.failed) == (2, 0)  # the demonstrator and the training cell
    with ResultStore(tmp_path) as store:
        (rec,) = [r for r in store.records() if r.kind == "train"]
    assert [s.episode for s in rec.snapshots] == [1, 2, 3]
    assert all(len(s.scores) == 6 for s in rec.snapshots)
    last = rec.snapshots[-1]
    assert last.summary["same_as_final"] is True  # the final policy is not evaluated twice
    np.testing.assert_array_equal(last.scores, rec.final.scores)
    assert rec.train["snapshots_evaluated"] == 3


def test_seed_stability_carries_the_early_stopped_choice():
    from benchmarks.results import TaskInfo, seed_stability
    from benchmarks.store import EARLY_STOP, CellRecord

    def record(chosen: int | None, early: bool = True) -> CellRecord:
        evaluations = {"final": _ev(np.full(4, 8.0))}
        if early:
            ev = _ev(np.full(4, 1000.0), which=EARLY_STOP)
            ev.summary["early_stop"] = {"chosen_episode": chosen}
            evaluations[EARLY_STOP] = ev
        return CellRecord(
            robot="cartpole", method="rpcl", variant="default", seed=0, hash="h",
            cell_id="c", kind="train", status="done", cell={}, train=None, worker=None,
            error=None, run_dir=None, wall_time_s=None, finished_at=0.0, session=None,
            evaluations=evaluations, snapshots=_snaps([30, 1000, 8]),
        )  # fmt: skip

    info = TaskInfo("cartpole", True, None, "s", "lqr-paper", worst=0.0)
    st = seed_stability(record(200), info)
    assert st.early_stopped and st.early_stop_episode == 200
    st = seed_stability(record(None), info)  # the final checkpoint chosen
    assert st.early_stopped and st.early_stop_episode is None
    assert not seed_stability(record(None, early=False), info).early_stopped
