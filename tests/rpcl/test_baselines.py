"""The IRL and imitation baselines (rpcl.baselines): each learns what it claims, and each
trains and evaluates through ``rpcl train``'s path (train_run) on a tiny budget."""

from __future__ import annotations

import csv
import itertools
import json

import numpy as np
import pytest
import torch

from controllers import load_demonstrator
from robots import load_task
from rpcl.baselines import baseline_config, build_baseline, parse_overrides
from rpcl.checkpoint import load_policy
from rpcl.config import ConfigError
from rpcl.demonstrations import training_initial_states
from rpcl.evaluation import evaluate, rollout
from rpcl.networks import NumpyActor
from rpcl.train import available_methods, train_run


def make(task, method, demonstrator, seed=0, **overrides):
    config, settings = baseline_config(task, method, overrides)
    policy = lambda: load_demonstrator(demonstrator, task)  # noqa: E731
    return build_baseline(task, method, config, settings, policy, demonstrator, seed)


def test_bc_reproduces_the_linear_lqr_on_held_out_states(cartpole):
    bc = make(cartpole, "bc", "lqr", demo_episodes=5, episodes=30)
    bc.train()
    # Held out: states the demonstrator visits from other initial states (seed 1, not 0).
    lqr = load_demonstrator("lqr", cartpole)
    held = rollout(cartpole, lqr, training_initial_states(cartpole, 5, seed=1), record=True)
    states = np.concatenate(held.trajectories)[::7]
    obs = cartpole.observe(states)
    expert = lqr.act(obs, states)
    learned = NumpyActor(bc.policy).greedy(obs)  # the exported, unnormalised policy
    assert (learned == expert).mean() > 0.95
    assert bc.summary()["demonstrations"] == 5 and bc.summary()["env_steps"] == 0


def test_gail_discriminator_separates_demonstrator_from_random_states(cartpole):
    gail = make(cartpole, "gail", "lqr-paper", demo_episodes=5, disc_input="state")
    rng = np.random.default_rng(0)
    # "Random" states: uniform over the cart-pole's non-failed box.
    box = np.array([2.4, 0.2, 2.0, 2.0])  # x, theta, x_dot, theta_dot (state order)

    def random_obs(n):
        return torch.as_tensor(
            cartpole.observe(rng.uniform(-box, box, (n, 4))), dtype=torch.float32
        )

    for _ in range(150):
        gail.discriminator_step(random_obs(256))
    lqr = load_demonstrator("lqr-paper", cartpole)
    held = rollout(cartpole, lqr, training_initial_states(cartpole, 3, seed=1), record=True)
    demo_obs = torch.as_tensor(
        cartpole.observe(np.concatenate(held.trajectories)), dtype=torch.float32
    )
    d_demo, d_random = gail.discriminate(demo_obs), gail.discriminate(random_obs(len(demo_obs)))
    accuracy = 0.5 * ((d_demo > 0.5).float().mean() + (d_random < 0.5).float().mean())
    assert accuracy > 0.9
    # The policy's reward −log(1 − D) is higher on demonstrator-like states.
    r_demo = torch.nn.functional.softplus(torch.logit(d_demo)).mean()
    r_random = torch.nn.functional.softplus(torch.logit(d_random)).mean()
    assert r_demo > r_random


def test_max_margin_feature_expectations_approach_the_demonstrator(cartpole):
    mm = make(
        cartpole, "max-margin", "lqr-paper", demo_episodes=5, iteration_episodes=10,
        mu_episodes=5, episodes=60,
    )  # fmt: skip
    mm.train()
    t, d = mm.margins, mm.mu_distances
    assert len(t) == 7 and len(d) == 7  # t^(1..7); μ^(0..6)
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(t))  # projection: t never grows
    assert t[-1] < 0.9 * t[0]
    assert min(d[1:]) < d[0]  # some π^(i) is closer to μ_E than the random π^(0)
    # The reward is linear in [z, z², 1]: the constant's weight rewards surviving longer.
    assert mm.feature_names[-1] == "1" and mm.w[-1] > 0


def test_maxent_reward_recovers_the_goal_and_its_policy_reaches_it(mountaincar):
    me = make(mountaincar, "maxent", "energy", demo_episodes=10, episodes=30)
    me.train()
    theta = me.reward()
    assert theta[me.goal] == theta.max()  # the absorbing goal (x >= 0.5) earns the most
    grid = me.reward_grid()  # position x velocity; goal-side half beats the left half
    assert grid[grid.shape[0] // 2 :].mean() > grid[: grid.shape[0] // 2].mean()
    states = training_initial_states(mountaincar, 5, seed=3)
    result = rollout(mountaincar, me.tabular_policy(), states)
    assert result.success.all()
    assert me.summary()["env_steps"] == 20 * 20 * 3 * 10  # the model's samples


def test_maxent_refuses_tasks_without_a_tabular_model(cartpole):
    with pytest.raises(Exception, match="discrete mountaincar only"):
        make(cartpole, "maxent", "lqr")


def test_settings_are_validated_and_overridable_by_name(cartpole):
    config, settings = baseline_config(cartpole, "gail", {"disc_lr": 0.01, "policy_lr": 0.02})
    assert settings.disc_lr == 0.01 and config.policy_lr == 0.02 and settings.demo_episodes == 20
    with pytest.raises(ConfigError, match="demo_episodes"):
        baseline_config(cartpole, "bc", {"demo_episodes": 0})
    with pytest.raises(ConfigError, match="gail_reward"):
        baseline_config(cartpole, "gail", {"gail_reward": "nope"})
    with pytest.raises(ConfigError, match="unknown hyper-parameter"):
        baseline_config(cartpole, "bc", {"no_such_key": 1})
    parsed = parse_overrides("maxent", ["bins=30,30", "maxent_l2=0", "policy_lr=0.5"])
    assert parsed == {"bins": (30, 30), "maxent_l2": 0.0, "policy_lr": 0.5}
    assert {"bc", "gail", "max-margin", "maxent"} <= set(available_methods())


@pytest.mark.parametrize(
    ("robot", "method", "demonstrator", "episodes", "overrides"),
    [
        ("cartpole", "bc", "lqr-paper", 3, {"demo_episodes": 3}),
        ("mountaincar-continuous", "bc", "energy", 3, {"demo_episodes": 3}),
        ("cartpole", "gail", "lqr-paper", 6, {"demo_episodes": 3}),
        ("cartpole", "max-margin", "lqr-paper", 6,
         {"demo_episodes": 3, "iteration_episodes": 3, "mu_episodes": 2}),
        ("mountaincar", "maxent", "energy", 3, {"demo_episodes": 3, "bins": (8, 8)}),
    ],
)  # fmt: skip
def test_each_baseline_trains_and_evaluates_from_the_cli_path(
    tmp_path, robot, method, demonstrator, episodes, overrides
):
    out = tmp_path / method
    kw = dict(method=method, demonstrator=demonstrator, overrides=overrides, progress=False)
    summary = train_run(robot, episodes=episodes, out=out, **kw)
    assert summary["demonstrations"] == 3
    assert summary["demo_transitions"] > 0
    curve = list(csv.DictReader((out / "curve.csv").open()))
    trained = sum(int(r["length"]) for r in curve)  # the learner's own episodes
    if method == "bc":  # trains on the demonstrations alone; its curve is evaluation only
        assert summary["env_steps"] == 0
    elif method == "gail":  # one actor-critic episode per row of the curve
        assert summary["env_steps"] == trained
    elif method == "maxent":  # the model's samples: bins x actions x model_samples
        assert summary["env_steps"] == 8 * 8 * 3 * 10
    else:  # max-margin: its episodes, plus mu_episodes for mu^(0) and after each iteration
        mu_rollouts = 2 * (1 + episodes // 3)
        extra = summary["env_steps"] - trained
        assert mu_rollouts <= extra <= mu_rollouts * load_task(robot).time_limit
    saved = json.loads((out / "summary.json").read_text())
    assert saved["method"] == method and saved["baseline"]["demo_episodes"] == 3
    assert len((out / "curve.csv").read_text().splitlines()) == episodes + 1
    task = load_task(robot)
    result = evaluate(task, load_policy(out, task), 4)
    assert result.n_episodes == 4 and np.isfinite(result.scores).all()
    # Resume: a longer run continues from the checkpoint.
    more = train_run(robot, episodes=episodes + 1, out=out, **kw)
    assert len((out / "curve.csv").read_text().splitlines()) == episodes + 2
    assert more["demonstrations"] == 3
