"""The perf table: rows from the figures, rendered as text or Markdown."""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks.perf.common import (
    EVAL_WALL_TARGET_S,
    MOUNTAINCAR_EVAL_TARGET_S,
    MPC_SOLVE_TARGET_MS,
    PAPER_RUNS,
    THROUGHPUT_TARGET,
    TRAIN_EPISODES_TARGET,
    TRAIN_WALL_TARGET_S,
    figure_row,
)
from benchmarks.tabular import markdown_table, text_table


# -- the table ------------------------------------------------------------------------------
def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, int | np.integer):
        return f"{int(x):,}"
    if isinstance(x, float | np.floating):
        if x != x:
            return "nan"
        if abs(x) >= 1000:
            return f"{x:,.0f}"
        return f"{x:.{digits}g}"
    return str(x)


def build_rows(fig: dict[str, Any]) -> list[dict[str, Any]]:
    """The table rows of a :func:`run_perf` result."""
    rows: list[dict[str, Any]] = []
    ev = fig.get("eval") or {}
    for robot, f in (ev.get("robots") or {}).items():
        steps = f"{f['episodes']} states x ≤{f['raw_control_steps'] // max(1, f['episodes'])}"
        wall_target = f"≤ {EVAL_WALL_TARGET_S} s" if robot == "cartpole" else "—"
        met = f["eval_wall_time_s"] <= EVAL_WALL_TARGET_S if robot == "cartpole" else None
        rows.append(figure_row(
            f"eval {robot}/{f['policy']}: wall ({steps})", f["eval_wall_time_s"], "s",
            f"raw batched mj_step {f['raw_wall_time_s']:.3f} s", f["eval_over_raw_wall"],
            wall_target, met,
            f"cpu share {f['cpu_share']:.2f} (est. on a free core "
            f"{f['eval_wall_time_s'] * min(1.0, f['cpu_share']):.2f} s)",
        ))  # fmt: skip
        rows.append(figure_row(
            f"eval {robot}/{f['policy']}: steps/s", f["eval_steps_per_s"], "steps/s",
            f"raw batched mj_step {f['raw_steps_per_s']:,.0f}/s", f["ratio"], "—", None,
            f"incl. frozen finished rows: ratio {f['ratio_batch']:.3f}",
        ))  # fmt: skip
    for note in ev.get("skipped") or []:
        rows.append(figure_row(f"eval {note.split(':')[0]}", None, "", "—", None, "—", None, note))
    tr = fig.get("training")
    if tr:
        raw = f"raw 1-copy mj_step x{tr['frame_skip']} {tr['raw_single_steps_per_s']:,.0f}/s"
        rows.append(figure_row(
            f"training rpcl cartpole: env steps/s ({tr['episodes']} ep)", tr["steps_per_s"],
            "steps/s", raw, tr["ratio_to_raw"], "—", None,
            f"mean episode {tr['mean_episode_length']:.0f} steps, cpu share "
            f"{tr['cpu_share']:.2f}",
        ))  # fmt: skip
        rows.append(figure_row(
            "training: env steps per CPU second", tr["cpu_steps_per_s"], "steps/s",
            f"raw 1-copy mj_step per CPU s {tr['raw_single_cpu_steps_per_s']:,.0f}/s",
            tr["cpu_ratio_to_raw"], "—", None, "CPU time: insensitive to waiting for a core",
        ))  # fmt: skip
        raw_floor = TRAIN_EPISODES_TARGET * tr["mean_episode_length"] / tr["raw_single_steps_per_s"]
        floor = f"physics alone {raw_floor:.1f} s ({TRAIN_EPISODES_TARGET} ep x mean length)"
        kind = tr["wall_for_target_kind"]
        for kind in ("wall", "cpu"):
            value = tr[f"{kind}_for_target_s"]
            upper = tr.get(f"{kind}_for_target_upper_s")
            note = f"{kind}; {value / TRAIN_WALL_TARGET_S:.1f}x the target"
            if upper:
                note += f"; upper bound (all further episodes 1000 steps) {upper:.0f} s"
            what = "wall" if kind == "wall" else "CPU time (dedicated-core estimate)"
            rows.append(figure_row(
                f"training: {what} for {TRAIN_EPISODES_TARGET} episodes", value, "s", floor,
                value / raw_floor if raw_floor > 0 else None, f"≤ {TRAIN_WALL_TARGET_S:.0f} s",
                value <= TRAIN_WALL_TARGET_S, note,
            ))  # fmt: skip
        p = tr["profile"]
        for group in ("physics", "acting", "learning", "bookkeeping"):
            rows.append(figure_row(
                f"training profile: {group} share", p[f"{group}_share"], "of time",
                f"cProfile of {p['episodes']} ep, {p['profiled_s']:.1f} s", None, "—", None,
                f"{p[f'{group}_s']:.1f} s"
                + (f"; task wrapper {p['env_wrapper_share']:.2f}" if group == "bookkeeping"
                   else ""),
            ))  # fmt: skip
    tp = fig.get("throughput") or {}
    for robot, r in (tp.get("runs") or {}).items():
        k = f", K = {r['reward_steps']}" if r["reward_steps"] > 1 else ""
        rows.append(figure_row(
            f"training rpcl {robot}: all control steps per CPU s ({r['episodes']} ep{k})",
            r["cpu_steps_per_s"], "steps/s",
            f"raw 1-copy mj_step per CPU s {r['raw_single_cpu_steps_per_s']:,.0f}/s",
            r["cpu_ratio_to_raw"], f"≥ {THROUGHPUT_TARGET:.0%} of raw",
            r["cpu_ratio_to_raw"] >= THROUGHPUT_TARGET,
            f"{r['learner_steps']:,} learner + {r['demonstrator_steps']:,} demonstrator "
            f"steps; wall {r['steps_per_s']:,.0f}/s = {r['ratio_to_raw']:.2f} of raw wall "
            f"{r['raw_single_steps_per_s']:,.0f}/s (cpu share {r['cpu_share']:.2f})",
        ))  # fmt: skip
        target = PAPER_RUNS.get(robot)
        if target:
            _, paper_e, paper_o, wall_target = target
            budget = f"E = {paper_e}" + (f", K = {paper_o['reward_steps']}" if paper_o else "")
            if r["paper_budget"]:
                physics = r["control_steps"] / r["raw_single_cpu_steps_per_s"]
                rows.append(figure_row(
                    f"training rpcl {robot}: CPU time at the paper's {budget}", r["cpu_time_s"],
                    "s", f"physics alone {physics:.0f} s (the run's steps at the raw rate)",
                    r["cpu_time_s"] / max(physics, 1e-9), f"≤ {wall_target:.0f} s",
                    r["cpu_time_s"] <= wall_target,
                    f"measured; wall {r['wall_time_s']:.0f} s at cpu share {r['cpu_share']:.2f}",
                ))  # fmt: skip
            else:
                rows.append(figure_row(
                    f"training rpcl {robot}: time at the paper's {budget}", None, "s", "—",
                    None, f"≤ {wall_target:.0f} s", None,
                    f"not measured: this run had E = {r['episodes']}, K = {r['reward_steps']}"
                    " (quick mode); the full perf preset runs the paper's budget",
                ))  # fmt: skip
    for task_id, m in (tp.get("mountaincar_eval") or {}).items():
        cpu = m["cpu_time_s"]
        rows.append(figure_row(
            f"eval {task_id}: {m['states']} states, untrained RPCL net (CPU time)", cpu, "s",
            f"gymnasium envs {m['gym_wall_for_states_s']:.1f} s wall (from {m['gym_states']} "
            "states)", m["wall_time_s"] / max(m["gym_wall_for_states_s"], 1e-9),
            f"≤ {MOUNTAINCAR_EVAL_TARGET_S} s", cpu <= MOUNTAINCAR_EVAL_TARGET_S,
            f"CPU time: the dedicated-core estimate; wall {m['wall_time_s']:.2f} s at cpu share "
            f"{m['cpu_share']:.2f}; {m['control_steps']:,} control steps (mean "
            f"{m['mean_length']:.0f}); {m['speedup_vs_gym']:.0f}x gymnasium (wall)",
        ))  # fmt: skip
    for note in tp.get("skipped") or []:
        rows.append(figure_row("throughput", None, "", "—", None, "—", None, note))
    hp = fig.get("hot_path")
    if hp:
        us = hp["us_per_step"]
        for part in ("acting", "task_step", "observe", "run_episode", "compiled_episode"):
            if part not in us:
                continue
            rows.append(figure_row(
                f"hot path: {part} per step", us[part], "µs",
                f"raw 1-copy mj_step {us['raw']:.2f} µs", hp["in_raw_steps"][part], "—", None,
                f"CPU time: {hp['cpu_us_per_step'][part]:.2f} µs = "
                f"{hp['cpu_in_raw_steps'][part]:.2f} raw steps",
            ))  # fmt: skip
    ctl = fig.get("control") or {}
    if ctl.get("mpc"):
        m = ctl["mpc"]
        for which in ("median", "worst"):
            rows.append(figure_row(
                f"drone MPC solve: {which} ({m['solves']} solves)", m[f"{which}_ms"], "ms",
                f"control period {m['control_period_ms']:.0f} ms", m[f"{which}_ratio"],
                f"≤ {MPC_SOLVE_TARGET_MS} ms", m[f"{which}_ms"] <= MPC_SOLVE_TARGET_MS,
                f"p99 {m['p99_ms']:.2f} ms; cpu share {m['cpu_share']:.2f}",
            ))  # fmt: skip
    if ctl.get("walker_gait"):
        w = ctl["walker_gait"]
        for which in ("median", "worst"):
            rows.append(figure_row(
                f"walker gait act(): {which} ({w['steps']} steps)", w[f"{which}_ms"], "ms",
                f"control period {w['control_period_ms']:.0f} ms", w[f"{which}_ratio"],
                "< control period", w[f"{which}_ratio"] < 1.0,
            ))  # fmt: skip
    for note in ctl.get("skipped") or []:
        rows.append(figure_row("control", None, "", "—", None, "—", None, note))
    su = fig.get("suite") or {}
    for name, r in (su.get("runs") or {}).items():
        limit = r.get("speedup_limit_from_cores")
        cores = (f"; cores used {r['cores_used']:.2f} of {r['workers']}"
                 if r.get("cores_used") else "")  # fmt: skip
        rows.append(figure_row(
            f"suite {name}: speed-up vs local-1 ({r['cells']} cells)",
            r.get("speedup_vs_local_1"), "x",
            f"cores the workers got allow {limit:.2f}x" if limit else "ideal: workers",
            r["speedup_vs_local_1"] / limit if limit else None,
            f"≈ {r['workers']} (near-linear)" if r["workers"] > 1 else "—",
            (r.get("speedup_vs_local_1", 0) >= 0.8 * r["workers"]) if r["workers"] > 1 else None,
            f"wall {r['wall_s']:.1f} s; parallel efficiency {r['parallel_efficiency']:.2f}"
            f"{cores}; {r['failed']} failed",
        ))  # fmt: skip
        rows.append(figure_row(
            f"suite {name}: backend overhead per cell", r["overhead_per_cell_s"], "s",
            f"mean cell time {r['sum_cell_s'] / max(1, r['cells']):.1f} s",
            r["overhead_per_cell_s"] / max(1e-9, r["sum_cell_s"] / max(1, r["cells"])), "—",
            None,
            f"in the cell outside training and final evaluation (imports, set-up, snapshot "
            f"evaluations) {r['in_cell_other_per_cell_s']:.1f} s/cell",
        ))  # fmt: skip
    for note in su.get("skipped") or []:
        rows.append(figure_row("suite", None, "", "—", None, "—", None, note))
    mem = fig.get("memory")
    if mem:
        t, w, inv = mem["train"], mem["worker"], mem["inventory"]
        rows.append(figure_row(
            f"memory: training peak RSS ({t['episodes']} ep)", t["vm_hwm_kb"] / 1024, "MiB",
            f"after imports {t['after_imports_kb'] / 1024:.0f} MiB",
            t["vm_hwm_kb"] / t["after_imports_kb"], "—", None,
            f"VmHWM; ru_maxrss {t['ru_maxrss_kb'] / 1024:.0f} MiB also counts the parent's "
            "pages at fork",
        ))  # fmt: skip
        rows.append(figure_row(
            f"memory: suite worker peak RSS ({w['episodes']} ep)", w["worker_hwm_kb"] / 1024,
            "MiB", f"suite process {w['parent_hwm_kb'] / 1024:.0f} MiB",
            w["worker_hwm_kb"] / w["parent_hwm_kb"], "—", None,
            f"VmHWM of the pool worker, polled every {w['poll_interval_s']} s",
        ))  # fmt: skip
        rows.append(figure_row(
            f"inventory N={inv['capacity']}: peak extra while sampling", inv["peak_extra_bytes"],
            "B", f"one trajectory {inv['trajectory_bytes']:,} B",
            inv["peak_extra_in_trajectories"], "< 1 (no copy)",
            inv["identity"] and inv["peak_extra_in_trajectories"] < 1.0,
            f"identity (is) over {inv['samples']} samples: {inv['identity']}; retained "
            f"{inv['retained_extra_bytes']} B",
        ))  # fmt: skip
    for section, err in (fig.get("errors") or {}).items():
        rows.append(figure_row(section, None, "", "—", None, "—", False, f"error: {err}"))
    return rows


def format_table(rows: list[dict[str, Any]], markdown: bool = False) -> str:
    """The perf table of ``rows`` (:func:`build_rows`): Markdown, or plain text for a terminal."""
    head = ["figure", "value", "unit", "limit / reference", "ratio", "target", "met?", "note"]
    body = [
        [r["figure"], _fmt(r["value"]), r["unit"], r["limit"], _fmt(r["ratio"]), r["target"],
         "—" if r["met"] is None else _fmt(bool(r["met"])), r["note"]]
        for r in rows
    ]  # fmt: skip
    return markdown_table(head, body) if markdown else text_table(head, body)


def markdown_report(fig: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """``perf.md``: the machine, the table, the targets missed and the training profile."""
    tr = fig.get("training") or {}
    parts = [
        "# RPCL Bench performance",
        "",
        f"Machine: {fig['machine']['cpu_count']} CPUs, load average at start "
        f"{fig['machine']['load_average_start']}, {fig['machine']['platform']}. "
        f"Mode: {'quick' if fig['quick'] else 'full'}; {fig['wall_time_s']:.0f} s in all.",
        "",
        "Every figure is given with a limit measured in the same run and their ratio; "
        "absolute timings move with the load of the machine.",
        "",
        format_table(rows, markdown=True),
    ]
    missed = [r for r in rows if r["met"] is False]
    if missed:
        parts += ["", "## Targets missed", ""]
        for r in missed:
            parts.append(f"* {r['figure']}: {_fmt(r['value'])} {r['unit']} against {r['target']}"
                         f" ({r['note']})")  # fmt: skip
        if tr.get("profile"):
            p = tr["profile"]
            parts += ["", (
                f"Training: physics (mj_step) is {p['physics_share']:.0%} of the profiled time; "
                f"acting (policy forward and sampling) "
                f"{p['acting_share']:.0%}, learning (torch updates, once per episode) "
                f"{p['learning_share']:.0%}, bookkeeping {p['bookkeeping_share']:.0%} (of which "
                f"the task wrapper around mj_step {p['env_wrapper_share']:.0%}); compiled "
                f"roll-outs {p.get('compiled_rollout_s', 0.0):.1f} s of it, split by estimate. "
                f"One control step costs {tr['us_per_step']:.1f} µs wall against "
                f"{tr['raw_single_us_per_step']:.1f} µs for the raw mj_step."
            )]  # fmt: skip
    if tr.get("profile"):
        p = tr["profile"]
        parts += ["", "## Training profile", "", "How time is attributed:", "",
                  p["attribution"], "",
                  f"cProfile slowed the run {p['slowdown_vs_unprofiled']:.2f}x (per episode).",
                  ""]  # fmt: skip
        top = [[f"`{f['function']}`", f["calls"], f"{f['own_s']:.2f}", f"{f['cum_s']:.2f}"]
               for f in p["top_functions"]]  # fmt: skip
        parts.append(markdown_table(["function", "calls", "own s", "cum s"], top))
    return "\n".join(parts) + "\n"
