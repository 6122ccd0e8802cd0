"""The drone's reward-plane peak (benchmarks.robot_figures.reward_plane_peaks) on a reward
whose peak is known: g = -|x - a| - |y - b| + 0.1 z, built from ReLU units."""

from __future__ import annotations

import pytest
import torch

from benchmarks.robot_figures import peak_table, reward_plane_peaks
from robots import load_task
from rpcl.checkpoint import save_checkpoint
from rpcl.config import default_config
from rpcl.networks import RewardNet


def known_peak_checkpoint(path, task, a: float, b: float):
    config = default_config(task.name, reward_hidden=(5,))
    names = list(task.observation_names)
    ix, iy, iz = names.index("x"), names.index("y"), names.index("z")
    net = RewardNet(len(names), config.reward_hidden, config.reward_scale)
    with torch.no_grad():
        first, last = net.net[1], net.net[3]
        first.weight.zero_()
        first.bias.zero_()
        for unit, (i, sign, at) in enumerate(((ix, 1, a), (ix, -1, a), (iy, 1, b), (iy, -1, b))):
            first.weight[unit, i] = sign  # relu(±(x - a)), relu(±(y - b))
            first.bias[unit] = -sign * at
        first.weight[4, iz] = 1.0  # relu(z)
        last.weight[:] = torch.tensor([[-1.0, -1.0, -1.0, -1.0, 0.1]])
        last.bias.zero_()
    state = {"task": task.task_id, "config": config.as_dict(), "reward": net.state_dict()}
    save_checkpoint(path, {"meta": {}, "learner": state})
    return path


def test_the_peak_is_found_where_the_reward_puts_it_even_past_the_figure(tmp_path):
    task = load_task("crazyflie-shaped")
    # 2.5 m past the goal: outside the figure's x range, inside the 3 m flight box
    ckpt = known_peak_checkpoint(tmp_path / "checkpoint.pt", task, a=2.5, b=-0.5)
    peaks = reward_plane_peaks(ckpt, task, heights=(0.01, 0.8))
    for p, z in zip(peaks, (0.01, 0.8), strict=True):
        assert p["z"] == z
        assert p["x"] == pytest.approx(2.5) and p["y"] == pytest.approx(-0.5)
        assert p["distance"] == pytest.approx((2.5**2 + 0.5**2) ** 0.5)
        assert p["g_raw"] == pytest.approx(0.1 * z, abs=1e-6)
    table = peak_table(task, peaks)
    assert "(+2.500, -0.500)" in table and "| no " in table

    near = known_peak_checkpoint(tmp_path / "near.pt", task, a=0.1, b=0.1)
    (p,) = reward_plane_peaks(near, task, heights=(0.01,))
    assert p["distance"] == pytest.approx(0.1 * 2**0.5)
    assert "| yes " in peak_table(task, [p])
