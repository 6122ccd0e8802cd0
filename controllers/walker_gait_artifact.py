"""The walker gait's cached parameters: ``controllers/artifacts/walker_gait.json``.

The artifact holds the optimised SIMBICON parameters with the hash of their inputs
(walker.xml's bytes, the optimisation settings, the controller's parameter names and
version), so a change to any of them makes it stale; rebuild it with
``python -m controllers.walker_gait_search --rebuild``.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Any

from controllers.walker_simbicon import CONTROLLER_VERSION, PARAM_NAMES
from robots import RobotError, Task

ARTIFACT = Path(__file__).with_name("artifacts") / "walker_gait.json"
ARTIFACT_VERSION = 1


DEFAULT_SETTINGS: dict[str, Any] = {
    "seed": 0,
    # (training states, generations, initial step size) per stage; each stage restarts
    # CMA-ES from the previous stage's best. Few states make the first stage cheap while
    # most candidates still fall; more states in the second make the gait robust to the
    # initial perturbation (falls happen in the first seconds, when the gait starts).
    "stages": [[4, 40, 0.15], [16, 40, 0.08]],
    "population": 16,
    "horizon_steps": 300,  # 7.5 s rollouts
    "validation_states": 32,  # final choice between the stages' best and CMA-ES's mean
    "target_speed": 0.8,  # m/s; the requirement is >= 0.5 m/s on average
    "fall_penalty": 10.0,
    "speed_weight": 4.0,
    "effort_weight": 0.2,
}


def inputs_hash(task: Task, settings: dict[str, Any]) -> str:
    """Hash of what the artifact depends on: the MJCF bytes, the settings, the equations."""
    h = hashlib.sha256()
    h.update(Path(task.model_path).read_bytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(json.dumps([PARAM_NAMES, CONTROLLER_VERSION]).encode())
    return h.hexdigest()[:16]


def load_artifact(task: Task, path: Path = ARTIFACT, strict: bool = False) -> dict[str, Any]:
    """Read the cached gait; warn (or, with ``strict``, raise) when its inputs changed."""
    if not path.is_file():
        raise RobotError(
            f"no cached walker gait at {path}; build it with "
            "python -m controllers.walker_gait_search --rebuild"
        )
    art = json.loads(path.read_text())
    if art.get("artifact_version") != ARTIFACT_VERSION or art.get("param_names") != list(
        PARAM_NAMES
    ):
        raise RobotError(f"{path} is from another version of the gait controller; rebuild it")
    expected = inputs_hash(task, DEFAULT_SETTINGS)
    if art["inputs_hash"] != expected:
        msg = (
            f"{path} was optimised for other inputs (hash {art['inputs_hash']}, now {expected}:"
            " walker.xml, the optimisation settings or the controller changed); rebuild it with"
            " python -m controllers.walker_gait_search --rebuild"
        )
        if strict:
            raise RobotError(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    return art
