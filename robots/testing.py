"""Tests any registered robot passes, for a robot's own distribution to run on itself.

A robot shipped in its own distribution tests itself with the harness's checks without
editing the harness's tests::

    # tests/test_my_robot.py of the distribution that ships robot "acrobot"
    from robots import testing

    def test_acrobot(tmp_path):
        testing.check_robot_passes("acrobot", evaluation_hash="0123456789abcdef",
                                   tmp_path=tmp_path)

or one check at a time: :func:`check_plugin` (``rpcl robots --check``), :func:`check_engines_agree`
(MuJoCo against Pinocchio), :func:`check_gym_env` (gymnasium's ``check_env`` on every
variant), :func:`check_evaluation_hash` (the fixed evaluation set, pinned) and
:func:`check_bad_mjcf` (broken copies of the MJCF raise a clear :class:`~robots.RobotError`).
Each raises ``AssertionError`` with a message saying what is wrong.

:func:`temporary_distribution` makes a robot package visible as an installed distribution
for the duration of a test (its entry points written into a ``.dist-info`` on ``sys.path``),
which is how the harness's own tests plug in a double pendulum defined outside ``robots/``.
"""

from __future__ import annotations

import contextlib
import re
import shutil
import sys
import tomllib
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robots import ABSORBING_SUFFIX, RobotError, Task, check_robot, load_task, robot_classes

__all__ = [
    "check_bad_mjcf",
    "check_engines_agree",
    "check_evaluation_hash",
    "check_gym_env",
    "check_plugin",
    "check_robot_passes",
    "temporary_distribution",
]


def check_plugin(name: str) -> None:
    """Every plug-in check of ``rpcl robots --check NAME`` passes."""
    problems = check_robot(name)
    assert not problems, "\n".join(problems)


def check_engines_agree(task: Task, n_states: int = 20, rtol: float = 1e-9) -> None:
    """MuJoCo and the Pinocchio model of the same MJCF agree at sampled states.

    Compared at initial states and random perturbations of them: the mass matrix
    (``mj_fullM`` against ``pin.crba``), the bias forces (``qfrc_bias`` against
    ``pin.rnea(q, v, 0)``), gravity (against ``pin.computeGeneralizedGravity``), and the
    forward dynamics under a random control (``qacc`` against ``pin.aba`` with MuJoCo's
    actuator and passive forces) where no constraint (contact, joint limit) is active.
    Hinge and slide joints only (``nq == nv``); a free or ball joint changes the velocity
    convention (see ``tests/robots/test_crazyflie.py`` for a free-flyer).
    """
    import pinocchio as pin

    model = getattr(task, "model", None)
    assert isinstance(model, mujoco.MjModel), f"{task.name}: not a MuJoCo robot"
    assert model.nq == model.nv, f"{task.name}: check_engines_agree handles nq == nv models"
    pmodel = task.pinocchio_model()
    assert pmodel is not None, f"{task.name}: pinocchio_model() returned None"
    assert (pmodel.nq, pmodel.nv) == (model.nq, model.nv), (
        f"{task.name}: Pinocchio has nq={pmodel.nq}, nv={pmodel.nv}; MuJoCo {model.nq}, {model.nv}"
    )
    pdata = pmodel.createData()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    states = task.sample_initial_states(rng, n_states)
    states = states + rng.normal(0.0, 0.1, states.shape)
    nq, nv = model.nq, model.nv
    for state in states:
        q, v = state[:nq], state[nq:]
        data.qpos[:], data.qvel[:] = q, v
        data.ctrl[:] = rng.uniform(-1, 1, model.nu)
        mujoco.mj_forward(model, data)
        M = np.zeros((nv, nv))
        mujoco.mj_fullM(model, data, M)
        Mp = np.array(pin.crba(pmodel, pdata, q))
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        scale = max(1.0, np.abs(M).max())
        _close(Mp, M, rtol * scale, f"{task.name}: mass matrix")
        bias = np.array(pin.rnea(pmodel, pdata, q, v, np.zeros(nv)))
        _close(bias, data.qfrc_bias, rtol * max(1.0, np.abs(bias).max()), f"{task.name}: bias")
        grav = np.array(pin.computeGeneralizedGravity(pmodel, pdata, q))
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        _close(grav, data.qfrc_bias, rtol * max(1.0, np.abs(grav).max()), f"{task.name}: gravity")
        data.qvel[:] = v
        mujoco.mj_forward(model, data)
        if data.nefc == 0:
            tau = data.qfrc_actuator + data.qfrc_passive
            acc = np.array(pin.aba(pmodel, pdata, q, v, tau))
            tol = 1e-7 * max(1.0, np.abs(acc).max())
            _close(acc, data.qacc, tol, f"{task.name}: forward dynamics")


def _close(actual: np.ndarray, expected: np.ndarray, atol: float, what: str) -> None:
    err = float(np.max(np.abs(np.asarray(actual) - np.asarray(expected)), initial=0.0))
    assert err <= atol, f"{what}: Pinocchio and MuJoCo differ by {err:.3g} (tolerance {atol:.3g})"


def check_gym_env(name: str) -> None:
    """gymnasium's ``check_env``, with its defaults, passes on every variant's environment
    (``rpcl/<Env>-v0`` and its termination-free version, made by ``gymnasium.make``), and so
    does stable-baselines3's where it is installed.

    The render check is gymnasium's own: each mode the environment lists in its metadata is
    made and drawn, and an environment lists only the modes that work here (``"human"``
    where a display exists; ``"rgb_array"`` where a GL backend or the task's own renderer
    does), so the check passes headless and draws where it can.
    """
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from rpcl.envs import register_envs

    register_envs()
    cls = robot_classes()[name]
    default = next(iter(cls.actions))
    for variant in cls.actions:
        task_id = name if variant == default else f"{name}-{variant}"
        ids = [task_id, *([task_id + ABSORBING_SUFFIX] if cls.supports_absorbing else [])]
        for env_id in (load_task(i).gym_id for i in ids):
            env = gym.make(env_id)
            try:
                with warnings.catch_warnings():
                    if getattr(cls, "observation_bounds", None) is None:
                        # The task states no bounds: the observation space is unbounded
                        # by design (robots/README.md, "Observation bounds").
                        warnings.filterwarnings("ignore", message=".*observation space m.*infinity")
                    check_env(env.unwrapped)
                    _check_sb3(env.unwrapped)
            finally:
                env.close()


def _check_sb3(env: Any) -> None:
    """stable-baselines3's ``check_env`` (without its advice), where it is installed."""
    try:
        from stable_baselines3.common.env_checker import check_env
    except ImportError:
        return
    check_env(env, warn=False)


def check_evaluation_hash(name: str, expected: str | None = None) -> str:
    """The fixed evaluation set is deterministic, valid, and (given ``expected``) pinned.

    Returns the hash, so that a new robot's test can print it once and pin it.
    """
    first = robot_classes()[name]().evaluation_hash()
    again = robot_classes()[name]()
    assert again.evaluation_hash() == first, f"{name}: the evaluation set is not deterministic"
    again.check_states(again.evaluation_states())
    train = again.sample_initial_states(again.training_rng(0), 10)
    assert not np.isin(train, again.evaluation_states()).all(axis=1).any(), (
        f"{name}: training draws repeat evaluation states"
    )
    if expected is not None:
        assert first == expected, (
            f"{name}: evaluation_hash() is {first}, pinned {expected}: the initial-state "
            "distribution or its seed changed, which breaks the pairing with stored results"
        )
    return first


def check_bad_mjcf(name: str, tmp_path: Path) -> None:
    """Broken copies of the robot's MJCF raise a :class:`RobotError` naming the problem:
    a malformed file, a missing file, and (for each required joint or actuator) the model
    without it."""
    cls = robot_classes()[name]
    source = Path(cls.model_path)
    tmp_path = Path(tmp_path)
    text = source.read_text()
    cases: dict[str, tuple[str, str]] = {
        "malformed": (text[: len(text) // 2], "malformed MJCF|does not compile"),
    }
    for joint in getattr(cls, "required_joints", ()):
        edited = _without(text, "joint", joint)
        if edited is not None:
            cases[f"no joint {joint}"] = (edited, "lacks joint|expects a state|compile")
    for actuator in getattr(cls, "required_actuators", ()):
        edited = _without(text, "motor|general|position|velocity", actuator)
        if edited is not None:
            cases[f"no actuator {actuator}"] = (edited, f"lacks actuator {actuator!r}")
    for case, (xml, pattern) in cases.items():
        slug = re.sub(r"\W+", "_", case)
        path = tmp_path / f"{name}-{slug}.xml"
        path.write_text(xml)
        try:
            cls(model_path=path)
        except RobotError as exc:
            assert re.search(pattern, str(exc)), f"{name}, {case}: unclear error {exc}"
        else:
            raise AssertionError(f"{name}, {case}: a broken MJCF was accepted")
    try:
        cls(model_path=tmp_path / "missing.xml")
    except RobotError as exc:
        assert "not found" in str(exc), f"{name}, missing file: unclear error {exc}"
    else:
        raise AssertionError(f"{name}: a missing MJCF was accepted")


def _without(text: str, tags: str, name: str) -> str | None:
    """``text`` with the element ``<tag name="name" .../>`` removed (self-closing only)."""
    pattern = rf'<(?:{tags})\b[^>]*\bname="{re.escape(name)}"[^>]*/>'
    edited, n = re.subn(pattern, "", text, count=1)
    return edited if n else None


def check_robot_passes(
    name: str, tmp_path: Path, evaluation_hash: str | None = None, gym: bool = True
) -> str:
    """Every check above on robot ``name``; returns its evaluation hash."""
    check_plugin(name)
    task = load_task(name)
    if isinstance(getattr(task, "model", None), mujoco.MjModel) and task.model.nq == task.model.nv:
        check_engines_agree(task)
    if gym:
        check_gym_env(name)
    if getattr(type(task), "model_path", None) is not None:
        check_bad_mjcf(name, tmp_path)
    return check_evaluation_hash(name, evaluation_hash)


@contextlib.contextmanager
def temporary_distribution(
    source: Path, site: Path, entry_points: dict[str, dict[str, str]] | None = None
) -> Iterator[Path]:
    """Make the project at ``source`` look installed while the ``with`` block runs.

    Its packages are found on ``sys.path`` (``source`` itself), and a ``<name>.dist-info``
    holding the entry points of ``source/pyproject.toml`` (or ``entry_points``, group ->
    name -> ``"module:attr"``) is written into ``site`` and put on ``sys.path`` too, so
    :func:`importlib.metadata.entry_points` lists them as it would after ``pip install``.
    Modules imported from ``source`` are forgotten on exit.

    Yields
    ------
    Path
        The ``.dist-info`` directory.
    """
    source, site = Path(source).resolve(), Path(site).resolve()
    project: dict[str, Any] = {}
    pyproject = source / "pyproject.toml"
    if pyproject.is_file():
        project = tomllib.loads(pyproject.read_text()).get("project", {})
    dist_name = project.get("name", source.name)
    version = project.get("version", "0")
    groups = entry_points if entry_points is not None else project.get("entry-points", {})
    info = site / f"{re.sub(r'[-.]+', '_', dist_name)}-{version}.dist-info"
    if info.exists():
        shutil.rmtree(info)
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {dist_name}\nVersion: {version}\n"
    )
    lines = []
    for group, eps in groups.items():
        lines.append(f"[{group}]")
        lines.extend(f"{k} = {v}" for k, v in eps.items())
        lines.append("")
    (info / "entry_points.txt").write_text("\n".join(lines))
    added = [p for p in (str(source), str(site)) if p not in sys.path]
    sys.path[:0] = added
    before = set(sys.modules)
    gym_before = _gym_ids()
    try:
        yield info
    finally:
        for p in added:
            sys.path.remove(p)
        for module in set(sys.modules) - before:
            origin = getattr(sys.modules[module], "__file__", None) or ""
            if origin.startswith(str(source)):
                del sys.modules[module]
        _forget_gym_ids(gym_before)


def _gym_ids() -> set[str]:
    try:
        import gymnasium as gym
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return set()
    return set(gym.registry)


def _forget_gym_ids(before: set[str]) -> None:
    """Unregister the gymnasium ids registered since ``before`` (the plug-in's robots)."""
    import gymnasium as gym

    for env_id in _gym_ids() - before:
        del gym.registry[env_id]
