"""The one-copy step and observation (``Task.step_one``, ``Task.observe_one``) that training
roll-outs use give exactly what the batch code (``Task.step``, ``Task.observe``) gives."""

from __future__ import annotations

import numpy as np
import pytest

from robots import Task, load_task


def _reference_step(task, sim, action):
    """``step`` through the batch code: a batch of two identical copies where the task has
    a one-copy shortcut inside ``step`` itself (cart-pole), else ``step`` on the one copy."""
    r = task.step(sim, np.concatenate([action, action]) if sim.batch_size == 2 else action)
    return float(r.reward[0]), float(r.score[0]), bool(r.failed[0]), bool(r.reached[0])


def _actions(task, n, rng, beyond=1.0):
    """``n`` random actions; continuous ones up to ``beyond`` times the bounds."""
    spec = task.action_spec
    if spec.discrete:
        return [rng.integers(0, spec.n, 1) for _ in range(n)]
    low, high = np.asarray(spec.low) * beyond, np.asarray(spec.high) * beyond
    return [rng.uniform(low, high, (1, *spec.shape)) for _ in range(n)]


@pytest.mark.parametrize(
    "task_id",
    ["cartpole", "cartpole-continuous", "mountaincar", "mountaincar-continuous", "walker"],
)
def test_step_one_and_observe_one_equal_the_batch_code(task_id):
    task = load_task(task_id)
    assert type(task).step_one is not Task.step_one  # the task has its own shortcut
    rng = np.random.default_rng(0)
    batch_of_two = task.name == "cartpole"
    steps = 0
    for s0 in task.sample_initial_states(task.training_rng(0), 3):
        one = task.make_simulator(1)
        ref = task.make_simulator(2 if batch_of_two else 1)
        one.set_state(s0[None])
        ref.set_state(np.stack([s0, s0]) if batch_of_two else s0[None])
        for a in _actions(task, 120, rng):
            got = task.step_one(one, a)
            want = _reference_step(task, ref, a)
            assert got == want and all(type(g) is type(w) for g, w in zip(got, want, strict=True))
            obs = task.observe_one(one)
            assert obs.shape == (1, task.observation_dim) and obs.dtype == np.float64
            assert np.array_equal(obs, task.observe(ref.get_state())[:1])
            steps += 1
            if got[2] or got[3]:
                break
    assert steps > 20


@pytest.mark.parametrize(
    "task_id", ["cartpole", "cartpole-continuous", "mountaincar", "mountaincar-continuous"]
)
def test_one_copy_kernel_equals_step_one_and_observe_one(task_id):
    """The compiled step (``Task.one_copy_kernel``, rpcl.fast's episodes) is
    ``step_one`` then ``observe_one``, bit for bit."""
    pytest.importorskip("numba")
    task = load_task(task_id)
    rng = np.random.default_rng(1)
    steps = 0
    for s0 in task.sample_initial_states(task.training_rng(1), 3):
        one, ref = task.make_simulator(1), task.make_simulator(1)
        one.set_state(s0[None])
        ref.set_state(s0[None])
        step, args = task.one_copy_kernel(one)
        obs = np.empty(task.observation_dim)
        for a in _actions(task, 200, rng, beyond=1.3):  # the force is clipped in the step
            got = step(args, float(a.item()), obs)
            want = task.step_one(ref, a)
            assert got == want
            assert np.array_equal(obs, task.observe_one(ref)[0])
            assert np.array_equal(one.get_state(), ref.get_state())
            steps += 1
            if got[2] or got[3]:
                break
    assert steps > 20


def test_tasks_without_a_compiled_step_say_so():
    for task_id in ("walker", "crazyflie"):  # the drone compiles inside step_one instead
        task = load_task(task_id)
        assert task.one_copy_kernel(task.make_simulator(1)) is None
    for task_id in ("mountaincar", "mountaincar-continuous"):  # a batch never has one
        task = load_task(task_id)
        assert task.one_copy_kernel(task.make_simulator(2)) is None
