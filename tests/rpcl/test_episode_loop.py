"""The one batched episode loop (rpcl.rollout.run_batch): ended rows get the null action and
are held at their final state, steps are counted per row, and the evaluation and the
training roll-outs are the same episodes through it."""

from __future__ import annotations

import numpy as np
import pytest

from robots import StepResult
from rpcl.evaluation import rollout
from rpcl.rollout import run_batch, run_episode, run_episodes
from tests.helpers import PointTask

GOAL_BONUS = 10.0


class GoalPoint(PointTask):
    """The point walk with a goal: x > 0.25 is reached, x < -0.25 fails; the terminal score
    pays ``GOAL_BONUS`` to reached episodes only. Every action batch stepped is logged."""

    survival = False

    def __init__(self) -> None:
        super().__init__()
        self.stepped: list[np.ndarray] = []

    def step(self, sim, action):
        self.stepped.append(np.array(action))
        sim.state[:, 0] += np.where(action == 1, 0.1, -0.1)
        x = sim.state[:, 0]
        ones = np.ones(sim.batch_size)
        return StepResult(reward=2 * ones, score=ones, failed=x < -0.25, reached=x > 0.25)

    def terminal_score(self, state, reached):
        return GOAL_BONUS * np.asarray(reached, dtype=float)


# rows: reaches the goal on step 1, fails on step 1, pushes back and forth until the limit
S0 = np.array([[0.2], [-0.2], [0.0]])


def _act(obs, state=None):
    """Right for row 0, left for row 1, towards the origin for row 2."""
    push = (obs[:, 0] < 0).astype(np.int64)
    push[0], push[1] = 1, 0
    return push


def test_ended_rows_get_the_null_action_and_keep_their_final_state():
    task = GoalPoint()
    sim = task.make_simulator(len(S0))
    sim.set_state(S0)
    calls = []
    batch = run_batch(
        task,
        sim,
        _act,
        keep=("states", "observations", "actions", "rewards"),
        on_step=lambda steps, ended: calls.append((steps, ended)),
    )
    assert batch.lengths.tolist() == [1, 1, 5]
    assert batch.reached.tolist() == [True, False, False]
    assert batch.failed.tolist() == [False, True, False]
    assert batch.truncated.tolist() == [False, False, True]
    # one per step: the bonus for the goal only, not for the episode cut by the time limit
    assert batch.score.tolist() == [1 + GOAL_BONUS, 1.0, 5.0]
    assert calls == [(t, 2) for t in range(1, 6)]
    null = task.null_action(3)
    stepped = np.array(task.stepped)  # (T, B): what the task was given
    assert np.array_equal(stepped[1:, :2], np.broadcast_to(null[:2], (4, 2)))
    assert np.array_equal(batch.actions, stepped.T)
    # rows 0 and 1 held where they ended, though the null action pushes them left
    assert np.allclose(batch.states[0, 1:, 0], 0.3) and np.allclose(batch.states[1, 1:, 0], -0.3)
    assert np.array_equal(batch.final_states, batch.states[:, -1])
    assert np.array_equal(batch.observations, batch.states)  # the point observes its state
    assert [len(s) for s in batch.cut(batch.states, extra=1)] == [2, 2, 6]
    assert [r.tolist() for r in batch.cut(batch.rewards)] == [[2.0], [2.0], [2.0] * 5]


def test_the_loop_keeps_only_what_it_knows():
    task = GoalPoint()
    sim = task.make_simulator(len(S0))
    sim.set_state(S0)
    with pytest.raises(ValueError, match="not \\['obs'\\]"):
        run_batch(task, sim, _act, keep=("obs",))
    assert run_batch(task, sim, _act).states is None


def test_evaluation_and_training_roll_outs_are_the_same_episodes():
    """evaluation.rollout, run_episodes and the one-copy run_episode: the same scores (the
    terminal score on the same flag, ``reached``), lengths and ends."""

    class Pushes:
        def reset(self, observation, state):
            pass

        def act(self, observation, state):
            return _act(observation)

    task = GoalPoint()
    evaluated = rollout(task, Pushes(), S0, record=True, record_actions=True)
    trained = run_episodes(task, task.make_simulator(len(S0)), _act, S0)
    single = task.make_simulator(1)
    for i, traj in enumerate(trained):
        one = run_episode(
            task, single, lambda o, i=i: _act(np.repeat(o, 3, axis=0))[i : i + 1], S0[i]
        )
        ends = (traj.failed, traj.reached, traj.truncated, traj.score, traj.length)
        assert ends == (one.failed, one.reached, one.truncated, one.score, one.length)
        assert ends == (
            evaluated.failed[i],
            evaluated.reached[i],
            evaluated.truncated[i],
            evaluated.scores[i],
            evaluated.lengths[i],
        )
        assert np.array_equal(traj.obs, task.observe(evaluated.trajectories[i]).astype(np.float32))
        assert np.array_equal(traj.actions, evaluated.actions[i])
        assert np.array_equal(traj.env_rewards, evaluated.rewards[i])
    assert evaluated.success.tolist() == [True, False, False]
