"""The drone's inner loop written out for speed: the same control law as the batch, and a
one-copy path that computes exactly what the batch computes."""

from __future__ import annotations

import numpy as np
import pytest

from robots import load_task


def _reference_rotor_thrusts(task, v_ref, quat, vel, omega):
    """The inner loop as first written (matmul, einsum, np.cross, np.linalg.norm)."""
    q = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )
    acc = task.velocity_gain * (v_ref - vel)
    a_max = task.gravity * np.tan(task.max_tilt_command)
    horiz = np.linalg.norm(acc[:, :2], axis=1, keepdims=True)
    acc[:, :2] *= np.minimum(1.0, a_max / np.maximum(horiz, 1e-12))
    force = task.mass * (acc + np.array([0.0, 0.0, task.gravity]))
    force[:, 2] = np.maximum(force[:, 2], 0.1 * task.mass * task.gravity)
    z_des = force / np.linalg.norm(force, axis=1, keepdims=True)
    thrust = np.einsum("bi,bi->b", force, R[:, :, 2])
    y_des = np.cross(z_des, np.array([1.0, 0.0, 0.0]))
    y_des /= np.linalg.norm(y_des, axis=1, keepdims=True)
    x_des = np.cross(y_des, z_des)
    R_des = np.stack([x_des, y_des, z_des], axis=2)
    E = np.einsum("bji,bjk->bik", R_des, R)
    E = 0.5 * (E - np.swapaxes(E, 1, 2))
    e_R = np.stack([E[:, 2, 1], E[:, 0, 2], E[:, 1, 0]], axis=1)
    wn, zeta = task.attitude_frequency, task.attitude_damping
    ang_acc = -(wn**2) * e_R - 2 * zeta * wn * omega
    J = task.inertia
    torque = ang_acc @ J.T + np.cross(omega, omega @ J.T)
    wrench = np.concatenate([thrust[:, None], torque], axis=1)
    return np.clip(wrench @ task.unmix.T, task.thrust_low, task.thrust_high)


def _random_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    v_ref = rng.uniform(-0.5, 0.5, (n, 3))
    quat = rng.normal(size=(n, 4)) * [1.0, 0.2, 0.2, 0.2] + [3.0, 0, 0, 0]  # mostly upright
    vel = rng.uniform(-1.0, 1.0, (n, 3))
    omega = rng.uniform(-3.0, 3.0, (n, 3))
    return v_ref, quat, vel, omega


def test_written_out_inner_loop_is_the_same_control_law():
    """Only the order of additions changed: agreement to rounding on random states."""
    task = load_task("crazyflie")
    args = _random_inputs(5000)
    new = task.rotor_thrusts(*args)
    old = _reference_rotor_thrusts(task, *[a.copy() for a in args])
    assert np.allclose(new, old, rtol=1e-12, atol=1e-15)
    saturated = (old <= task.thrust_low) | (old >= task.thrust_high)
    assert saturated.any() and not saturated.all()  # both branches of the clamp are tested


@pytest.mark.parametrize("batch", [1, 7])
def test_rotor_thrusts_rowwise_independent_of_the_batch(batch):
    """Row i of a batch is the one-row result, bit for bit (no cross-row reductions)."""
    task = load_task("crazyflie")
    args = _random_inputs(batch, seed=1)
    together = task.rotor_thrusts(*args)
    for i in range(batch):
        alone = task.rotor_thrusts(*[a[i : i + 1] for a in args])
        assert np.array_equal(alone, together[i : i + 1])


class _ClimbThenDrop:
    """Rotor-level policy: climb for 30 steps, then cut to 30 % and fall to the floor."""

    def reset(self, observation, state):
        self.t = 0

    def act(self, observation, state):
        self.t += 1
        return np.full((len(observation), 4), 0.62 if self.t <= 30 else 0.3)


@pytest.mark.parametrize("task_id", ["crazyflie", "crazyflie-continuous", "crazyflie-thrust"])
def test_compiled_one_copy_period_equals_the_numpy_loop(task_id, monkeypatch):
    """Whole episodes (take-off, flight, touchdown) through the compiled one-copy period and
    through the NumPy loop: the same states, scores and outcomes, bit for bit."""
    from controllers import load_demonstrator
    from rpcl.evaluation import rollout

    task = load_task(task_id)
    policy = _ClimbThenDrop() if task_id == "crazyflie-thrust" else load_demonstrator("pi", task)
    s0 = task.sample_initial_states(task.training_rng(4), 2)
    runs = {}
    for compiled in (False, True):
        monkeypatch.setattr(type(task), "compiled", compiled)
        runs[compiled] = [rollout(task, policy, s[None], record=True) for s in s0]
    for slow, fast in zip(runs[False], runs[True], strict=True):
        assert np.array_equal(slow.trajectories[0], fast.trajectories[0])
        assert np.array_equal(slow.scores, fast.scores)
        assert (slow.success, slow.failed) == (fast.success, fast.failed)
    ended = [r.lengths[0] < task.time_limit for r in runs[True]]
    assert all(ended), "the episodes must end on the floor (the contact branch)"


def test_compiled_one_copy_step_results_equal_the_numpy_loop(monkeypatch):
    """Step by step, the reward (and flags) of the compiled path are the loop's."""
    task = load_task("crazyflie")
    s0 = task.sample_initial_states(task.training_rng(5), 1)
    actions = np.random.default_rng(0).choice([0, 1, 3, 5, 5, 5, 6], size=150)
    results = {}
    for compiled in (False, True):
        monkeypatch.setattr(type(task), "compiled", compiled)
        sim = task.make_simulator(1)
        sim.set_state(s0)
        results[compiled] = [task.step(sim, np.array([a])) for a in actions]
    for slow, fast in zip(results[False], results[True], strict=True):
        for field in ("reward", "score", "failed", "reached"):
            assert np.array_equal(getattr(slow, field), getattr(fast, field)), field


def test_contact_bounds_bound_every_floor_contact():
    """At any attitude, with the body origin where :func:`fast.may_touch` says no geom can
    touch the floor (just above the bound), MuJoCo finds no contact (so the kernels may skip
    the contact check there); standing pressed into the floor may touch, and so does every
    geom's bound; hovering level 2 cm up may not."""
    import mujoco

    from robots.crazyflie import fast

    task = load_task("crazyflie")
    feet = task.contact_bounds
    model = task.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(300):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        z = np.max(feet[:, 3] - feet[:, :3] @ R.reshape(3, 3)[2]) + 1e-9  # lowest safe
        assert not fast.may_touch(z, *q, feet)
        assert fast.may_touch(z - 2e-9, *q, feet)
        data.qpos[:] = [0.0, 0.0, z, *q]
        mujoco.mj_forward(model, data)
        assert data.ncon == 0
    standing = task.sample_initial_states(task.training_rng(0), 1)[0]  # feet on the floor
    data.qpos[:] = standing[:7] - [0.0, 0.0, 1e-3, 0.0, 0.0, 0.0, 0.0]  # pressed 1 mm in
    mujoco.mj_forward(model, data)
    assert data.ncon > 0 and fast.may_touch(data.qpos[2], *data.qpos[3:7], feet)
    assert not fast.may_touch(0.02, 1.0, 0.0, 0.0, 0.0, feet)


def _varied_batch_run(task, B: int, steps: int) -> list[tuple[np.ndarray, ...]]:
    """A batch stepped from varied states: half on the floor, half in the air (tilted,
    moving), random actions (climbs, descents, rotor cuts), a third of the copies re-set every
    60 steps as :class:`rpcl.vec_env.TaskVecEnv` resets them. Every record after each step."""
    rng = np.random.default_rng(0)
    s0 = task.sample_initial_states(task.training_rng(0), B)
    air = np.arange(B) >= B // 2
    s0[air, 2] = rng.uniform(0.0, 1.0, air.sum())
    q = rng.normal(size=(air.sum(), 4)) * [1.0, 0.3, 0.3, 0.3] + [2.0, 0.0, 0.0, 0.0]
    s0[air, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    s0[air, 7:] = rng.uniform(-1.0, 1.0, (air.sum(), 6))
    sim = task.make_simulator(B)
    sim.set_state(s0)
    records = []
    for t in range(steps):
        if task.action_spec.discrete:
            a = rng.choice([0, 1, 3, 5, 5, 6, 6, 6], size=B)
        elif task.variant == "thrust":
            a = rng.uniform(0.2, 0.8, (B, 4)) if t % 60 < 30 else rng.uniform(0.0, 0.6, (B, 4))
        else:
            a = rng.uniform(-0.5, 0.5, (B, 3))
        r = task.step(sim, a)
        records.append((sim.get_state(), sim.airborne.copy(), sim.data.xfrc_applied.copy(),
                        r.reward, r.failed, r.reached))  # fmt: skip
        if t % 60 == 59:
            rows = np.arange(B) % 3 == 0
            state = sim.get_state()
            state[rows] = task.sample_initial_states(task.training_rng(t), B)[rows]
            sim.set_state(state, rows=rows)
    return records


@pytest.mark.parametrize("task_id", ["crazyflie", "crazyflie-continuous", "crazyflie-thrust"])
def test_compiled_batch_period_equals_the_numpy_loop(task_id, monkeypatch):
    """The compiled batch control period (fast.batch_kernel) and the NumPy loop of
    Crazyflie.step: the same states, take-off flags, body forces, rewards and outcomes, bit
    for bit, over a few hundred steps from varied states with crashes and re-sets, and over
    whole episodes of a batch that takes off and lands."""
    from controllers import load_demonstrator
    from rpcl.evaluation import rollout

    task = load_task(task_id)
    policy = _ClimbThenDrop() if task_id == "crazyflie-thrust" else load_demonstrator("pi", task)
    s0 = task.sample_initial_states(task.training_rng(4), 3)
    varied, episodes = {}, {}
    for compiled in (False, True):
        monkeypatch.setattr(type(task), "compiled", compiled)
        varied[compiled] = _varied_batch_run(task, B=6, steps=240)
        episodes[compiled] = rollout(task, policy, s0, record=True)
    for slow, fast in zip(varied[False], varied[True], strict=True):
        for a, b in zip(slow, fast, strict=True):
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8))  # -0.0 and NaN too
    assert any(r[4].any() for r in varied[True])  # crashes
    slow, fast = episodes[False], episodes[True]
    for field in ("trajectories", "rewards"):
        for a, b in zip(getattr(slow, field), getattr(fast, field), strict=True):
            assert np.array_equal(a, b)
    assert np.array_equal(slow.scores, fast.scores)
    assert np.array_equal(slow.success, fast.success) and np.array_equal(slow.failed, fast.failed)
    assert (fast.lengths < task.time_limit).all(), "the episodes must end on the floor"
    if task_id != "crazyflie-thrust":
        assert fast.success.all()  # landings inside the circle
