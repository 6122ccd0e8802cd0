"""The evaluation path: paired initial states, batched = single-env rollouts, determinism."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import rpcl  # noqa: F401  (registers the gymnasium ids)
from controllers import load_demonstrator
from robots import load_task
from rpcl.evaluation import evaluate, rollout


class RandomPolicy:
    """Uniformly random actions from a seeded generator (reset re-seeds it)."""

    def __init__(self, task, seed: int = 0) -> None:
        self.task, self.seed = task, seed

    def reset(self, observation: np.ndarray, state: np.ndarray) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        spec, n = self.task.action_spec, len(observation)
        if spec.discrete:
            return self.rng.integers(0, spec.n, n)
        return self.rng.uniform(spec.low, spec.high, (n, *spec.shape))


@pytest.mark.parametrize(
    ("task_fixture", "name"), [("cartpole", "lqr-paper"), ("mountaincar", "energy")]
)
def test_pairing(request, task_fixture, name):
    task = request.getfixturevalue(task_fixture)
    n = 40
    a = evaluate(task, load_demonstrator(name, task), n, policy_name=name, record=True)
    b = evaluate(task, RandomPolicy(task), n, policy_name="random", record=True)
    assert a.initial_states == b.initial_states == task.evaluation_hash(n)
    assert not np.array_equal(a.scores, b.scores)  # the policies differ...
    expected = task.evaluation_states(n)
    for i in range(n):  # ...but every episode i starts from the same state i
        np.testing.assert_array_equal(a.trajectories[i][0], b.trajectories[i][0])
        np.testing.assert_allclose(a.trajectories[i][0], expected[i], rtol=1e-6, atol=1e-7)
        assert len(a.trajectories[i]) == a.lengths[i] + 1
        np.testing.assert_array_equal(a.trajectories[i][-1], a.final_states[i])


def single_env_rollout(env_id: str, policy, state: np.ndarray) -> tuple[float, int, np.ndarray]:
    """One episode through ``gymnasium.make`` (with its wrappers), the policy called on B=1."""
    env = gym.make(env_id)
    obs, info = env.reset(options={"initial_state": state})
    sim = env.unwrapped.sim
    policy.reset(obs[None], info["state"][None])
    score, steps, states = 0.0, 0, [sim.get_state()[0]]
    while True:
        action = policy.act(obs[None], sim.get_state())[0]
        obs, _, terminated, truncated, info = env.step(action)
        score += info["score"]
        steps += 1
        states.append(sim.get_state()[0])
        if terminated or truncated:
            env.close()
            return score, steps, np.array(states)


@pytest.mark.parametrize(
    ("task_id", "env_id", "name", "n"),
    [
        ("cartpole", "rpcl/CartPole-v0", "lqr-paper", 8),
        ("cartpole-continuous", "rpcl/CartPole-continuous-v0", "lqr", 2),
        ("mountaincar", "rpcl/MountainCar-v0", "energy", 4),
        ("mountaincar-continuous", "rpcl/MountainCar-continuous-v0", "energy", 4),
    ],
)
def test_batched_rollout_equals_single_env_rollouts(task_id, env_id, name, n):
    task = load_task(task_id)
    states = task.evaluation_states(n)
    batched = rollout(task, load_demonstrator(name, task), states, record=True)
    if task_id == "cartpole":  # the sample holds failures and full-length episodes
        assert batched.failed.any() and not batched.failed.all()
    for i, s in enumerate(states):
        score, steps, traj = single_env_rollout(env_id, load_demonstrator(name, task), s)
        assert (score, steps) == (batched.scores[i], batched.lengths[i]), i
        np.testing.assert_allclose(traj, batched.trajectories[i], rtol=0, atol=1e-12)


def test_evaluation_is_deterministic(cartpole):
    policy = load_demonstrator("lqr-paper", cartpole)
    a = evaluate(cartpole, policy, 100)
    b = evaluate(cartpole, policy, 100)
    np.testing.assert_array_equal(a.scores, b.scores)
    np.testing.assert_array_equal(a.lengths, b.lengths)
    np.testing.assert_array_equal(a.final_states, b.final_states)
    # A sub-batch gives the same per-state results: copies in one model do not interact.
    c = rollout(cartpole, policy, cartpole.evaluation_states(100)[50:])
    np.testing.assert_array_equal(c.scores, a.scores[50:])
    np.testing.assert_array_equal(c.final_states, a.final_states[50:])


def test_summary_and_json(cartpole, tmp_path):
    res = evaluate(cartpole, load_demonstrator("lqr-paper", cartpole), 30, policy_name="p")
    s = res.summary()
    assert s["n_episodes"] == 30 and len(s["scores"]) == 30
    assert s["score_mean"] == pytest.approx(np.mean(res.scores))
    assert s["score_std"] == pytest.approx(np.std(res.scores))
    # Success: no failure in 1000 steps (a fall on step 1000 scores 1000 but fails).
    assert s["success_rate"] == pytest.approx(np.mean(~res.failed))
    assert np.all(res.lengths[res.success] == 1000)
    assert s["env_steps"] == int(res.lengths.sum())
    path = tmp_path / "r.json"
    res.write_json(path)
    assert json.loads(path.read_text()) == json.loads(json.dumps(s))
    assert not (tmp_path / "r.json.tmp").exists()


def test_mountaincar_score_counts_steps_to_goal(mountaincar):
    res = evaluate(mountaincar, load_demonstrator("energy", mountaincar), 20, record=True)
    assert res.success.all() and not res.failed.any()
    np.testing.assert_array_equal(res.scores, res.lengths)
    assert all(t[-1, 0] >= 0.5 for t in res.trajectories)
    stuck = evaluate(mountaincar, RandomPolicy(mountaincar), 3)  # random play: time limit
    assert (stuck.scores == 1000).all() and not stuck.success.any()
