"""Robot models and their tasks, found through the ``rpcl.robots`` entry-point group.

>>> from robots import load_task
>>> task = load_task("cartpole")            # default (discrete) variant
>>> task = load_task("cartpole-continuous")  # robot name and variant
"""

from __future__ import annotations

import os
import sys
import warnings

# Headless rendering: without a display, MuJoCo's default GLFW backend cannot open a context,
# while EGL renders off-screen. MuJoCo reads MUJOCO_GL when it is first imported, hence here,
# before any robot module imports mujoco; a value the user set is kept.
if sys.platform.startswith("linux") and not (
    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ.setdefault("MUJOCO_GL", "egl")
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from robots.base import (
    ABSORBING_SUFFIX,
    EVALUATION_SIZE,
    ActionSpec,
    RobotError,
    RobotWarning,
    Simulator,
    StepResult,
    Task,
    states_hash,
)

ENTRY_POINT_GROUP = "rpcl.robots"
OWN_DISTRIBUTION = "rpcl-bench"  # the distribution whose robots win a name clash

__all__ = [
    "ABSORBING_SUFFIX",
    "ENTRY_POINT_GROUP",
    "EVALUATION_SIZE",
    "ActionSpec",
    "RobotError",
    "RobotWarning",
    "Simulator",
    "StepResult",
    "Task",
    "check_robot",
    "is_absorbing",
    "load_task",
    "model_problems",
    "robot_classes",
    "robot_problems",
    "split_task_id",
    "states_hash",
    "task_ids",
]


def _dist_name(ep: EntryPoint) -> str:
    from robots.checks import distribution_name

    return distribution_name(ep)


# Entry points already loaded and checked: (name, value, distribution) -> class or problems.
_LOADED: dict[tuple[str, str, str], type[Task] | list[str]] = {}


def _load_checked(ep: EntryPoint) -> type[Task] | list[str]:
    from robots.checks import check_entry_point, entry_point_file

    key = (ep.name, ep.value, _dist_name(ep))
    if key not in _LOADED:
        try:
            cls = ep.load()
        except Exception as exc:
            _LOADED[key] = [
                f"robot {ep.name!r} ({entry_point_file(ep)}) cannot be loaded: "
                f"{type(exc).__name__}: {exc}; fix that module, or the entry point "
                f"{ep.name} = {ep.value!r} of {_dist_name(ep)}"
            ]
        else:
            problems = check_entry_point(ep, cls)
            _LOADED[key] = problems if problems else cls
    return _LOADED[key]


def robot_problems() -> dict[str, list[str]]:
    """Registered robots that are left out, with why: name -> one message per problem.

    Every message names the robot, the file to change and the fix (see
    :mod:`robots.checks`). Two distributions registering one name is a clash: the robot of
    this project (``rpcl-bench``) is kept, and a clash between two others keeps neither.
    """
    return _scan()[1]


def _scan() -> tuple[dict[str, type[Task]], dict[str, list[str]]]:
    by_name: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        by_name.setdefault(ep.name, []).append(ep)
    found: dict[str, type[Task]] = {}
    problems: dict[str, list[str]] = {}
    for name, eps in by_name.items():
        if len(eps) > 1:
            dists = [_dist_name(ep) for ep in eps]
            own = [ep for ep in eps if _dist_name(ep) == OWN_DISTRIBUTION]
            listed = " and ".join(f"{d!r} ({ep.value})" for d, ep in zip(dists, eps, strict=True))
            keep = f"the robot of {OWN_DISTRIBUTION!r} is kept" if own else "neither is loaded"
            problems.setdefault(name, []).append(
                f"robot {name!r} is registered by both {listed}: {keep}; rename the entry point "
                'of the newcomer in its pyproject.toml ([project.entry-points."rpcl.robots"])'
            )
            if not own:
                continue
            eps = own[:1]
        loaded = _load_checked(eps[0])
        if isinstance(loaded, list):
            problems.setdefault(name, []).extend(loaded)
        else:
            found[name] = loaded
    return dict(sorted(found.items())), problems


def robot_classes(warn: bool = True) -> dict[str, type[Task]]:
    """Every registered robot that loads and passes the plug-in checks: name -> Task subclass,
    from all installed distributions. A broken or clashing entry point is left out, so that
    one bad plug-in does not hide the others, with a :class:`RobotWarning` per problem
    (unless ``warn`` is false; :func:`robot_problems` lists them)."""
    found, problems = _scan()
    if warn:
        _warn(problems)
    return found


# Python's "default" warning action shows a message once per registry: once per process.
_WARNED: dict = {}


def _warn(problems: dict[str, list[str]]) -> None:
    """One :class:`RobotWarning` per problem, on one line (no source line: the message
    names the plug-in's file), once per process."""
    for messages in problems.values():
        for message in messages:
            warnings.warn_explicit(
                message, RobotWarning, "rpcl.robots", 0, module="robots", registry=_WARNED
            )


def split_task_id(task_id: str) -> tuple[str, str | None]:
    """``"cartpole-continuous"`` -> ``("cartpole", "continuous")``; unknown names raise, and a
    robot the plug-in checks left out raises their messages.

    The termination-free suffix (``-absorbing``) is not part of the answer: see
    :func:`is_absorbing`.
    """
    classes, problems = _scan()
    _warn(problems)
    return _split(task_id, classes, problems)


def _split(
    task_id: str, classes: dict[str, type[Task]], problems: dict[str, list[str]]
) -> tuple[str, str | None]:
    task_id = _version(task_id, classes)[0]
    if task_id in classes:
        return task_id, None
    name, _, variant = task_id.rpartition("-")
    if name in classes and variant in classes[name].actions:
        return name, variant
    for candidate in (task_id, name):
        if candidate in problems and candidate not in classes:
            raise RobotError("\n".join(problems[candidate]))
    ids = _task_ids(classes)
    raise RobotError(f"unknown robot {task_id!r}; registered tasks: {', '.join(ids)}")


def _version(task_id: str, classes: dict[str, type[Task]]) -> tuple[str, str | None]:
    """``"crazyflie-continuous-shaped-absorbing"`` -> ``("crazyflie-continuous", "shaped")``:
    the id without its version and ``-absorbing`` suffixes, and the version (``None``: the
    robot's first definition)."""
    base = task_id.removesuffix(ABSORBING_SUFFIX)
    head, _, last = base.rpartition("-")
    for name, cls in classes.items():
        if last in cls.versions and (head == name or head.startswith(f"{name}-")):
            return head, last
    return base, None


def is_absorbing(task_id: str) -> bool:
    """Whether ``task_id`` names a termination-free version (``robot[-variant]-absorbing``)."""
    return task_id.endswith(ABSORBING_SUFFIX)


def task_ids() -> list[str]:
    """All ``robot``, ``robot-variant`` (and ``...-absorbing``) names users can type."""
    return _task_ids(robot_classes())


def _task_ids(classes: dict[str, type[Task]]) -> list[str]:
    ids = []
    for name, cls in classes.items():
        variants = list(cls.actions)
        base = [name, *(f"{name}-{v}" for v in variants[1:])]
        base += [f"{b}-{version}" for version in cls.versions for b in base]
        ids.extend(base)
        if getattr(cls, "supports_absorbing", False):
            ids.extend(b + ABSORBING_SUFFIX for b in base)
    return ids


def load_task(task_id: str, **kwargs) -> Task:
    """Build the task named ``robot[-variant][-version][-absorbing]`` and
    check it against its model (observation size, its variant's ``step`` on valid actions;
    :func:`robots.checks.check_task`). A robot the plug-in checks left out raises their
    messages."""
    from robots.checks import check_task, raise_problems

    classes, problems = _scan()
    name, variant = _split(task_id, classes, problems)
    model_path = getattr(classes[name], "model_path", None)
    if "model_path" not in kwargs and model_path is not None and not Path(model_path).is_file():
        raise_problems(model_problems(name))
    task = classes[name](variant, **kwargs)
    version = _version(task_id, classes)[1]
    if version is not None:
        task.use_version(version)
    raise_problems(check_task(task, batch_size=1, variants=(task.variant,)))
    if is_absorbing(task_id):
        try:
            task.make_absorbing()
        except RobotError as exc:
            raise RobotError(f"{task_id!r}: {exc}") from exc
    return task


def model_problems(name: str) -> list[str]:
    """Problems of registered robot ``name``'s model file: missing (a typo in
    ``model_path``, or left out of the installed package) or not shipped by its
    distribution (:func:`robots.checks.check_model_file`). Empty: the file is fine."""
    from robots.checks import check_model_file

    return check_model_file(_scan()[0][name], _entry_point(name))


def _entry_point(name: str) -> EntryPoint | None:
    """The entry point robot ``name`` was loaded from (this project's in a clash)."""
    eps = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    own = [ep for ep in eps if _dist_name(ep) == OWN_DISTRIBUTION]
    return (own or eps or [None])[0]


def check_robot(name: str) -> list[str]:
    """Every plug-in check on robot ``name`` (``rpcl robots --check NAME``): the entry point,
    clashes, the model file in the installed distribution, and every variant built and stepped
    on a batch of two. Returns one message per problem (empty: the robot is fine)."""
    from robots.checks import check_action_effects, check_task

    problems = list(robot_problems().get(name, []))
    classes = robot_classes(warn=False)
    if name not in classes:
        if not problems:
            raise RobotError(f"unknown robot {name!r}; registered robots: {', '.join(classes)}")
        return problems
    cls = classes[name]
    problems.extend(model_problems(name))
    if problems:
        return problems
    try:
        task = cls()
    except Exception as exc:
        return [f"robot {name!r}: cannot be built: {exc}"]
    problems = check_task(task, batch_size=2, variants=tuple(cls.actions))
    return problems or check_action_effects(task, variants=tuple(cls.actions))
