"""MountainCar's NumPy batch equals gymnasium's own environments, step for step, bit for bit.

Evaluation and training step :class:`MountainCarBatch` (for speed); gymnasium's
``MountainCar-v0`` and ``MountainCarContinuous-v0`` (:class:`GymnasiumMountainCars`) are
the reference. Both are driven from the task's fixed evaluation states with the same
actions: the energy-pumping demonstrator's (which reaches the goal) mixed with random ones
(in the continuous variant also outside ``[-1, 1]``, which gymnasium clips), and every
copy is compared after every step, after the goal too (the raw environments go on).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from controllers import load_demonstrator
from robots import load_task
from robots.mountaincar.task import MountainCarBatch

STEPS = 160


@functools.cache
def _energy(task):
    return load_demonstrator("energy", task)


def _actions(task, obs, rng):
    """The demonstrator's action, replaced by a random one in a third of the rows."""
    demo = np.asarray(_energy(task).act(obs, obs))
    if task.action_spec.discrete:
        random = rng.integers(0, 3, len(obs))
        return np.where(rng.random(len(obs)) < 1 / 3, random, demo)
    random = rng.uniform(-1.5, 1.5, (len(obs), 1))  # gymnasium clips beyond [-1, 1]
    return np.where(rng.random((len(obs), 1)) < 1 / 3, random, demo.reshape(-1, 1))


@pytest.mark.parametrize("task_id", ["mountaincar", "mountaincar-continuous"])
def test_batch_equals_gymnasium_on_the_evaluation_states(task_id):
    task = load_task(task_id)
    s0 = task.evaluation_states()
    batch, reference = task.make_simulator(len(s0)), task.gymnasium_simulator(len(s0))
    assert isinstance(batch, MountainCarBatch)
    batch.set_state(s0)
    reference.set_state(s0)
    assert np.array_equal(batch.get_state(), reference.get_state())
    rng = np.random.default_rng(0)
    goals, wall, top_speed = 0, 0, 0
    for t in range(STEPS):
        action = _actions(task, batch.get_state(), rng)
        reward, terminated = batch.step(action)
        ref_reward, ref_terminated = reference.step(action)
        assert np.array_equal(batch.get_state(), reference.get_state()), f"state, step {t}"
        assert np.array_equal(terminated, ref_terminated), f"termination, step {t}"
        assert np.array_equal(reward, ref_reward), f"reward, step {t}"
        goals += int(terminated.sum())
        state = batch.get_state()
        wall += int((state[:, 0] == float(batch.dtype(task.min_position))).sum())
        top_speed += int((np.abs(state[:, 1]) == float(batch.dtype(task.max_speed))).sum())
    # Every branch of gymnasium's step was taken: the goal, the left wall, the speed limit.
    assert goals > 0 and wall > 0 and top_speed > 0, (goals, wall, top_speed)


@pytest.mark.parametrize("task_id", ["mountaincar", "mountaincar-continuous"])
def test_one_copy_path_equals_gymnasium(task_id):
    """B = 1 runs gymnasium's scalar arithmetic: the same states as the reference."""
    task = load_task(task_id)
    rng = np.random.default_rng(1)
    for s0 in task.evaluation_states(4):
        one, reference = task.make_simulator(1), task.gymnasium_simulator(1)
        one.set_state(s0[None])
        reference.set_state(s0[None])
        for t in range(STEPS):
            action = _actions(task, one.get_state(), rng)
            out, ref = one.step(action), reference.step(action)
            assert np.array_equal(one.get_state(), reference.get_state()), f"step {t}"
            assert np.array_equal(out[0], ref[0]) and np.array_equal(out[1], ref[1])


def test_batch_holds_rows_that_are_set_back():
    """``set_state(rows=...)`` (the evaluation freezes ended episodes) touches those rows only."""
    task = load_task("mountaincar-continuous")
    sim = task.make_simulator(3)
    s0 = task.evaluation_states(3)
    sim.set_state(s0)
    sim.step(np.ones((3, 1)))
    moved = sim.get_state()
    sim.set_state(s0, rows=np.array([False, True, False]))
    after = sim.get_state()
    assert np.array_equal(after[[0, 2]], moved[[0, 2]])
    assert np.allclose(after[1], s0[1], atol=1e-7) and not np.array_equal(after[1], moved[1])
