"""The early-stopping table: per learner group run with ``early_stop = true``, the final
policy beside the policy chosen on validation states (the experimenter's selection)."""

from __future__ import annotations

from typing import Any

from benchmarks.results import CONTROLS, IRL_BASELINES, GroupResult, Results, subset
from benchmarks.store import CellRecord
from benchmarks.suite import DEFAULT_VARIANT
from benchmarks.tables.format import METHOD_LABELS, mean_std, num_text, pct_text, win_text
from benchmarks.tables.table import Table


def chosen_text(rec: CellRecord) -> str:
    """The episode whose policy a cell's early stopping chose: ``1500 of 5000``, or
    ``final (5000)`` when the final checkpoint won on validation states."""
    ev = rec.early_stop
    choice = (ev.summary.get("early_stop") or {}) if ev is not None else {}
    final = choice.get("final_episode") or rec.cell.get("episodes")
    episode = choice.get("chosen_episode")
    if ev is None:
        return "–"
    if episode is None:
        return f"final ({final})" if final else "final"
    same = any(s.episode == episode and s.summary.get("same_as_final") for s in rec.snapshots)
    text = (f"{episode} of {final}" if final else str(episode)) + (" (= final)" if same else "")
    return text + (" (all tie)" if _all_tie(choice) else "")


def _all_tie(choice: dict[str, Any]) -> bool:
    """Every candidate scored the same on validation: the rule's last tie-break (the
    earliest) chose, not the scores — a choice where nothing was told apart."""
    scores = {(c.get("success_rate"), c.get("score_mean")) for c in choice.get("validation") or []}
    return len(choice.get("validation") or []) > 1 and len(scores) == 1


def _chosen_validation(rec: CellRecord) -> dict[str, Any]:
    """The chosen candidate's validation score (empty when not recorded)."""
    choice = (rec.early_stop.summary.get("early_stop") or {}) if rec.early_stop else {}
    for c in choice.get("validation") or []:
        if c.get("episode") == choice.get("chosen_episode"):
            return c
    return {}


def _success(g: GroupResult) -> str:
    return pct_text(float(g.success.mean())) if g.success.size else "–"


class EarlyStopTable(Table):
    """Its long form and CSV have one row per seed (with every candidate's validation)."""

    pairs: list[tuple[str, GroupResult, GroupResult]]  # (label, final, early-stopped)

    def long_form(self) -> tuple[list[str], list[list[str]]]:
        header = [
            "task",
            "method [variant]",
            "seed",
            "final: mean",
            "final: success",
            "chosen episode",
            "chosen: validation success",
            "chosen: validation mean",
            "early-stopped: mean",
            "early-stopped: success",
            "candidates (episode: validation success, mean)",
        ]
        rows = []
        for _label, final, early in self.pairs:
            finals = {r.seed: r for r in final.records}
            for i, rec in enumerate(early.records):
                f = finals.get(rec.seed)
                val = _chosen_validation(rec)
                choice = rec.early_stop.summary.get("early_stop") or {}
                cands = "; ".join(
                    f"{'final' if c.get('episode') is None else c['episode']}: "
                    f"{pct_text(c.get('success_rate'))}, {num_text(c.get('score_mean'))}"
                    for c in choice.get("validation") or []
                )
                rows.append(
                    [
                        early.robot,
                        f"{early.method} [{early.variant}]",
                        str(rec.seed),
                        num_text(float(f.final.scores.mean())) if f and f.final else "–",
                        pct_text(float(f.final.success.mean())) if f and f.final else "–",
                        chosen_text(rec),
                        pct_text(val.get("success_rate")),
                        num_text(val.get("score_mean")),
                        num_text(float(early.scores[i].mean())),
                        pct_text(float(early.success[i].mean())),
                        cands or "–",
                    ]
                )
        return header, rows

    def csv_rows(self) -> list[dict[str, Any]]:
        out = []
        for label, final, early in self.pairs:
            finals = {r.seed: r for r in final.records}
            for i, rec in enumerate(early.records):
                f = finals.get(rec.seed)
                choice = rec.early_stop.summary.get("early_stop") or {}
                val = _chosen_validation(rec)
                out.append(
                    {
                        "table": self.name,
                        "row": label,
                        "column": early.robot,
                        "robot": early.robot,
                        "method": early.method,
                        "variant": early.variant,
                        "seed": rec.seed,
                        "final_mean": float(f.final.scores.mean()) if f and f.final else None,
                        "final_success": float(f.final.success.mean()) if f and f.final else None,
                        "chosen_episode": choice.get("chosen_episode"),
                        "final_episode": choice.get("final_episode"),
                        "chosen_validation_success": val.get("success_rate"),
                        "chosen_validation_mean": val.get("score_mean"),
                        "early_stop_mean": float(early.scores[i].mean()),
                        "early_stop_success": float(early.success[i].mean()),
                        "rule": choice.get("rule"),
                        "stale": early.stale,
                    }
                )
        return out


def table_early_stop(res: Results) -> EarlyStopTable:
    """Per task and learner group that has early-stopped results: the final policy (the
    paper's protocol, every other table) beside the policy early-stopped on validation
    states, on the same seeds and evaluation states, with each seed's chosen episode."""
    header = [
        "Task",
        "Method",
        "seeds",
        "final policy",
        "final: success",
        "early-stopped on validation",
        "early-stopped: success",
        "chosen episode (per seed)",
        "early-stopped: win / tie / loss vs demo",
    ]
    robot_order = {r: i for i, r in enumerate(res.robots)}
    method_order = {m: i for i, m in enumerate(["rpcl", *CONTROLS, *IRL_BASELINES])}
    keyed = []
    for key, early in res.early_stop.items():
        final = res.groups.get(key)
        if final is None:
            continue
        final = subset(final, early.seeds, res)
        label = METHOD_LABELS.get(early.method, early.method) + (
            "" if early.variant == DEFAULT_VARIANT else f" [{early.variant}]"
        )
        order = (
            robot_order.get(early.robot, 99),
            method_order.get(early.method, 99),
            early.variant != DEFAULT_VARIANT,
            early.variant,
        )
        row = [
            early.robot,
            label,
            ", ".join(str(s) for s in early.seeds),
            mean_std(final),
            _success(final),
            mean_std(early),
            _success(early),
            ", ".join(chosen_text(r) for r in early.records),
            win_text(early),
        ]
        keyed.append((order, row, (label, final, early)))
    keyed.sort(key=lambda t: t[0])
    notes = [
        "**The experimenter's selection, not the paper's protocol.** The paper reports the "
        "final policy, as do every other table and the verdict. Here each seed's policy "
        "snapshots and final checkpoint were scored on the task's validation states "
        "(`Task.validation_states`: the training distribution on a seed stream of their "
        "own) and one chosen by a stated rule — the highest validation success rate, then "
        "the better mean validation score in the task's direction, then the earlier "
        "episode — before the chosen policy was run on the same fixed evaluation states as "
        "the final one. The evaluation states never enter the choice "
        "(`benchmarks.early_stop.choose_on_validation`; `python -m benchmarks.early_stop` does "
        "the same on any run directory).",
        "Chosen episode `final (E)`, or a snapshot marked `(= final)` (its weights are the "
        "final checkpoint's): the two policies are the same; `(all tie)`: every candidate "
        "scored the same on validation, so the earliest was taken. Cells: mean ± std over seeds × "
        "evaluation states; success: share of (seed, state) pairs that succeed.",
    ]
    failed = [
        f"{r.robot} {r.method} [{r.variant}] seed {r.seed} "
        f"({r.train['early_stop_error'].strip().splitlines()[-1]})"
        for g in res.groups.values()
        for r in g.records
        if (r.train or {}).get("early_stop_error")
    ]
    if failed:
        notes.append(
            "**Early stopping failed** on these cells; their final policy is stored and "
            "reported as usual, with no early-stopped result: " + "; ".join(failed) + "."
        )
    t = EarlyStopTable(
        "early_stop",
        "Early stopping on validation states (experimenter's selection): final policy vs "
        "early-stopped policy",
        header,
        [row for _, row, _ in keyed],
        [(label, early.robot, early) for _, _, (label, _final, early) in keyed],
        notes,
    )
    t.pairs = [pair for _, _, pair in keyed]
    t.details_title = "Details: every seed, its chosen episode and every candidate's validation"
    return t
