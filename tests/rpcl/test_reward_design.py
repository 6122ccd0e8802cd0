"""The φ-update designs, the fixes of the φ step, the termination-free task versions and
the reward diagnostics (the learned-reward issue)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import rpcl.envs  # noqa: F401  (registers the gymnasium ids)
from robots import RobotError, load_task
from rpcl.actor_critic import actor_objective
from rpcl.config import ConfigError, default_config
from rpcl.diagnostics import reward_statistics, reward_to_go_rank_correlation
from rpcl.learner import RPCL, Trajectory, reward_step_size
from rpcl.sources import OnlineDemonstrations
from rpcl.utility import discount_matrix, eq8_weights, stereo_weights
from tests.helpers import Alternate, PointSim, PointTask, small_config


class OneHotTask(PointTask):
    """Three one-hot 'states' as observations: a linear g over them is a free table."""

    name = "onehot"
    observation_names = ("a", "b", "c")
    state_names = ("a", "b", "c")

    def make_simulator(self, batch_size):
        sim = PointSim(batch_size)
        sim.state = np.zeros((batch_size, 3))
        return sim


def traj(*rows, failed=False, reached=False) -> Trajectory:
    obs = np.asarray(rows, dtype=np.float32)
    return Trajectory(
        obs=obs, actions=np.zeros(len(obs) - 1, dtype=np.int64), failed=failed, reached=reached
    )


E = np.eye(3, dtype=np.float32)


def table_learner(**kw) -> RPCL:
    config = small_config(reward_hidden=(), reward_scale="none", **kw)
    return RPCL(OneHotTask(), config, OnlineDemonstrations(OneHotTask(), Alternate()), seed=0)


def phi_delta(learner: RPCL, plus: Trajectory, demo: Trajectory) -> torch.Tensor:
    before = torch.cat([p.detach().flatten().clone() for p in learner.reward.parameters()])
    learner._phi_step([], plus, demo)
    return torch.cat([p.detach().flatten() for p in learner.reward.parameters()]) - before


# -- (a)-(d): the φ-update designs ------------------------------------------------------------
def test_horizon_scaled_step_is_eq8_divided_by_the_horizon():
    config = small_config(reward_step_scale="horizon")
    H = 1.0 / (1.0 - max(*config.gammas, config.gamma))
    assert reward_step_size(config) == pytest.approx(config.reward_lr / H)
    plain, scaled = table_learner(), table_learner(reward_step_scale="horizon")
    plus, demo = traj(E[0], E[1], E[1]), traj(E[0], E[2])
    d_plain, d_scaled = phi_delta(plain, plus, demo), phi_delta(scaled, plus, demo)
    torch.testing.assert_close(d_scaled, d_plain / H)  # the same direction, 1/H the length


def test_horizon_scaling_needs_discounts_below_one():
    with pytest.raises(ConfigError, match="reward_step_scale"):
        small_config(reward_step_scale="horizon", gammas=(0.9, 1.0))


def test_gradient_clip_bounds_the_step_and_keeps_its_direction():
    plain, clipped = table_learner(), table_learner(reward_grad_clip=1e-3)
    plus, demo = traj(E[0], E[1], E[1]), traj(E[0], E[2])
    d_plain, d_clip = phi_delta(plain, plus, demo), phi_delta(clipped, plus, demo)
    lr = plain.config.reward_lr
    assert float(d_plain.norm()) > lr * 1e-3  # the clip is active here
    assert float(d_clip.norm()) == pytest.approx(lr * 1e-3, rel=1e-3)
    cos = torch.nn.functional.cosine_similarity(d_plain, d_clip, dim=0)
    assert float(cos) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    "bad",
    [
        {"reward_grad_clip": 0.0},
        {"reward_grad_clip": -1.0},
        {"reward_l2": -0.1},
        {"reward_lr": float("inf")},
        {"reward_l2": float("nan")},
    ],
)
def test_phi_options_out_of_range_are_refused(bad):
    key = next(iter(bad))
    with pytest.raises(ConfigError, match=key):
        small_config(**bad)


def test_scale_regulariser_gives_eq6_its_known_finite_minimiser():
    # τ⁺ visits state b, τ* visits c (one step each, so c_b = +ρ, c_c = −ρ, N = 2): the
    # minimiser of Σ c_s g(s) + λ mean g² is g(s) = −N c_s / (2λ) = ∓ρ/λ.
    lam, rho = 2.0, 0.99
    learner = table_learner(reward_l2=lam, rho=rho)
    plus, demo = traj(E[0], E[1]), traj(E[0], E[2])
    for _ in range(3000):
        learner._phi_step([], plus, demo)
    with torch.no_grad():
        g = learner.reward(torch.as_tensor(E[1:]))
    np.testing.assert_allclose(g.numpy(), [-rho / lam, rho / lam], atol=1e-4)
    # without it the same steps run off without bound (eq. 6 is linear in g)
    free = table_learner(rho=rho)
    for _ in range(300):
        free._phi_step([], plus, demo)
    with torch.no_grad():
        assert float(free.reward(torch.as_tensor(E[2:]))[0]) > 10 * rho / lam


def test_adam_is_the_reward_optimizer_when_asked():
    learner = table_learner(reward_optimizer="adam", reward_lr=0.01)
    assert isinstance(learner.reward_opt, torch.optim.Adam)
    d = phi_delta(learner, traj(E[0], E[1]), traj(E[0], E[2]))
    assert float(d.abs().max()) == pytest.approx(0.01, rel=1e-3)  # Adam's first step: ±lr


# -- fixes of the φ step ------------------------------------------------------------------------
def test_margin_is_read_before_the_phi_step():
    learner = table_learner()
    plus, demo = traj(E[0], E[1], E[1]), traj(E[0], E[2])
    with torch.no_grad():
        g = learner.reward(torch.as_tensor(E)).numpy()
    gammas = learner.config.gammas
    expected = stereo_weights(gammas, 2) @ [g[1], g[1]] - stereo_weights(gammas, 1) @ [g[2]]
    assert learner._phi_step([], plus, demo) == pytest.approx(expected, rel=1e-5)


def test_utility_stop_means_matched_d_at_least_zero():
    learner = table_learner(stop="utility", stop_patience=3)
    learner.margins = [-5.0, 0.5, 0.0, 2.0]
    assert learner.should_stop()  # the last three D >= 0: the learner matched τ*
    learner.margins = [0.5, 0.1, -0.2]
    assert not learner.should_stop()
    learner.margins = [-3.0, -2.0, -1.0]
    assert not learner.should_stop()


def test_reward_index_current_changes_the_policy_rewards_not_eq8():
    learner = table_learner(reward_index="current")
    t = traj(E[0], E[1], E[2])
    torch.testing.assert_close(learner.phi_features(t), torch.as_tensor(E[1:]))  # s_1..s_T
    torch.testing.assert_close(learner.reward_features(t), torch.as_tensor(E[:2]))  # s_0..


def test_sum_policy_loss_sums_the_entropy_too():
    lp, adv, ent = torch.tensor([-1.0, -2.0, -0.5]), torch.tensor([1.0, -1.0, 0.5]), torch.ones(3)
    mean = actor_objective(lp, adv, ent, 0.1, "mean")
    total = actor_objective(lp, adv, ent, 0.1, "sum")
    assert float(total) == pytest.approx(3 * float(mean))


class CountingPoint(PointTask):
    steps_by_sim: dict[int, int] = {}  # noqa: RUF012

    def step(self, sim, action):
        self.steps_by_sim[id(sim)] = self.steps_by_sim.get(id(sim), 0) + sim.batch_size
        return super().step(sim, action)


def test_env_steps_leave_out_the_demonstrators_steps():
    task = CountingPoint()
    learner = RPCL(task, small_config(episodes=30), OnlineDemonstrations(task, Alternate()), 0)
    learner.train()
    own = task.steps_by_sim.pop(id(learner.sim))
    assert learner.env_steps == own
    assert learner.demonstrator_env_steps > 0
    # the demonstrations' batches also stepped ended rows: at least their lengths
    assert sum(task.steps_by_sim.values()) >= learner.demonstrator_env_steps
    summary = learner.summary()
    assert summary["demonstrator_env_steps"] == learner.demonstrator_env_steps


# -- the termination-free task versions ------------------------------------------------------------
class AbsorbingPoint(PointTask):
    supports_absorbing = True


def test_absorbed_tail_weighs_the_terminal_state_to_the_horizon():
    gammas, T, k = (0.9, 0.995), 4, 6
    w = stereo_weights(gammas, T, k)
    full = discount_matrix(gammas, T + k).mean(axis=0)
    np.testing.assert_allclose(w[:-1], full[: T - 1])
    assert w[-1] == pytest.approx(full[T - 1 :].sum())
    inv, _, _ = eq8_weights([T], 1, 1, 0.99, gammas, 0.5, inventory_absorbed=[k])
    np.testing.assert_allclose(inv[0].sum(), -0.5 * (1 - 0.99 ** (T + k)) / (1 - 0.99))


def test_constant_reward_carries_no_signal_on_an_absorbing_task():
    task = AbsorbingPoint().make_absorbing()
    assert task.task_id == "point-absorbing"
    learner = RPCL(task, small_config(reward_source="constant"), None, seed=0)
    short = traj([0.0], [0.3], failed=True)  # fails at once
    long = traj([0.0], [0.1], [0.2], [0.3], failed=True)
    returns = [learner.policy_step(t)["learned_return"] for t in (short, long)]
    gamma, H = learner.config.gamma, task.time_limit
    assert returns == pytest.approx([1 / (1 - gamma)] * 2)  # = V of any state under r ≡ 1
    fixed = RPCL(task, small_config(reward_source="constant", bootstrap_truncation=False), None)
    fixed_returns = [fixed.policy_step(t)["learned_return"] for t in (short, long)]
    assert fixed_returns == pytest.approx([(1 - gamma**H) / (1 - gamma)] * 2)
    # on the standard task ending early is a loss under the same reward
    standard = RPCL(PointTask(), small_config(reward_source="constant"), None, seed=0)
    assert standard.policy_step(short)["learned_return"] < returns[0]


def test_a_negative_constant_reward_pays_for_ending_soon_and_is_range_checked():
    """constant_reward = -1: on a standard task the short episode's return is the higher
    (the minimum-time reward); both sources and the diagnostics read the one value."""
    learner = RPCL(PointTask(), small_config(reward_source="constant", constant_reward=-1.0), None)
    short = traj([0.0], [0.3], failed=True)
    long = traj([0.0], [0.1], [0.2], [0.3], failed=True)
    returns = [learner.policy_step(t)["learned_return"] for t in (short, long)]
    assert returns[0] > returns[1]
    assert learner.step_rewards(long).tolist() == [-1.0] * 3
    obs = np.zeros((4, 1))
    assert learner.rewards.transition_rewards(obs, None, obs, None).tolist() == [-1.0] * 4
    stats = learner.reward_diagnostics()
    assert stats["reward_mean"] == -1.0 and stats["reward_degenerate"]
    for bad in (1.5, -2.0, float("nan")):
        with pytest.raises(ConfigError, match="constant_reward"):
            small_config(reward_source="constant", constant_reward=bad)


def test_learned_reward_keeps_g_of_the_terminal_state_when_absorbed():
    task = AbsorbingPoint().make_absorbing()
    learner = RPCL(task, small_config(), OnlineDemonstrations(task, Alternate()), seed=0)
    t = traj([0.0], [0.1], [0.3], failed=True)
    with torch.no_grad():
        g_T = float(learner.reward(torch.tensor([[0.3]]))[0])
    assert learner.absorbing_reward(t) == pytest.approx(g_T)
    assert learner.absorbed_steps(t) == task.time_limit - 2


def test_absorbing_versions_are_registered_and_refused_where_a_task_has_none(monkeypatch):
    task = load_task("mountaincar-continuous-absorbing")
    assert task.absorbing and task.variant == "continuous"
    assert "absorbing" in task.describe()["termination"]
    walker = load_task("walker-fallcost-absorbing")  # a reward version and the suffix compose
    assert walker.absorbing and walker.version == "fallcost"
    assert walker.task_id == "walker-fallcost-absorbing"
    with pytest.raises(RobotError, match="no termination-free"):
        PointTask().make_absorbing()
    monkeypatch.setattr(type(walker), "supports_absorbing", False)
    with pytest.raises(RobotError, match="no termination-free"):
        load_task("walker-absorbing")


def test_a_task_without_a_termination_free_version_exits_2(run_cli, tmp_path, monkeypatch):
    monkeypatch.setattr(type(load_task("walker")), "supports_absorbing", False)
    out = tmp_path / "run"
    rc, _, err = run_cli("train", "walker-absorbing", "--demonstrator", "gait", "--out", out)
    assert rc == 2 and "no termination-free" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "env_id",
    [
        "rpcl/CartPole-absorbing-v0",
        "rpcl/MountainCar-absorbing-v0",
        "rpcl/MountainCar-continuous-absorbing-v0",
        "rpcl/Crazyflie-absorbing-v0",
    ],
)
def test_absorbing_envs_pass_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


def test_absorbing_cartpole_env_holds_the_failed_state_to_the_time_limit():
    env = gym.make("rpcl/CartPole-absorbing-v0").unwrapped
    obs, _ = env.reset(seed=0)
    steps, absorbed_at = 0, None
    while True:
        obs, reward, terminated, truncated, info = env.step(0)  # push left until it fails
        steps += 1
        assert not terminated
        if info["absorbed"] and absorbed_at is None:
            absorbed_at, held = steps, obs.copy()
        elif absorbed_at is not None:
            np.testing.assert_array_equal(obs, held)
            assert reward == 0.0
        if truncated:
            break
    assert absorbed_at is not None and absorbed_at < 100 and steps == 1000


# -- diagnostics ----------------------------------------------------------------------------------
def test_reward_statistics_call_saturated_and_constant_rewards_degenerate():
    assert reward_statistics(np.ones(50), bound=1.0)["reward_degenerate"]
    sat = reward_statistics(np.tanh(np.full(50, 8.0)) * np.r_[np.ones(49), -1.0], bound=1.0)
    assert sat["reward_saturated_frac"] == 1.0 and sat["reward_degenerate"]
    ramp = reward_statistics(np.linspace(-0.8, 0.2, 50), bound=1.0)
    assert ramp["reward_saturated_frac"] == 0.0 and not ramp["reward_degenerate"]
    unbounded = reward_statistics(np.linspace(-30, 1, 50), bound=None)
    assert unbounded["reward_saturated_frac"] is None and not unbounded["reward_degenerate"]


def test_rank_correlation_with_reward_to_go():
    rewards = [np.full(10, -1.0), np.full(5, -1.0)]  # MountainCar-like: -1 until the goal
    rising = [np.arange(10.0) - 10, np.arange(5.0) - 5]  # g grows as the goal nears
    assert reward_to_go_rank_correlation(rising, rewards) > 0.9
    assert reward_to_go_rank_correlation([-r for r in rising], rewards) < -0.9
    assert reward_to_go_rank_correlation([np.ones(10), np.ones(5)], rewards) is None


def test_every_rpcl_family_run_reports_its_reward_diagnostics(tmp_path):
    import csv
    import json

    from rpcl.train import train_run

    for method in ("rpcl", "constant-reward", "frozen-reward", "rpcl-rho0"):
        out = tmp_path / method
        train_run(
            "cartpole",
            method=method,
            demonstrator="lqr-paper",
            episodes=3,
            out=out,
            progress=False,
            snapshots=0,
        )
        diag = json.loads((out / "summary.json").read_text())["reward_diagnostics"]
        assert {"reward_saturated_frac", "reward_spread", "reward_rank_corr"} <= set(diag)
        # g along the trained policy's own episodes and along the demonstrator's (tanh-bounded)
        assert -1.0 <= diag["reward_mean_policy"] <= 1.0
        assert -1.0 <= diag["reward_mean_demonstrations"] <= 1.0
        rows = list(csv.DictReader((out / "curve.csv").open()))
        assert rows[0]["reward_spread"] != ""  # episode 1 is a scheduled reward step
    constant = json.loads((tmp_path / "constant-reward" / "summary.json").read_text())
    assert constant["reward_diagnostics"]["reward_degenerate"]
    assert constant["reward_diagnostics"]["reward_mean_policy"] == 1.0  # +1 on every state
    assert constant["reward_diagnostics"]["reward_mean_demonstrations"] == 1.0
    frozen = json.loads((tmp_path / "frozen-reward" / "summary.json").read_text())
    frozen = frozen["reward_diagnostics"]  # a random g: the two sets of states score apart
    assert frozen["reward_mean_policy"] != frozen["reward_mean_demonstrations"]


def test_default_rpcl_saturates_on_its_first_phi_step():
    """The measured problem the designs address: g ≡ −1 on MountainCar after one step."""
    task = load_task("mountaincar")
    from controllers import load_demonstrator

    demos = OnlineDemonstrations(task, load_demonstrator("energy", task))
    learner = RPCL(task, default_config("mountaincar", episodes=2), demos, seed=0)
    stats = learner.train_episode()
    assert stats["reward_saturated_frac"] == 1.0 and stats["reward_degenerate"]


def test_initial_log_std_sets_a_continuous_policys_exploration():
    task = load_task("mountaincar-continuous")
    wide = RPCL(task, default_config("mountaincar", init_log_std=1.0, reward_source="env"), None)
    obs = torch.as_tensor(task.observe(task.evaluation_states(5)), dtype=torch.float32)
    std = wide.policy.distribution(obs).base_dist.scale
    np.testing.assert_allclose(std.detach().numpy(), np.e, rtol=0.2)  # bias 1 plus small weights
    with pytest.raises(ConfigError, match="init_log_std"):
        default_config("mountaincar", init_log_std=3.0)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["train", "cartpole", "--demonstrator", "lqr-paper", "--set", "reward_grad_clip=0"],
            "reward_grad_clip",
        ),
        (
            ["train", "cartpole", "--demonstrator", "lqr-paper", "--set", "reward_l2=-1"],
            "reward_l2",
        ),
        (
            [
                "train",
                "cartpole",
                "--demonstrator",
                "lqr-paper",
                "--set",
                "reward_step_scale=horizon",
                "--set",
                "gammas=0.9,1.0",
            ],
            "reward_step_scale",
        ),
    ],
)
def test_bad_reward_options_exit_2_and_write_nothing(run_cli, tmp_path, argv, message):
    out = tmp_path / "run"
    rc, _, err = run_cli(*argv, "--episodes", "2", "--out", out)
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
