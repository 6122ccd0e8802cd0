"""The Crazyflie robot: its model in both engines, open-loop hover, batching, the landing task."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import RobotError, load_task
from robots.crazyflie.attitude import quat_to_rot
from robots.crazyflie.task import Crazyflie


@pytest.fixture(scope="module")
def task() -> Crazyflie:
    return Crazyflie()


def random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random MuJoCo states: position, unit quaternion (w, x, y, z), velocities."""
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return np.concatenate(
        [rng.uniform(-1, 1, (n, 3)), quat, rng.normal(0, 1, (n, 3)), rng.normal(0, 5, (n, 3))],
        axis=1,
    )


def run(task: Crazyflie, states: np.ndarray, actions: np.ndarray, steps: int):
    """Hold one batch of actions for ``steps`` control periods; return the simulator."""
    sim = task.make_simulator(len(states))
    sim.set_state(states)
    for _ in range(steps):
        task.step(sim, actions)
    return sim


# -- the model ------------------------------------------------------------------------------
def test_physical_constants_come_from_the_mjcf(task: Crazyflie) -> None:
    """Datasheet values (README.md) as both engines read them."""
    assert task.mass == pytest.approx(0.027)
    assert np.diag(task.inertia) == pytest.approx([2.3951e-5, 2.3951e-5, 3.2347e-5])
    m = task.model
    sites = m.site_pos[m.actuator_trnid[:, 0]]
    assert np.abs(sites[:, :2]) == pytest.approx(np.full((4, 2), 0.028))
    assert np.hypot(sites[:, 0], sites[:, 1]) == pytest.approx(np.full(4, 0.0397), abs=2e-4)
    # Yaw reaction per newton of thrust: km / kf, with opposite signs on the two diagonals.
    ratio = m.actuator_gear[:, 5] / m.actuator_gear[:, 2]
    assert np.abs(ratio) == pytest.approx(np.full(4, 7.94e-12 / 3.16e-10), rel=1e-4)
    assert ratio.sum() == pytest.approx(0.0)
    # Thrust-to-weight 2.25: maximum total thrust 0.596 N.
    weight = task.mass * task.gravity
    assert m.actuator_ctrlrange[:, 1].sum() / weight == pytest.approx(2.25, rel=1e-4)
    assert m.actuator_ctrlrange[:, 0] == pytest.approx(np.zeros(4))


def pinocchio_coordinates(state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pinocchio ``q``, ``v`` and the map ``T`` with ``v_pin = T v_mj`` of one MuJoCo state.

    MuJoCo's free joint: quaternion (w, x, y, z), linear velocity in the world frame, angular
    velocity in the body frame. Pinocchio's free flyer: quaternion (x, y, z, w), both
    velocities in the body frame. Hence ``T = diag(Rᵀ, I)``.
    """
    qw, qx, qy, qz = state[3:7]
    q = np.array([*state[:3], qx, qy, qz, qw])
    R = quat_to_rot(state[None, 3:7])[0]
    T = np.eye(6)
    T[:3, :3] = R.T
    return q, T @ state[7:13], T


def test_two_engines_agree_at_random_states(task: Crazyflie) -> None:
    """Mass matrix, bias forces and gravity of MuJoCo and Pinocchio agree to round-off.

    Both engines evaluate the same rigid body exactly (no approximation in either), so any
    difference above floating-point round-off — 1e-9 relative to the largest entry — is a
    convention error (quaternion order, velocity frames), not a modelling one.

    With ``v_pin = T v_mj``: ``M_mj = Tᵀ M_pin T`` and, since ``a_pin = T a_mj + Ṫ v_mj``,
    ``b_mj = Tᵀ rnea(q, v_pin, Ṫ v_mj)`` with ``Ṫ = diag(-[ω]× Rᵀ, 0)``.
    """
    model = task.pinocchio_model()
    data = model.createData()
    m = task.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for state in random_states(rng, 20):
        d.qpos[:], d.qvel[:] = state[:7], state[7:]
        mujoco.mj_forward(m, d)
        M_mj = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, M_mj)  # MuJoCo 4 signature (m, d, dst)
        q, v, T = pinocchio_coordinates(state)
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert np.allclose(M_mj, T.T @ M_pin @ T, rtol=0, atol=1e-9 * np.abs(M_mj).max())
        omega = state[10:13]
        R = T[:3, :3].T
        T_dot = np.zeros((6, 6))
        T_dot[:3, :3] = -pin.skew(omega) @ R.T
        bias = T.T @ pin.rnea(model, data, q, v, T_dot @ state[7:])
        assert np.allclose(d.qfrc_bias, bias, rtol=0, atol=1e-9 * np.abs(bias).max())
        gravity = T.T @ pin.computeGeneralizedGravity(model, data, q)
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        assert np.allclose(d.qfrc_bias, gravity, rtol=0, atol=1e-12)
        assert gravity[2] == pytest.approx(task.mass * task.gravity)


def test_open_loop_hover_at_the_predicted_thrust() -> None:
    """Each rotor at m·g/4 (m, g from the Pinocchio model) holds the drone still.

    Tolerance: 1 µm after 1 s. A thrust error of 0.1 % would drift 0.5 · 0.001 g · (1 s)² ≈
    5 mm, and a rotor-position or yaw-sign error would tip or spin it: either fails.
    """
    task = Crazyflie("thrust")
    model = task.pinocchio_model()
    weight = model.inertias[1].mass * -model.gravity.linear[2]
    low, high = task.model.actuator_ctrlrange.T
    command = (weight / 4 - low) / (high - low)
    state = task.sample_initial_states(np.random.default_rng(1), 1)
    state[0, 2] = 0.5  # in the air, far from the floor
    steps = round(1.0 / task.control_period)
    sim = run(task, state, command[None, :], steps)
    end = sim.get_state()[0]
    assert np.linalg.norm(end[:3] - state[0, :3]) < 1e-6
    assert np.linalg.norm(end[7:]) < 1e-6
    # Control: 1 % more thrust must climb measurably (the test can fail).
    sim = run(task, state, (1.01 * command)[None, :], steps)
    assert sim.get_state()[0, 2] - 0.5 > 1e-3


# -- batching ----------------------------------------------------------------------------------
def test_batched_copies_match_a_single_copy(task: Crazyflie) -> None:
    """B copies from the same state (take-off from the floor, flight, landing contact) evolve
    exactly as one copy: offsets are removed from the state, copies do not interact."""
    B = 5
    sim = task.make_simulator(B)
    assert np.allclose(
        task.model.qpos0 + sim.offset, sim.model.qpos0.reshape(B, -1), rtol=0, atol=1e-12
    )
    assert (sim.model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE).sum() == 1  # one floor
    assert sim.model.opt.timestep == task.model.opt.timestep
    assert sim.model.opt.integrator == task.model.opt.integrator
    assert np.array_equal(sim.model.opt.gravity, task.model.opt.gravity)
    state = task.evaluation_states(1)
    single = task.make_simulator(1)
    sim.set_state(np.repeat(state, B, axis=0))
    single.set_state(state)
    plan = [5] * 30 + [1] * 20 + [6] * 60  # up, forward, down to touchdown and a rest
    for a in plan:
        rb = task.step(sim, np.full(B, a))
        r1 = task.step(single, np.array([a]))
        assert np.array_equal(rb.failed, np.repeat(r1.failed, B))
    batched, alone = sim.get_state(), single.get_state()
    assert alone[0, 2] < 0.01  # it did come down to the floor
    assert np.allclose(batched, np.repeat(alone, B, axis=0), rtol=0, atol=1e-9)


def test_batched_rotor_forces_equal_the_mjcf_actuators() -> None:
    """A batch applies the rotor wrench as a body force (no O(B²) site transmission); it must
    match the single copy's MJCF motor actuators for any thrusts, at any attitude."""
    task = Crazyflie("thrust")
    rng = np.random.default_rng(5)
    states = random_states(rng, 3)
    states[:, 2] += 2.0  # in the air
    commands = rng.uniform(0, 1, (3, 4))
    batch = task.make_simulator(3)
    assert batch.model.nu == 0 and not batch.native
    batch.set_state(states)
    for _ in range(10):
        task.step(batch, commands)
    for i in range(3):
        single = task.make_simulator(1)
        assert single.native
        single.set_state(states[i : i + 1])
        for _ in range(10):
            task.step(single, commands[i : i + 1])
        assert np.allclose(batch.get_state()[i], single.get_state()[0], rtol=0, atol=1e-9)


def test_start_states_and_observation(task: Crazyflie) -> None:
    states = task.evaluation_states(200)
    assert np.all(np.abs(states[:, 0] + 1.2) <= 0.1)
    assert np.all(np.abs(states[:, 1] - 0.2) <= 0.1)
    assert np.all(states[:, 2] == 0) and np.all(states[:, 3] == 1)
    assert np.all(states[:, 7:] == 0)
    assert states[:, 0].std() > 0.04  # uniform, not a point
    obs = task.observe(random_states(np.random.default_rng(2), 3))
    assert obs.shape == (3, 6)
    with pytest.raises(RobotError, match="quaternion"):
        bad = states[:1].copy()
        bad[0, 3] = 2.0
        task.check_states(bad)


# -- the landing task ------------------------------------------------------------------------------
def test_standing_on_the_floor_is_not_a_landing(task: Crazyflie) -> None:
    sim = task.make_simulator(2)
    sim.set_state(task.evaluation_states(2))
    for _ in range(50):
        r = task.step(sim, np.array([0, 6]))  # stay; push down
        assert not r.failed.any() and not r.reached.any()


def flight(task: Crazyflie, start: np.ndarray, plan: list[int]):
    sim = task.make_simulator(1)
    sim.set_state(start[None, :])
    for k, a in enumerate(plan):
        r = task.step(sim, np.array([a]))
        if r.failed[0] or r.reached[0]:
            return k, r, sim.get_state()[0]
    return len(plan), r, sim.get_state()[0]


def test_touchdown_inside_the_circle_succeeds_outside_fails(task: Crazyflie) -> None:
    start = task.sample_initial_states(np.random.default_rng(3), 1)[0]
    start[:2] = (0.1, -0.05)
    k, r, end = flight(task, start, [5] * 40 + [6] * 200)
    assert r.reached[0] and not r.failed[0] and k > 40
    assert task.terminal_score(end[None], r.reached)[0] == pytest.approx(np.hypot(*end[:2]))
    assert np.hypot(*end[:2]) < 0.2
    start[:2] = (0.3, 0.0)
    k, r, end = flight(task, start, [5] * 40 + [6] * 200)
    assert r.failed[0] and not r.reached[0] and k > 40


def test_flying_out_and_tipping_over_fail(task: Crazyflie) -> None:
    start = task.sample_initial_states(np.random.default_rng(4), 1)[0]
    start[:3] = (2.9, 0.0, 0.5)
    k, r, _ = flight(task, start, [1] * 100)
    assert r.failed[0] and k < 100
    tilted = start.copy()
    tilted[:3] = (0.0, 0.0, 1.0)
    tilted[3:7] = (np.cos(0.6), np.sin(0.6), 0.0, 0.0)  # 69° roll
    sim = task.make_simulator(1)
    sim.set_state(tilted[None, :])
    assert task.step(sim, np.array([0])).failed[0]


def test_score_of_an_episode_that_ends_in_the_air(task: Crazyflie) -> None:
    state = np.zeros((2, 13))
    state[:, 3] = 1.0
    state[0, :3] = (0.1, 0.0, 0.0)  # landed 0.1 m away
    state[1, :3] = (0.0, 0.0, 0.5)  # hovering above the goal when time ran out
    score = task.terminal_score(state, np.array([True, False]))
    assert score == pytest.approx([0.1, 0.5])
    assert task.higher_is_better is False
    assert task.time_limit * task.control_period == pytest.approx(20.0)


def test_continuous_set_point_is_tracked() -> None:
    task = load_task("crazyflie-continuous")
    start = task.evaluation_states(1)
    start[0, 2] = 0.5
    sim = run(task, start, np.array([[0.2, -0.1, 0.05]]), 100)
    vel = sim.get_state()[0, 7:10]
    assert vel == pytest.approx([0.2, -0.1, 0.05], abs=5e-3)
    assert quat_to_rot(sim.get_state()[:, 3:7])[0, 2, 2] > 0.99  # nearly level in cruise


def test_the_written_out_rotation_is_scipys() -> None:
    """``quat_to_rot`` stays written out, so that the compiled one-copy kernel (where scipy
    cannot be called) computes the batch's numbers bit for bit; it is scipy's ``Rotation`` to
    round-off, for normalised and unnormalised quaternions alike."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    quat = rng.normal(size=(500, 4)) * rng.uniform(0.5, 2.0, (500, 1))
    expected = Rotation.from_quat(quat, scalar_first=True).as_matrix()
    np.testing.assert_allclose(quat_to_rot(quat), expected, rtol=0, atol=1e-12)


# -- the environment reward, written once (robots/crazyflie/reward.py) ----------------------------
@pytest.mark.parametrize("task_id", ["crazyflie", "crazyflie-shaped"])
def test_one_outcome_function_for_arrays_and_the_compiled_floats(task_id: str) -> None:
    """The batch's reward.outcome on arrays and its compiled twin on floats (step_one's) give
    the same rewards and flags, bit for bit, on random states, touches and previous positions."""
    from robots.crazyflie import fast, reward

    task = load_task(task_id)
    rng = np.random.default_rng(7)
    n = 400
    state = random_states(rng, n)
    state[:, :3] *= (3.5, 3.5, 3.0)  # some out of the box
    state[: n // 2, 2] = np.abs(state[: n // 2, 2]) * 0.01  # some on the floor
    state[::7, :2] *= 0.05  # some inside the circle
    touched = rng.random(n) < 0.5
    before = state[:, :3] + rng.normal(0, 0.01, (n, 3))
    up0 = rng.random(n) < 0.5
    up = up0 | touched | (rng.random(n) < 0.5)
    rule = task.reward_rule
    batch = reward.outcome(
        *state[:, :7].T, touched, up, np.ones(n, dtype=bool), *before.T, up0, rule
    )
    compiled = fast.outcome()
    for i in range(n):
        one = compiled(*state[i, :7], touched[i], up[i], True, *before[i], up0[i], rule)
        assert one[0] == batch[0][i] and (one[1], one[2]) == (batch[1][i], batch[2][i])
    assert batch[2].any() and batch[1].any() and not (batch[1] | batch[2]).all()


@pytest.mark.parametrize("task_id", ["crazyflie-shaped", "crazyflie-continuous-shaped"])
def test_step_paths_give_the_same_rewards(task_id: str, monkeypatch) -> None:
    """A flight to a landing: the compiled one-copy step equals the NumPy loop bit for bit, and a
    batch of copies (rotor forces as body forces) the single copies to rounding."""
    from controllers import load_demonstrator
    from rpcl.evaluation import rollout

    task = load_task(task_id)
    policy = load_demonstrator("pi", task)
    s0 = task.sample_initial_states(task.training_rng(6), 3)
    runs = {}
    for compiled in (False, True):
        monkeypatch.setattr(type(task), "compiled", compiled)
        runs[compiled] = [rollout(task, policy, s[None], record=True) for s in s0]
    batch = rollout(task, policy, s0, record=True)
    for i, (slow, fast) in enumerate(zip(runs[False], runs[True], strict=True)):
        assert np.array_equal(slow.rewards[0], fast.rewards[0])
        assert fast.success[0] and fast.lengths[0] < task.time_limit  # a landing
        assert batch.lengths[i] == fast.lengths[0]
        np.testing.assert_allclose(batch.rewards[i], fast.rewards[0], rtol=0, atol=1e-9)


def test_the_shaped_reward_by_hand() -> None:
    """crazyflie-shaped: -time cost + k (Φ(s') - Φ(s)), Φ = -(d + w |z - h(d)| + t [grounded]),
    and the landing bonus; crazyflie keeps -0.01 x the distance."""
    from robots.crazyflie import reward

    task = load_task("crazyflie-shaped")
    rule = task.reward_rule
    k, h, w = (rule[i] for i in (reward.SHAPING_GAIN, reward.GLIDE_HEIGHT, reward.HEIGHT_WEIGHT))
    t = rule[reward.TAKEOFF_WEIGHT]
    assert reward.glide_distance(0.0, 0.0, 0.0, True, rule) == 0.0  # landed at the goal
    assert reward.glide_distance(0.0, 0.0, 0.0, False, rule) == t  # never took off
    assert reward.glide_distance(-1.0, 0.0, h, True, rule) == pytest.approx(1.0)  # on the path
    assert reward.glide_distance(-1.0, 0.0, 0.0, True, rule) == pytest.approx(1.0 + w * h)
    up = (1.0, 0.0, 0.0, 0.0)
    r, failed, reached = reward.outcome(
        -1.0, 0.0, 0.1, *up, False, True, True, -1.0, 0.0, 0.04, False, rule
    )
    before, after = 1.0 + w * (h - 0.04) + t, 1.0 + w * (h - 0.1)  # the take-off
    assert r == pytest.approx(-0.01 + k * (before - after)) and not (failed or reached)
    r, failed, reached = reward.outcome(
        0.1, 0.0, 0.0, *up, True, True, True, 0.1, 0.0, 0.01, True, rule
    )
    assert reached and not failed
    before, after = 0.1 + w * (0.1 - 0.01), 0.1 + w * 0.1  # the path is 0.1 m high at d = 0.1 m
    assert r == pytest.approx(rule[reward.LANDING_BONUS] - 0.01 + k * (before - after))
    old = load_task("crazyflie").reward_rule
    r, _, _ = reward.outcome(0.3, 0.4, 0.0, *up, False, False, True, 0.0, 0.0, 0.0, False, old)
    assert r == pytest.approx(-0.01 * 0.5)


def test_the_shaped_version_passes_the_env_checkers() -> None:
    """gymnasium's and stable-baselines3's environment checkers on rpcl/Crazyflie-shaped-v0."""
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from rpcl.envs import register_envs

    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    register_envs()
    task = load_task("crazyflie-shaped")
    assert task.gym_id == "rpcl/Crazyflie-shaped-v0" and task.task_id == "crazyflie-shaped"
    for variant in ("", "-continuous"):
        env = gym.make(f"rpcl/Crazyflie{variant}-shaped-v0")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_env_checker.check_env(env.unwrapped, warn=True)
        env.close()


def test_versions_are_task_ids() -> None:
    """robot[-variant][-version][-absorbing]: every part reaches the task."""
    from robots import split_task_id, task_ids

    task = load_task("crazyflie-thrust-shaped-absorbing")
    assert (task.variant, task.version, task.absorbing) == ("thrust", "shaped", True)
    assert task.task_id == "crazyflie-thrust-shaped-absorbing"
    assert split_task_id("crazyflie-continuous-shaped") == ("crazyflie", "continuous")
    assert load_task("crazyflie").version is None
    assert "crazyflie-shaped" in task_ids() and "crazyflie-shaped-absorbing" in task_ids()
    with pytest.raises(RobotError, match="no version"):
        load_task("crazyflie").use_version("bumpy")
