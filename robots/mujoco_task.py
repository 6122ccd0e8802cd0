"""MuJoCo robots: model loading with validation, and the replicated-model batch simulator.

A batch of ``B`` copies is simulated as *one* ``MjModel`` holding ``B`` independent copies
of the robot (built with MuJoCo's model-editing API, ``MjSpec.attach``). One ``mj_step``
then advances every copy without Python overhead per copy; the state of copy ``i`` is the
``i``-th block of ``qpos``/``qvel``. Copies of a robot with contacts are spaced apart by the
task's ``copy_spacing`` so that they never touch each other.
"""

from __future__ import annotations

from functools import cached_property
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
        raise RobotError(f"malformed MJCF {path}: {exc}") from exc


def compile_spec(spec: mujoco.MjSpec, origin: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise RobotError(f"MJCF {origin} does not compile: {exc}") from exc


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


_REPLICAS: dict[tuple[type, str, int], mujoco.MjModel] = {}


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

    def advance(self, ctrl: np.ndarray, nstep: int) -> None:
        """Hold ``ctrl`` (shape ``(B, nu)``) for ``nstep`` physics steps."""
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
        key = (type(self), str(self.model_path), batch_size)
        if key not in _REPLICAS:  # compiling 1000 copies takes ~0.3 s: do it once per process
            spec = replicate(self.load_spec(), batch_size, self.copy_spacing)
            _REPLICAS[key] = compile_spec(spec, f"{self.model_path} x{batch_size}")
        sim = MujocoSimulator(_REPLICAS[key], self.model, batch_size)
        sim.offset[:] = self.copy_offsets(batch_size)
        return sim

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
