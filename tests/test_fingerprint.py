"""Training fingerprints: the same seed gives the same numbers, to the last bit.

Each case trains a few short episodes of RPCL on one robot and hashes everything the run
learned and saw: the policy, critic and reward parameters, the margins D, the environment
steps and demonstrations used, and the inventory's trajectories (observations, actions,
end flags, scores). The test compares each hash with the one recorded on this kind of CPU.
Episodes are cut to ``time_limit`` control steps (set on the task instance) to keep the
test short; the code paths are those of full-length training. When and why each hash was
recorded: docs/protocol.md, "Determinism: the training fingerprints".
"""

from __future__ import annotations

import hashlib
import platform
from pathlib import Path

import numpy as np
import pytest
import torch

from robots import load_task
from rpcl.config import default_config
from rpcl.learner import RPCL
from rpcl.sources import OnlineDemonstrations

# (task id, demonstrator, episodes, time limit, config overrides)
CASES = {
    "cartpole": ("cartpole", "lqr-paper", 12, 300, {}),
    "cartpole-continuous": ("cartpole-continuous", "lqr", 8, 200, {}),
    "mountaincar": ("mountaincar", "energy", 6, 250, {}),
    "mountaincar-continuous": ("mountaincar-continuous", "energy", 6, 250, {}),
    "crazyflie": ("crazyflie", "pi", 4, 120, {}),
    "crazyflie-continuous": ("crazyflie-continuous", "pi", 3, 120, {}),
    "walker": ("walker", "gait", 4, 80, {"reward_steps": 2, "reward_rollouts": "sequential"}),
}


def fingerprint(task_id: str, demonstrator: str, episodes: int, limit: int, overrides: dict) -> str:
    """Hash of a short RPCL run: parameters, margins, step counts and inventory."""
    from controllers import load_demonstrator

    task = load_task(task_id)
    task.time_limit = limit  # an instance attribute: shorter episodes, same code
    config = default_config(task.name, episodes=episodes, **overrides)
    source = OnlineDemonstrations(task, load_demonstrator(demonstrator, task), demonstrator)
    learner = RPCL(task, config, source, seed=3)
    learner.train()
    h = hashlib.sha256()
    for module in (learner.policy, learner.critic, learner.reward):
        for name, tensor in module.state_dict().items():
            h.update(name.encode())
            h.update(tensor.detach().to(torch.float64).numpy().tobytes())
    h.update(np.asarray(learner.margins, dtype=np.float64).tobytes())
    h.update(str((learner.env_steps, learner.demonstrations_used)).encode())
    for traj in learner.inventory.items:
        h.update(traj.obs.tobytes())
        h.update(np.asarray(traj.actions, dtype=np.float64).tobytes())
        flags = (bool(traj.failed), bool(traj.reached), bool(traj.truncated))
        h.update(str((*flags, float(traj.score))).encode())  # values, not their NumPy types
    return h.hexdigest()[:16]


def cpu_kind() -> str:
    """The CPU as NumPy and OpenBLAS see it: model name and the vector extensions that pick
    their kernels. The policy's forward pass is a matmul whose order of additions is the
    BLAS kernel's, so the hashes below hold on this kind of CPU only."""
    model, flags = "unknown", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model == "unknown":
                model = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        return platform.processor() or "unknown"
    vector = sorted(flags & {"avx", "avx2", "fma", "avx512f", "avx512bw", "avx512dq", "avx512vl"})
    return f"{model} [{' '.join(vector)}]"


# The hashes per kind of CPU they were recorded on; on another kind the test is skipped, not
# failed: record there (python -m tests.test_fingerprint, from the repository root; run as a
# file, tests/ would come first on sys.path and its folder tests/robots would stand in for
# robots) on unchanged code, add them here, then compare.
EXPECTED_BY_CPU: dict[str, dict[str, str]] = {
    "Intel(R) Xeon(R) Processor [avx avx2 avx512bw avx512dq avx512f avx512vl fma]": {
        "cartpole": "c647eae26d10cd50",
        "cartpole-continuous": "92b13b6085a5785b",
        "crazyflie": "951eb63dca8525bd",
        "crazyflie-continuous": "21b1075085c8920c",
        "mountaincar": "4f0d60fc2a9a7821",
        "mountaincar-continuous": "97a3c3a466d4d1a2",
        "walker": "2942a05972773fd4",
    },
    "AMD EPYC [avx avx2 avx512bw avx512dq avx512f avx512vl fma]": {
        "cartpole": "e0161e7cc4f771b5",
        "cartpole-continuous": "b17c6cac301693bb",
        "crazyflie": "bcc1e4363b1ba450",
        "crazyflie-continuous": "367245472ebc3a81",
        "mountaincar": "e41c2b9243a78d5f",
        "mountaincar-continuous": "e15e22d99aca6fd1",
        "walker": "22f202f6703f6139",
    },
    "AMD EPYC [avx avx2 fma]": {
        "cartpole": "fc6cb671d22b2e2b",
        "cartpole-continuous": "2fe5de5cbe4166e8",
        "crazyflie": "b10bfe1050bd1884",
        "crazyflie-continuous": "54227240a157af6d",
        "mountaincar": "fa673fcae7ce7033",
        "mountaincar-continuous": "eb4132a5f6a20005",
        "walker": "bc1e0e745a79b53d",
    },
}


@pytest.mark.skipif(
    cpu_kind() not in EXPECTED_BY_CPU,
    reason=f"no fingerprints recorded on {cpu_kind()} (recorded: {sorted(EXPECTED_BY_CPU)})",
)
@pytest.mark.parametrize("case", sorted(CASES))
def test_training_fingerprint(case: str) -> None:
    assert fingerprint(*CASES[case]) == EXPECTED_BY_CPU[cpu_kind()][case]


if __name__ == "__main__":  # print the fingerprints (to record them)
    for name in sorted(CASES):
        print(f'    "{name}": "{fingerprint(*CASES[name])}",', flush=True)
