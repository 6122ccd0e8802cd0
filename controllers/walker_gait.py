"""SIMBICON-style walking for the planar walker, with parameters optimised on the model.

The controller is SIMBICON (K. Yin, K. Loken, M. van de Panne, "SIMBICON: Simple Biped
Locomotion Control", ACM SIGGRAPH 2007): a four-state machine per stride pair (for each
stance leg: a timed lift-off state, then a state that lasts until the swing foot strikes),
joint PD control towards per-state targets, the torso's pitch and the swing thigh's angle
controlled in the *world* frame, the stance hip taking the torque that balances the torso,
and the swing hip target corrected by the centre of mass position ``d`` and velocity ``v``
relative to the stance ankle: ``theta_d = theta_d0 + c_d d + c_v v`` (their eq. 1).

What comes from the model (walker.xml through Pinocchio, never typed in):

* a feed-forward term: the static inverse dynamics of the current pose with the stance foot
  as the base, ``tau = g(q) - J_c^T lambda`` with the planar contact wrench ``lambda`` that
  balances the unactuated root rows of the gravity vector (``pin.computeGeneralizedGravity``,
  ``pin.getFrameJacobian``); it holds the swing leg against gravity and carries the body's
  weight through the stance hip and knee, so the PD terms only correct errors;
* the foot heights, ankle positions and centre of mass the state machine and the balance
  feedback read (Pinocchio kinematics, foot capsule geometry from the MJCF);
* joint-limit-bounded target ranges and actuator limits (MJCF joint ranges, gears);
* all targets, gains and feedback coefficients: optimised by CMA-ES (:mod:`controllers.
  walker_cmaes`) on batched MuJoCo rollouts of the same model from training initial states
  (never the evaluation set), for a target speed, survival and low effort. The published
  SIMBICON walking parameters (Yin et al. 2007, Table 1) give the starting point.

The result is cached in ``controllers/artifacts/walker_gait.json`` with the hash of its
inputs (walker.xml bytes, optimisation settings, controller version); rebuild it with
``python -m controllers.walker_gait_search --rebuild``.

The parts: :mod:`controllers.walker_simbicon` (the controller and its parameters),
:mod:`controllers.walker_model` (what it reads from the Pinocchio model),
:mod:`controllers.walker_gait_search` (the CMA-ES optimisation) and
:mod:`controllers.walker_gait_artifact` (the cached parameters); this module is the
demonstrator ``gait`` built from them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Demonstrator
from controllers.walker_gait_artifact import ARTIFACT, load_artifact
from controllers.walker_simbicon import PARAM_NAMES, Simbicon
from robots import Task


class WalkerGait(Demonstrator):
    """SIMBICON walking with CMA-ES-optimised parameters and model feed-forward.

    Parameters
    ----------
    task
        The walker task.
    artifact
        Path of the cached gait (default ``controllers/artifacts/walker_gait.json``).
    strict
        Refuse an artifact whose input hash does not match (default: warn).
    """

    name = "gait"
    robots = ("walker",)
    description = "SIMBICON walking, parameters optimised by CMA-ES on the model"

    def __init__(self, task: Task, artifact: str | Path | None = None, strict: bool = False):
        super().__init__(task)
        self.artifact_path = Path(artifact) if artifact else ARTIFACT
        self.artifact = load_artifact(task, self.artifact_path, strict)
        self.values = np.asarray(self.artifact["params"], dtype=np.float64)
        self.gait = Simbicon(task, self.values)
        self._batch: int | None = None

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        state = np.atleast_2d(state)
        self.gait.reset(state)
        self._batch = len(state)

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        state = np.atleast_2d(np.asarray(state, dtype=np.float64))
        if self._batch != len(state):
            self.reset(observation, state)
        return self.gait.act(state)

    def params(self) -> dict[str, Any]:
        return {
            "artifact": str(self.artifact_path),
            "inputs_hash": self.artifact["inputs_hash"],
            **dict(zip(PARAM_NAMES, self.artifact["params"], strict=True)),
        }
