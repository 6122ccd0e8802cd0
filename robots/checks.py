"""Plug-in checks: a robot from any distribution validated against its MJCF and its spec.

Two levels, both returning one message per problem, each naming the robot, the file to
change and the fix:

* :func:`check_entry_point` — what the loader (:func:`robots.robot_classes`) checks for
  every registered robot before anything uses it, without building it: the entry point
  loads, points at a :class:`~robots.base.Task` subclass that sets every required attribute,
  and the task's ``name`` equals its entry-point name. Clashes between distributions are
  found by the loader itself (:func:`robots.robot_classes`).
* :func:`check_task` — a built task against its model: the model file present in the
  installed distribution, the observation size equal to ``observation_names`` (and to
  ``observation_center`` / ``observation_scale``), the action specs well formed and each
  variant's ``step`` accepting valid actions on a batch. ``load_task`` runs the cheap part on
  every load; ``rpcl robots --check NAME`` runs all of it.

A broken robot is left out with a warning by the loader; it never breaks another robot or
``import rpcl``.
"""

from __future__ import annotations

import fnmatch
import importlib.util
import inspect
import tomllib
from importlib.metadata import EntryPoint
from pathlib import Path
from typing import Any

import numpy as np

from robots.base import ActionSpec, RobotError, Task

# Attributes every Task subclass must set: name -> (what it is, an example).
REQUIRED_ATTRIBUTES: dict[str, tuple[str, str]] = {
    "name": ("the registry name users type", 'name = "acrobot"'),
    "env_name": ("the CamelCase stem of the gymnasium id", 'env_name = "Acrobot"'),
    "observation_names": ("the observed features", 'observation_names = ("theta1", ...)'),
    "state_names": ("the full state, qpos then qvel", 'state_names = ("q1", "q2", "v1", "v2")'),
    "actions": ("the action variants", 'actions = {"continuous": ActionSpec(...)}'),
    "time_limit": ("the episode length in control steps", "time_limit = 500"),
    "survival": ("whether success is lasting to the time limit", "survival = True"),
    "control_period": ("the control period in seconds", "control_period = 0.02"),
}
MUJOCO_ATTRIBUTES: dict[str, tuple[str, str]] = {
    "model_path": ("the MJCF file", 'model_path = Path(__file__).with_name("model.xml")'),
    "frame_skip": ("physics steps per control period", "frame_skip = 2"),
}


def entry_point_file(ep: EntryPoint) -> str:
    """The source file an entry point names (without importing it), or its module name."""
    module = ep.value.partition(":")[0].strip()
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        spec = None
    return str(spec.origin) if spec is not None and spec.origin else module


def distribution_name(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return dist.metadata["Name"] if dist is not None else "an unknown distribution"


def _class_file(cls: type) -> str:
    try:
        return inspect.getfile(cls)
    except (TypeError, OSError):
        return cls.__module__


def check_entry_point(ep: EntryPoint, cls: Any) -> list[str]:
    """Problems of the object an ``rpcl.robots`` entry point loaded (no task is built)."""
    from robots.mujoco_task import MujocoTask

    where = f"robot {ep.name!r} ({entry_point_file(ep)})"
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        return [
            f"{where}: entry point {ep.name} = {ep.value!r} is not a robots.Task subclass; "
            "point it at the task class"
        ]
    file = _class_file(cls)
    where = f"robot {ep.name!r} ({file})"
    problems = []
    required = dict(REQUIRED_ATTRIBUTES)
    if issubclass(cls, MujocoTask):
        required.update(MUJOCO_ATTRIBUTES)
        required.pop("control_period")  # MujocoTask derives it from timestep x frame_skip
    for attr, (meaning, example) in required.items():
        if not hasattr(cls, attr) or getattr(cls, attr) is None:
            problems.append(
                f"{where}: class {cls.__name__} does not set {attr!r} ({meaning}); add it to "
                f"the class, e.g. {example}"
            )
    if problems:
        return problems
    if cls.name != ep.name:
        problems.append(
            f"{where}: {cls.__name__}.name is {cls.name!r} but its entry point is named "
            f"{ep.name!r}; make them equal (set name = {ep.name!r}, or rename the entry point "
            f'in the [project.entry-points."rpcl.robots"] table of {distribution_name(ep)}\'s '
            "pyproject.toml)"
        )
    problems.extend(_check_action_specs(cls, where))
    return problems


def _check_action_specs(cls: type[Task], where: str) -> list[str]:
    actions = cls.actions
    if not isinstance(actions, dict) or not actions:
        return [f"{where}: {cls.__name__}.actions must be a non-empty dict of ActionSpec"]
    problems = []
    for variant, spec in actions.items():
        if not isinstance(spec, ActionSpec):
            problems.append(f"{where}: actions[{variant!r}] is not a robots.ActionSpec")
            continue
        if spec.discrete:
            if spec.n < 1:
                problems.append(f"{where}: actions[{variant!r}] has n = {spec.n} actions")
            continue
        low, high = spec.low or (), spec.high or ()
        if not low or len(low) != len(high):
            problems.append(
                f"{where}: actions[{variant!r}] needs low and high of the same length, one "
                f"entry per action component (got {len(low)} and {len(high)})"
            )
        elif any(lo >= hi for lo, hi in zip(low, high, strict=True)):
            problems.append(f"{where}: actions[{variant!r}] has low >= high")
    return problems


def check_task(
    task: Task, batch_size: int = 2, variants: tuple[str, ...] | None = None
) -> list[str]:
    """Problems of a built task against its model (see the module docstring).

    Parameters
    ----------
    task
        The task.
    batch_size
        Copies of the simulator the variants are stepped on.
    variants
        The action variants to step on valid actions (default: every variant).
    """
    cls = type(task)
    where = f"robot {task.name!r} ({_class_file(cls)})"
    problems = []
    n_obs = len(task.observation_names)
    rng = np.random.default_rng(0)
    try:
        states = task.check_states(task.sample_initial_states(rng, batch_size))
    except Exception as exc:
        return [f"{where}: sample_initial_states(rng, {batch_size}) fails: {exc}"]
    try:
        obs = np.asarray(task.observe(states))
    except Exception as exc:
        return [f"{where}: observe() fails on {batch_size} sampled states: {exc}"]
    if obs.shape != (batch_size, n_obs):
        problems.append(
            f"{where}: observe() returns shape {obs.shape} for {batch_size} states, but "
            f"observation_names has {n_obs} features (observation space Box({n_obs},)); "
            "make observe() return one column per name, or fix observation_names"
        )
    for attr in ("observation_center", "observation_scale"):
        value = getattr(task, attr, None)
        if value is not None and len(value) != n_obs:
            problems.append(
                f"{where}: {attr} has {len(value)} entries, observation_names {n_obs}; "
                "give one per observed feature"
            )
    bounds = getattr(task, "observation_bounds", None)
    if bounds is not None:
        low, high = (np.asarray(b, dtype=float) for b in bounds)
        if low.shape != (n_obs,) or high.shape != (n_obs,) or not np.all(low < high):
            problems.append(
                f"{where}: observation_bounds must be (low, high) with {n_obs} entries each "
                f"and low < high, got shapes {low.shape} and {high.shape}; give one bound "
                "per observed feature"
            )
    model = getattr(task, "model", None)
    nu = getattr(model, "nu", None)
    for variant in cls.actions if variants is None else variants:
        problems.extend(_check_variant_steps(task, variant, batch_size, nu, where))
    return problems


def _check_variant_steps(
    task: Task, variant: str, batch_size: int, nu: int | None, where: str
) -> list[str]:
    try:
        t = task if task.variant == variant else type(task)(variant)
    except Exception as exc:
        return [f"{where}: variant {variant!r} cannot be built: {exc}"]
    spec = t.action_spec
    if spec.discrete:
        batches = [np.arange(batch_size) % spec.n]
    else:
        low, high = np.asarray(spec.low, dtype=float), np.asarray(spec.high, dtype=float)
        batches = [np.tile(low, (batch_size, 1)), np.tile(high, (batch_size, 1))]
    problem = _check_control_width(t, variant, batches[0], batch_size, nu, where)
    if problem:
        return [problem]
    sim = t.make_simulator(batch_size)
    sim.set_state(t.sample_initial_states(np.random.default_rng(1), batch_size))
    for action in batches:
        try:
            act = t.check_action(action, batch_size)
            result = t.step(sim, act)
            shapes = {k: np.shape(getattr(result, k)) for k in ("reward", "score", "failed")}
        except Exception as exc:
            if nu is not None and not spec.discrete and spec.shape[0] != nu:
                return [
                    f"{where}: variant {variant!r}: step() fails on valid actions of shape "
                    f"{np.shape(action)}: its ActionSpec {variant!r} has {spec.shape[0]} "
                    f"components and the model has {nu} actuator(s): give one action "
                    "component per actuator, or map actions to controls in step()/control()"
                ]
            return [
                f"{where}: variant {variant!r}: step() fails on valid actions of shape "
                f"{np.shape(action)}: {type(exc).__name__}: {exc}"
            ]
        bad = [k for k, s in shapes.items() if s != (batch_size,)]
        if bad:
            return [
                f"{where}: variant {variant!r}: step() returns {bad} of shapes "
                f"{[shapes[k] for k in bad]}, expected ({batch_size},) each"
            ]
    return []


def _check_control_width(
    task: Task, variant: str, action: np.ndarray, batch_size: int, nu: int | None, where: str
) -> str | None:
    """A task's ``control(action)`` (where it has one) gives one control per actuator."""
    control = getattr(task, "control", None)
    if nu is None or not callable(control):
        return None
    try:
        ctrl = np.asarray(control(task.check_action(action, batch_size)))
    except Exception as exc:
        return f"{where}: variant {variant!r}: control() fails on valid actions: {exc}"
    if ctrl.shape != (batch_size, nu):
        return (
            f"{where}: variant {variant!r}: control() returns shape {ctrl.shape} for "
            f"{batch_size} actions of ActionSpec {variant!r}, but the model has {nu} "
            f"actuator(s) (expected ({batch_size}, {nu})): return one column per actuator, "
            "or fix the ActionSpec or the MJCF's <actuator>"
        )
    return None


def check_action_effects(
    task: Task, batch_size: int = 2, variants: tuple[str, ...] | None = None
) -> list[str]:
    """Every action makes a difference: for each variant, one control period from the same
    states under different actions must end in different states (each discrete action
    against the first; each continuous component at its upper bound against the middle of
    the box). A model without the actuator a component should drive, or a ``step()`` that
    never applies the action, fails here.
    """
    cls = type(task)
    where = f"robot {task.name!r} ({_class_file(cls)})"
    nu = getattr(getattr(task, "model", None), "nu", None)
    problems = []
    for variant in cls.actions if variants is None else variants:
        t = task if task.variant == variant else type(task)(variant)
        spec = t.action_spec
        if spec.discrete:
            base = np.zeros(batch_size, dtype=np.int64)
            others = {f"action {a}": np.full(batch_size, a) for a in range(1, spec.n)}
        else:
            low, high = np.asarray(spec.low, dtype=float), np.asarray(spec.high, dtype=float)
            base = np.tile((low + high) / 2, (batch_size, 1))
            others = {}
            for i in range(len(low)):
                action = base.copy()
                action[:, i] = high[i]
                others[f"action component {i}"] = action
        states = t.sample_initial_states(np.random.default_rng(2), batch_size)
        sim = t.make_simulator(batch_size)

        reference = _state_after(t, sim, states, base)
        dead = [
            what
            for what, action in others.items()
            if np.array_equal(_state_after(t, sim, states, action), reference)
        ]
        if dead:
            model = f"; the model has {nu} actuator(s)" if nu is not None else ""
            problems.append(
                f"{where}: variant {variant!r}: {', '.join(dead)} changes nothing: one control "
                f"period from the same states ends in the same state{model}; apply every "
                "action component in step() (sim.advance with one control per actuator), or "
                "add the <actuator> it should drive to the MJCF"
            )
    return problems


def _state_after(task: Task, sim: Any, states: np.ndarray, action: np.ndarray) -> np.ndarray:
    """The state one control period after ``states`` under ``action``."""
    sim.set_state(states)
    task.step(sim, task.check_action(action, len(states)))
    return sim.get_state()


def check_model_file(task_cls: type[Task], ep: EntryPoint | None) -> list[str]:
    """The model file of a MuJoCo task is present, and ships with its distribution.

    A regular install lists its files (``RECORD``): a model file missing from it was left out
    of the wheel (``package-data``). An editable install hides that, so the source tree's
    ``pyproject.toml`` is read instead: its setuptools ``package-data`` must match the file.
    """
    path = getattr(task_cls, "model_path", None)
    if path is None:
        return []
    path = Path(path)
    where = f"robot {task_cls.name!r} ({_class_file(task_cls)})"
    pattern = f"*{path.suffix}" if path.suffix else path.name
    fix = f'ship it: in pyproject.toml, [tool.setuptools.package-data] "*" = ["{pattern}"]'
    module_file = Path(_class_file(task_cls)).resolve()
    dist = getattr(ep, "dist", None) if ep is not None else None
    files = list(dist.files or ()) if dist is not None else []
    installed = {Path(str(dist.locate_file(f))).resolve() for f in files} if dist else set()
    if not path.is_file():
        beside = sorted(p.name for p in path.parent.glob(pattern)) if path.parent.is_dir() else []
        if module_file in installed and not beside:
            # A regular install without any such file: the wheel left it out.
            return [f"{where}: model file {path} is missing from the installed package; {fix}"]
        there = f" (that folder has {', '.join(beside)})" if beside else ""
        return [
            f"{where}: model_path {path} does not exist{there}; fix {task_cls.__name__}."
            f"model_path in {module_file.name}, or put the model file there"
        ]
    if module_file.parent not in path.resolve().parents:
        return []  # another package's file (the walker's is dm-control's): not ours to ship
    if module_file in installed:  # a regular install: its RECORD says what it shipped
        if path.resolve() not in installed:
            return [
                f"{where}: model file {path.name} is not part of distribution "
                f"{dist.metadata['Name']!r} as installed; {fix}"
            ]
        return []
    for parent in module_file.parents:  # an editable install: read the source's pyproject
        pyproject = parent / "pyproject.toml"
        if pyproject.is_file():
            return _check_package_data(pyproject, path, where, fix)
    return []


def _check_package_data(pyproject: Path, model: Path, where: str, fix: str) -> list[str]:
    try:
        meta = tomllib.loads(pyproject.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return []
    backend = meta.get("build-system", {}).get("build-backend", "")
    if not backend.startswith("setuptools"):
        return []  # other backends include package files by default
    patterns = [
        p
        for globs in meta.get("tool", {}).get("setuptools", {}).get("package-data", {}).values()
        for p in globs
    ]
    if any(fnmatch.fnmatch(model.name, p.rsplit("/", 1)[-1]) for p in patterns):
        return []
    manifest = pyproject.with_name("MANIFEST.in")
    if manifest.is_file() and model.suffix in manifest.read_text():
        return []
    return [
        f"{where}: {pyproject} does not ship {model.name} in a wheel (an editable install hides "
        f"this); {fix}"
    ]


def raise_problems(problems: list[str]) -> None:
    """Raise the first problem as a :class:`RobotError` (the rest follow on their lines)."""
    if problems:
        raise RobotError("\n".join(problems))
