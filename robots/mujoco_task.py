"""MuJoCo robots: model loading with validation, and the replicated-model batch simulator.

A batch of ``B`` copies is simulated as *one* ``MjModel`` holding ``B`` independent copies
of the robot (built with MuJoCo's model-editing API, ``MjSpec.attach``). One ``mj_step``
then advances every copy without Python overhead per copy; the state of copy ``i`` is the
``i``-th block of ``qpos``/``qvel``. Copies of a robot with contacts are spaced apart by the
task's ``copy_spacing`` so that they never touch each other.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from functools import cache, cached_property
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

from robots.base import RobotError, Simulator, Task


def load_spec(path: str | Path) -> mujoco.MjSpec:
    """Parse an MJCF file, turning MuJoCo's parse errors into a :class:`RobotError`."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise RobotError(f"malformed MJCF {path}: {one_line(exc)}") from exc


def one_line(exc: BaseException) -> str:
    """MuJoCo's message of an error, on one line (its XML errors span several)."""
    return " ".join(str(exc).split())


def load_scene(scene: Path, model: str | Path, include_name: str = "model.xml") -> mujoco.MjSpec:
    """Parse a scene file that includes the robot's file by name (MuJoCo Menagerie's
    ``scene.xml``), with the robot read from ``model`` (another file than the shipped one
    where a task is built with ``model_path=...``).

    Raises
    ------
    RobotError
        ``model`` is missing, or the scene with it does not parse.
    """
    model = Path(model)
    if not model.is_file():
        raise RobotError(f"MJCF file not found: {model}")
    try:
        return mujoco.MjSpec.from_string(
            Path(scene).read_text(), include={include_name: model.read_bytes()}
        )
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise RobotError(
            f"malformed MJCF {model} (in {Path(scene).name}): {one_line(exc)}"
        ) from exc


def compile_spec(spec: mujoco.MjSpec, origin: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise RobotError(f"MJCF {origin} does not compile: {one_line(exc)}") from exc


def replicate(spec: mujoco.MjSpec, copies: int, spacing: tuple[float, float, float]) -> Any:
    """Return a spec holding ``copies`` copies of ``spec``, copy ``i`` offset by ``i * spacing``.

    Built by repeated doubling (``O(log copies)`` attach calls); the copies' joints come out
    in order, so copy ``i`` owns the ``i``-th block of ``qpos``.
    """
    if copies < 1:
        raise RobotError(f"a batch needs at least one copy, got {copies}")
    base = spec.copy()
    base.copy_during_attach = True
    blocks = [(base, 1)]  # (spec holding 2**k copies, 2**k)
    while blocks[-1][1] * 2 <= copies:
        block, size = blocks[-1]
        doubled = block.copy()
        doubled.copy_during_attach = True
        frame = doubled.worldbody.add_frame(pos=[size * s for s in spacing])
        doubled.attach(block.copy(), prefix=f"b{size}_", frame=frame)
        blocks.append((doubled, size * 2))
    result, placed = None, 0
    for block, size in reversed(blocks):
        if placed + size > copies:
            continue
        if result is None:
            result = block.copy()
            result.copy_during_attach = True
        else:
            frame = result.worldbody.add_frame(pos=[placed * s for s in spacing])
            result.attach(block.copy(), prefix=f"p{placed}_", frame=frame)
        placed += size
    assert placed == copies
    return result


def replicate_on_one_floor(
    scene: mujoco.MjSpec,
    robot: mujoco.MjSpec,
    copies: int,
    spacing: tuple[float, float, float],
    prefix: str = "copy_",
) -> mujoco.MjSpec:
    """``copies`` robots over one floor: the ``scene``'s own robot and ``copies - 1`` copies
    of the floorless ``robot``, copy ``i`` offset by ``i * spacing``.

    One floor, not one per copy: a MuJoCo plane is infinite for collision, so ``B`` floors
    would give every foot ``B`` contacts, multiplying the ground reaction and the solver's
    work. The copies are attached to the scene rather than floors deleted from a replicated
    spec: ``MjSpec.delete`` costs time linear in the spec's size (half an hour for 999
    floors of 1000 walkers).

    Parameters
    ----------
    scene
        The world with one robot, its floor, options and defaults (edited in place).
    robot
        The robot alone, as it is to be copied.
    copies
        Robots in the result, at least one.
    spacing
        Offset between neighbouring copies (m).
    prefix
        Prefix of the attached copies' element names.

    Returns
    -------
    mujoco.MjSpec
        ``scene``, holding the copies in order: copy ``i`` owns the ``i``-th block of
        ``qpos``.
    """
    if copies > 1:
        scene.copy_during_attach = True
        scene.attach(
            replicate(robot, copies - 1, spacing),
            prefix=prefix,
            frame=scene.worldbody.add_frame(pos=list(spacing)),
        )
    return scene


def joint_addresses(model: mujoco.MjModel, joint: str) -> tuple[slice, slice]:
    """Where joint ``joint`` lives: its slice of ``qpos`` and of ``qvel`` (MuJoCo's
    ``jnt_qposadr`` and ``jnt_dofadr``, by name). A task's state is ``(qpos, qvel)``: the
    joint's velocities are there at ``nq`` plus the ``qvel`` slice.

    Raises
    ------
    RobotError
        The model has no joint of that name.
    """
    try:
        j = model.joint(joint).id
    except KeyError:
        raise RobotError(f"the model has no joint {joint!r}") from None
    width = {
        int(mujoco.mjtJoint.mjJNT_FREE): (7, 6),
        int(mujoco.mjtJoint.mjJNT_BALL): (4, 3),
    }.get(int(model.jnt_type[j]), (1, 1))
    q, v = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
    return slice(q, q + width[0]), slice(v, v + width[1])


_COMPILED: dict[tuple[Any, ...], mujoco.MjModel] = {}


def compiled_once(
    key: tuple[Any, ...], build: Callable[[], mujoco.MjSpec], origin: str
) -> mujoco.MjModel:
    """The model of spec ``build()``, compiled once per process and ``key``.

    Compiling 1000 copies of a robot takes ~0.3 s (the drone's 2 s): every batch simulator
    of the same task, model file and size shares one compiled model.

    Parameters
    ----------
    key
        What identifies the model: e.g. ``(task class, model file, batch size)``.
    build
        Makes the spec (called only on the first request of ``key``).
    origin
        Where the spec comes from, for the message of a spec that does not compile.
    """
    if key not in _COMPILED:
        _COMPILED[key] = compile_spec(build(), origin)
    return _COMPILED[key]


@cache
def c_mj_step() -> Any:
    """MuJoCo's C ``mj_step(const mjModel*, mjData*)`` from the library the bindings load,
    for compiled (numba) one-copy kernels.

    The pointers are declared as 64-bit integers (the ``_address`` of the bindings'
    structs): numba passes those to C, and the calling convention is that of pointers.
    One call is one physics step; ``mujoco.mj_step(m, d, n)`` is ``n`` such calls.

    Raises
    ------
    ImportError
        No ``libmujoco.so`` beside the bindings.
    """
    libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    if not libs:
        raise ImportError("libmujoco.so not found beside the mujoco bindings")
    fn = ctypes.CDLL(str(libs[0])).mj_step
    fn.argtypes = [ctypes.c_uint64, ctypes.c_uint64]
    fn.restype = None
    return fn


class MujocoSimulator(Simulator):
    """``B`` copies of a MuJoCo robot in one model. State = ``(qpos, qvel)`` per copy."""

    def __init__(self, model: mujoco.MjModel, single: mujoco.MjModel, batch_size: int):
        self.model = model
        self.data = mujoco.MjData(model)
        self.batch_size = batch_size
        self.nq, self.nv, self.nu = single.nq, single.nv, single.nu
        if model.nq != batch_size * self.nq or model.nu != batch_size * self.nu:
            raise RobotError("replicated model does not hold the expected number of copies")
        # Views: writing into them writes into MjData.
        self.qpos = self.data.qpos.reshape(batch_size, self.nq)
        self.qvel = self.data.qvel.reshape(batch_size, self.nv)
        self.ctrl = self.data.ctrl.reshape(batch_size, self.nu)
        self.offset = np.zeros((batch_size, self.nq))  # per-copy world offset of free joints

    def get_state(self) -> np.ndarray:
        # Subtracting a zero offset leaves every value as it is (x - 0.0 == x, -0.0 included)
        # and costs less than testing the offset first.
        return np.concatenate((self.qpos - self.offset, self.qvel), axis=1)

    def set_state(self, state: np.ndarray, rows: np.ndarray | None = None) -> None:
        if rows is None:
            self.qpos[:] = state[:, : self.nq] + self.offset
            self.qvel[:] = state[:, self.nq :]
            self.data.act[:] = 0.0
            self.data.time = 0.0
            mujoco.mj_forward(self.model, self.data)
        else:
            # Freezing a few rows mid-batch: the next mj_step recomputes everything derived
            # from qpos/qvel, so a full mj_forward over every copy here would be wasted.
            self.qpos[rows] = state[rows, : self.nq] + self.offset[rows]
            self.qvel[rows] = state[rows, self.nq :]

    def advance(self, ctrl: np.ndarray | float, nstep: int) -> None:
        """Hold ``ctrl`` for ``nstep`` physics steps: one control per copy and actuator,
        shape ``(B, nu)`` (a number for one copy of a one-actuator robot).

        Raises
        ------
        RobotError
            ``ctrl`` has another shape. NumPy would broadcast it (a ``(B, 1)`` action into
            two actuators, or into none), silently driving the robot with the wrong controls.
        """
        shape = np.shape(ctrl)
        if shape != self.ctrl.shape and not (shape == () and self.ctrl.size == 1):
            raise RobotError(
                f"a control of shape {shape} for {self.batch_size} copies of a model with "
                f"{self.nu} actuator(s): expected shape ({self.batch_size}, {self.nu}), one "
                "column per actuator; map the action to one control per actuator in the "
                "task's step() (its ActionSpec has one entry per action component), or add "
                "the missing <actuator> to the MJCF"
            )
        self.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data, nstep)


class MujocoTask(Task):
    """A task over an MJCF model. Subclasses name the joints and actuators they rely on."""

    model_path: ClassVar[Path]
    frame_skip: ClassVar[int]
    required_joints: ClassVar[tuple[str, ...]] = ()
    required_actuators: ClassVar[tuple[str, ...]] = ()
    # Offset between copies of a batch; non-zero where copies could touch (contacts).
    copy_spacing: ClassVar[tuple[float, float, float]] = (0.0, 0.0, 0.0)

    def __init__(self, variant: str | None = None, model_path: str | Path | None = None):
        super().__init__(variant)
        if model_path is not None:
            self.model_path = Path(model_path)  # type: ignore[misc]
        self.model = self._load_and_validate()

    def load_spec(self) -> mujoco.MjSpec:
        """The robot's MJCF as an ``MjSpec``; override to edit the model in code."""
        return load_spec(self.model_path)

    def _load_and_validate(self) -> mujoco.MjModel:
        model = compile_spec(self.load_spec(), str(self.model_path))
        joints = [model.joint(i).name for i in range(model.njnt)]
        actuators = [model.actuator(i).name for i in range(model.nu)]
        for joint in self.required_joints:
            if joint not in joints:
                raise RobotError(
                    f"MJCF {self.model_path} lacks joint {joint!r} that task {self.name!r} "
                    f"needs (it has {joints})"
                )
        for act in self.required_actuators:
            if act not in actuators:
                raise RobotError(
                    f"MJCF {self.model_path} lacks actuator {act!r} that task {self.name!r} "
                    f"needs (it has {actuators})"
                )
        if model.nq + model.nv != self.state_dim:
            raise RobotError(
                f"MJCF {self.model_path} has nq={model.nq}, nv={model.nv} but task "
                f"{self.name!r} expects a state of {self.state_dim} components {self.state_names}"
            )
        return model

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @cached_property
    def control_period(self) -> float:  # type: ignore[override]
        return self.timestep * self.frame_skip

    def make_simulator(self, batch_size: int) -> MujocoSimulator:
        if batch_size == 1:
            return MujocoSimulator(self.model, self.model, 1)
        sim = MujocoSimulator(self.batch_model(batch_size), self.model, batch_size)
        sim.offset[:] = self.copy_offsets(batch_size)
        return sim

    def batch_model(self, batch_size: int) -> mujoco.MjModel:
        """The compiled model of :meth:`batch_spec` (:func:`compiled_once`)."""
        return compiled_once(
            (type(self), str(self.model_path), batch_size),
            lambda: self.batch_spec(batch_size),
            f"{self.model_path} x{batch_size}",
        )

    def batch_spec(self, batch_size: int) -> mujoco.MjSpec:
        """``batch_size`` copies of the robot in one spec (:func:`replicate`); a robot on a
        floor overrides it with :func:`replicate_on_one_floor`."""
        return replicate(self.load_spec(), batch_size, self.copy_spacing)

    def copy_offsets(self, batch_size: int) -> np.ndarray:
        """Per-copy offset added to ``qpos`` (non-zero for free joints of spaced copies)."""
        return np.zeros((batch_size, self.model.nq))

    def pinocchio_model(self) -> Any:
        """The Pinocchio model of the same MJCF, with the MJCF's gravity.

        ``pin.buildModelFromMJCF`` does not read ``<option gravity>`` (Pinocchio keeps its
        default of -9.81 m/s²), so the gravity of the compiled MuJoCo model is copied over.
        """
        import pinocchio as pin

        model = pin.buildModelFromMJCF(str(self.model_path))
        model.gravity = pin.Motion(np.array(self.model.opt.gravity), np.zeros(3))
        return model
