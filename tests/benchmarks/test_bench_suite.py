"""Benchmark suites: TOML parsing, cell expansion, skips with notes, hashes, presets (the
refusals of bad suites: test_input_validation.py)."""

from __future__ import annotations

import pytest

from benchmarks.suite import (
    DEMONSTRATOR_PREFIX,
    SuiteError,
    expand,
    load_suite,
    parse_suite,
    preset_names,
    source_hash,
)

SUITE = """
name = "t"
seeds = [0, 1]
eval_states = 20

[variants]
"gamma-0.9" = { gammas = [0.9] }
"gamma-0.9-0.995" = { gammas = [0.9, 0.995] }
literal = { paper_literal = true }

[[group]]
methods = ["rpcl", "ac-env"]

[[group]]
methods = ["rpcl"]
variants = ["gamma-0.9", "gamma-0.9-0.995", "literal"]

[[robot]]
task = "cartpole"
demonstrator = "lqr-paper"
demonstrators = ["lqr"]
episodes = 7
"""


def test_parse_and_expand_cells():
    suite = parse_suite(SUITE)
    assert suite.seeds == (0, 1)
    assert suite.robots[0].demonstrators == ("lqr-paper", "lqr")
    exp = expand(suite)
    cells = {(c.robot, c.method, c.variant, c.seed): c for c in exp.cells}
    demos = [c for c in exp.cells if c.kind == "demonstrator"]
    assert sorted(c.method for c in demos) == [
        DEMONSTRATOR_PREFIX + "lqr",
        "demonstrator:lqr-paper",
    ]
    assert all(c.seed == 0 and c.eval_states == 20 for c in demos)
    train = [c for c in exp.cells if c.kind == "train"]
    # rpcl default (= gamma-0.9-0.995, an alias), ac-env, rpcl gamma-0.9, rpcl literal; 2 seeds
    assert len(train) == 4 * 2
    rpcl = cells[("cartpole", "rpcl", "default", 1)]
    assert rpcl.aliases == ("gamma-0.9-0.995",)
    assert rpcl.demonstrator == "lqr-paper" and rpcl.episodes == 7
    assert cells[("cartpole", "ac-env", "default", 0)].demonstrator is None  # env reward
    assert cells[("cartpole", "rpcl", "gamma-0.9", 0)].config["gammas"] == [0.9]
    literal = cells[("cartpole", "rpcl", "literal", 0)].config
    assert literal["reward_scale"] == "none" and literal["inventory"] == "returns"
    assert exp.notes == []
    assert len({c.cell_id for c in exp.cells}) == len(exp.cells)


def test_hash_covers_config_and_source():
    a, b = (c for c in expand(parse_suite(SUITE)).cells if c.method == "ac-env")
    assert a.config_hash("src1") != b.config_hash("src1")  # seeds differ
    assert a.config_hash("src1") != a.config_hash("src2")  # code differs
    assert a.config_hash("src1") == a.config_hash("src1")
    h = source_hash()
    assert len(h) == 16 and h == source_hash()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[robot]]\ntask='cartpole'\nbogus=1", "unknown key"),
        ("nope = 1\n[[robot]]\ntask='cartpole'", "unknown top-level"),
        ("[[group]]\nmethods=['rpcl']\nvariants=['v']\n[[robot]]\ntask='cartpole'", "undefined"),
        ("seeds = []\n[[robot]]\ntask='cartpole'", "seeds"),
        ("name = 'x'", "at least one"),
        ("[[robot]", "not valid TOML"),
    ],
)
def test_bad_suites_raise(text, message):
    with pytest.raises(SuiteError, match=message):
        parse_suite(text)


def test_bad_override_fails_before_running():
    text = SUITE.replace('"gamma-0.9" = { gammas = [0.9] }', '"gamma-0.9" = { gamma = 7.0 }')
    with pytest.raises(SuiteError, match="bad configuration"):
        expand(parse_suite(text))


def test_presets_parse_and_expand():
    assert {"quick", "paper"} <= set(preset_names())
    quick = expand(load_suite("quick"))
    robots = {c.robot for c in quick.cells}
    assert {"cartpole", "mountaincar", "mountaincar-continuous"} <= robots
    train = {(c.robot, c.method, c.variant, c.seed) for c in quick.cells if c.kind == "train"}
    for robot in ("cartpole", "mountaincar"):
        for method in ("rpcl", "ac-env"):
            assert {(robot, method, "default", s) for s in (0, 1)} <= train
        for method in ("rpcl-rho0", "constant-reward", "frozen-reward", "bc", "gail"):
            assert (robot, method, "default", 0) in train
        assert (robot, "max-margin", "default", 0) in train
        assert (robot, "rpcl", "paper-literal", 0) in train
    assert ("mountaincar", "maxent", "default", 0) in train
    assert not any(t[:2] == ("cartpole", "maxent") for t in train)
    assert any("maxent skipped" in n for n in quick.notes)
    # MountainCar-continuous trains only the PPO rows (AC does not reach its goal): RPCL,
    # its controls with the same learner, and PPO on the environment reward
    mcc = {
        (c.method, c.variant, c.config["policy_learner"])
        for c in quick.cells
        if c.robot == "mountaincar-continuous" and c.kind == "train"
    }
    controls = ("rpcl-rho0", "constant-reward", "frozen-reward")
    assert mcc == {("rpcl", "recommended-ppo", "ppo"), ("ac-env", "ppo", "ppo")} | {
        (m, "recommended-ppo", "ppo") for m in controls
    }
    if "walker" in robots:  # registered on this installation
        assert {t[1] for t in train if t[0] == "walker"} == {"rpcl", "ac-env"}
    if "crazyflie" in robots:
        assert {t[1] for t in train if t[0] == "crazyflie"} == {"rpcl", "ac-env"}
        assert "demonstrator:mpc" in {c.method for c in quick.cells}
    paper = load_suite("paper")
    assert paper.seeds == (0, 1, 2, 3, 4) and paper.eval_states == 1000
    cells = expand(paper).cells
    gammas = {tuple(c.config["gammas"]) for c in cells if c.method == "rpcl"}
    assert {(0.9,), (0.995,), (0.9, 0.995), (0.9, 0.99, 0.995)} <= gammas
    carts = [c for c in cells if c.robot == "cartpole" and c.kind == "train"]
    assert {c.episodes for c in carts if c.method == "rpcl"} == {5000}


def test_quick_preset_runs_the_papers_budgets():
    """The quick preset trains at the paper's budgets E (as the paper preset states them); only
    seeds, methods, evaluation states and the walker's K are cut: K = 150 φ steps per reward
    update, the stated reduction from the paper's 200 (the paper preset keeps 200) that fits
    the 30 min target (presets/quick.toml, header); and MountainCar-continuous' PPO rows run
    E = 100 (the header states it). walker-fallcost is the walker with another env reward."""
    paper = [c for c in expand(load_suite("paper")).cells if c.method == "rpcl"]
    paper_e = {c.robot: c.episodes for c in paper}
    assert {c.config["reward_steps"] for c in paper if c.robot == "walker"} == {200}
    quick = [c for c in expand(load_suite("quick")).cells if c.method in ("rpcl", "ac-env")]
    assert quick
    paper_e["walker-fallcost"] = paper_e["walker"]
    for cell in quick:
        if cell.robot == "mountaincar-continuous":
            assert cell.episodes == 100 and cell.config["policy_learner"] == "ppo", cell.label
            continue
        assert cell.episodes == paper_e[cell.robot], cell.label
        if cell.robot == "walker":
            assert cell.config["reward_steps"] == 150, cell.label


def test_preset_path_and_unknown(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(SUITE)
    assert load_suite(str(path)).name == "t"
    with pytest.raises(SuiteError, match="unknown preset"):
        load_suite("no-such-preset")


def test_group_seeds_episodes_robots_and_unsupported_methods():
    suite = parse_suite(
        """
        name = "g"
        seeds = [0, 1, 2]
        eval_states = 5
        [[group]]
        methods = ["rpcl"]
        [[group]]
        methods = ["bc", "maxent"]
        seeds = [0]
        episodes = "default"
        [[group]]
        methods = ["ac-env"]
        seeds = [1]
        episodes = { mountaincar = 4 }
        robots = ["mountaincar"]
        [[robot]]
        task = "cartpole"
        demonstrator = "lqr-paper"
        episodes = 7
        [[robot]]
        task = "mountaincar"
        demonstrator = "energy"
        episodes = 9
        [[robot]]
        task = "mountaincar-continuous"
        demonstrator = "energy"
        methods = []
        """
    )
    exp = expand(suite)
    cells = {(c.robot, c.method, c.seed): c for c in exp.cells if c.kind == "train"}
    assert {s for (r, m, s) in cells if (r, m) == ("cartpole", "rpcl")} == {0, 1, 2}
    assert cells[("cartpole", "bc", 0)].episodes == 100  # BC's own default, not E = 7
    assert cells[("mountaincar", "maxent", 0)].episodes == 200
    assert ("cartpole", "maxent", 0) not in cells
    assert any(n.startswith("cartpole: maxent skipped") for n in exp.notes)
    assert [k for k in cells if k[1] == "ac-env"] == [("mountaincar", "ac-env", 1)]
    assert cells[("mountaincar", "ac-env", 1)].episodes == 4
    assert not any(c.robot == "mountaincar-continuous" and c.kind == "train" for c in exp.cells)
    assert any(c.method == "demonstrator:energy" and c.robot == "mountaincar-continuous"
               for c in exp.cells)  # fmt: skip
    with pytest.raises(SuiteError, match="episodes must be"):
        parse_suite('[[group]]\nmethods=["rpcl"]\nepisodes="x"\n[[robot]]\ntask="cartpole"')
    with pytest.raises(SuiteError, match="seeds must be"):
        parse_suite('[[group]]\nmethods=["rpcl"]\nseeds=[1, 1]\n[[robot]]\ntask="cartpole"')
