"""``rpcl robots``: every registered robot's tasks and demonstrators, ``--check NAME`` (the
plug-in checks on one robot) and ``--new NAME DIR`` (a new robot from the template).

Wiring, like :mod:`rpcl.cli`, which parses its arguments: it imports ``controllers`` for the
demonstrators of each task. Exit codes as ``rpcl``'s: 0, or 2 where a robot has a problem.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

from robots import RobotWarning, robot_classes
from rpcl.files import check_output_file, write_atomic
from rpcl.tables import robots_table


def robot_rows() -> tuple[list[dict[str, Any]], list[str]]:
    """One row per registered task (robot x action variant), and the problems of broken
    robots: those the loader left out (:func:`robots.robot_problems`) and those found
    building them, one message each."""
    from controllers import demonstrators_for
    from robots import model_problems, robot_problems
    from robots.checks import check_task

    rows = []
    errors = [m for messages in robot_problems().values() for m in messages]
    for name, cls in robot_classes(warn=False).items():
        problems = model_problems(name)
        if problems:
            errors.extend(problems)
            continue
        versions = [False, True] if cls.supports_absorbing else [False]
        rewards = [None, *cls.versions]  # the robot's first definition, then its versions
        combos = ((v, r, a) for v in cls.actions for r in rewards for a in versions)
        for variant, reward, absorbing in combos:
            try:
                task = cls(variant)
                if reward is not None:
                    task.use_version(reward)
                problems = check_task(task, batch_size=1, variants=(variant,))
                if problems:
                    errors.extend(p for p in problems if p not in errors)
                    continue
                if absorbing:
                    task.make_absorbing()
                row = task.describe()
            except Exception as exc:  # a broken robot must not hide the others
                message = f"robot {name!r} ({variant}): {' '.join(str(exc).split())}"
                if message not in errors:
                    errors.append(message)
                continue
            row["variant"] = variant
            row["description"] = (
                task.description
                + (f" ({reward}: {cls.versions[reward]})" if reward is not None else "")
                + (" (termination-free: absorbing until the time limit)" if absorbing else "")
            )
            row["state"] = list(task.state_names)
            row["survival"] = task.survival
            row["score_cap"] = task.score_cap
            row["model"] = str(task.model_path) if task.model_path else None
            row["demonstrators"] = demonstrators_for(name, variant)
            rows.append(row)
    return rows, errors


def cmd_robots(args: argparse.Namespace) -> int:
    """``rpcl robots``: every registered robot, task variant, and the demonstrators for it."""
    if args.check is not None:
        return cmd_robots_check(args.check)
    if args.new is not None:
        return cmd_robots_new(*args.new)
    with warnings.catch_warnings():  # the problems are listed below, once each
        warnings.simplefilter("ignore", RobotWarning)
        rows, errors = robot_rows()
    if args.json is not None:
        text = json.dumps(rows, indent=1)
        if args.json == "-":
            print(text)
        else:
            write_atomic(check_output_file(args.json, "--json"), text + "\n")
    else:
        print(robots_table(rows))
    for err in errors:
        print(f"rpcl robots: {err}", file=sys.stderr)
    return 2 if errors else 0


def cmd_robots_check(name: str) -> int:
    """``rpcl robots --check NAME``: every plug-in check on one robot; exit 2 on a problem."""
    from robots import check_robot

    problems = check_robot(name)
    for problem in problems:
        print(f"rpcl robots --check: {problem}", file=sys.stderr)
    if problems:
        return 2
    cls = robot_classes(warn=False)[name]
    print(
        f"robot {name!r}: ok (entry point, attributes, model file, observation size, and "
        f"{len(cls.actions)} action variant(s) stepped, each action component against the "
        f"model's actuators: {', '.join(cls.actions)})"
    )
    return 0


def cmd_robots_new(name: str, directory: str) -> int:
    """``rpcl robots --new NAME DIR``: a new robot's distribution from the template."""
    from robots.scaffold import names, new_robot

    files = new_robot(name, directory)
    package = names(name)["package"]
    print(f"wrote {len(files)} files of robot {name!r} into {directory}:")
    for path in files:
        print(f"  {path}")
    print(
        f"next: pip install -e {directory}; rpcl robots --check {name}; "
        f"pytest {Path(directory) / 'tests'}; then edit {package}/model.xml and task.py"
    )
    return 0
