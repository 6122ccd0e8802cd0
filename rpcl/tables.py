"""What the ``rpcl`` command prints: the robots table and the evaluation summary.

Plain text, aligned columns; the data comes from :func:`rpcl.robot_commands.robot_rows` and
:class:`rpcl.evaluation.EvaluationResult`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from robots import Task
from rpcl.evaluation import EvaluationResult

ROBOTS_HEADERS = (
    "task",
    "gym id",
    "observation",
    "action",
    "period",
    "limit",
    "score",
    "demonstrators",
)


def format_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Left-aligned columns under a header and a rule of dashes."""
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    for r in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return "\n".join(lines)


def short_list(names: Sequence[str], width: int = 40) -> str:
    """``a, b, c`` if it fits in ``width`` characters, else ``N: a, b, …``."""
    text = ", ".join(names)
    if len(text) <= width:
        return text
    return f"{len(names)}: {', '.join(names[:2])}, …"


def robots_table(rows: Sequence[dict[str, Any]]) -> str:
    """The table of ``rpcl robots``: one line per task (robot x variant)."""
    table = [
        [
            r["task"],
            r["gym_id"],
            short_list(r["observation"]),
            r["action"],
            f"{r['control_period_s']:g} s",
            str(r["time_limit"]),
            f"{r['score']} ({'higher' if r['higher_is_better'] else 'lower'} is better)",
            ", ".join(r["demonstrators"]) or "-",
        ]
        for r in rows
    ]
    return format_table(ROBOTS_HEADERS, table)


def evaluation_summary(
    task: Task, policy: str, result: EvaluationResult, wall_time_s: float, video_s: float = 0.0
) -> str:
    """The lines ``rpcl eval`` prints. ``wall_time_s`` is all the command's work (loading,
    evaluation, videos); the evaluation's own time and the videos' are beside it."""
    s = result.summary()
    better = "higher" if task.higher_is_better else "lower"
    parts = [f"evaluation {s['wall_time_s']:.2f} s"]
    if video_s:
        parts.append(f"videos {video_s:.2f} s")
    lines = [
        f"robot           {task.task_id} ({task.gym_id})",
        f"policy          {policy}",
        f"episodes        {s['n_episodes']} of the fixed set, hash {s['initial_states']}",
        f"score           {s['score_mean']:.2f} ± {s['score_std']:.2f}  ({task.score_name}, "
        f"{better} is better)",
        f"median          {s['score_median']:.2f}",
        f"min / max       {np.min(result.scores):.2f} / {np.max(result.scores):.2f}",
        f"success rate    {100 * s['success_rate']:.1f} %",
        f"wall time       {wall_time_s:.2f} s  ({', '.join(parts)}; {s['env_steps']} env steps)",
    ]
    return "\n".join(lines)
