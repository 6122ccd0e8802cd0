"""Validation before any work: one typed schema for suite files, ``--set`` and demonstrator
parameters; the first problem as file, key, value and why; exit 2; ``--out`` untouched."""

from __future__ import annotations

import json
import time
from datetime import timedelta
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.suite import SuiteError, expand, parse_suite
from robots import RobotError, load_task
from rpcl.config import PAPER_LITERAL, ConfigError, make_config, parse_overrides
from rpcl.schema import SchemaError, parse_assignments, parse_text

GOOD = """
name = "v"
seeds = [0]
eval_states = 5
[[group]]
methods = ["rpcl"]
[[robot]]
task = "cartpole"
demonstrator = "lqr"
episodes = 3
"""


def _tree(path: Path) -> dict[str, bytes] | None:
    """Every file under ``path`` with its bytes (None: ``path`` does not exist)."""
    if not path.exists():
        return None
    return {str(p.relative_to(path)): p.read_bytes() for p in path.rglob("*") if p.is_file()}


# -- suite files ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("seeds = [0]", 'seeds = "01"'), 'seeds = "01": expected a list of integers'),
        (("seeds = [0]", "seeds = [0.7]"), "seeds = [0.7]: expected a list of integers"),
        (("seeds = [0]", "seeds = [true]"), "seeds = [true]: expected a list of integers"),
        (("seeds = [0]", "seeds = [1, 1]"), "seeds must be distinct"),
        (("eval_states = 5", "eval_states = 5000"), "eval_states = 5000: must be in [1, 1000]"),
        (("eval_states = 5", "eval_states = 2.5"), "eval_states = 2.5: expected an integer"),
        (("eval_states = 5", 'eval_states = "5"'), 'eval_states = "5": expected an integer'),
        (("episodes = 3", 'episodes = "3"'), '(cartpole): episodes = "3": expected an integer'),
        (("episodes = 3", "episodes = 0"), "episodes = 0: must be at least 1"),
        (("episodes = 3", "episode_s = nan"), "episode_s = nan: expected a finite number"),
        (("episodes = 3", "eval_states = 0"), "(cartpole): eval_states = 0: must be in [1, 1000]"),
        (("seeds = [0]", "checkpoint_every_s = inf"), "checkpoint_every_s = inf"),
        (("seeds = [0]", "workers = 0"), "workers = 0: must be at least 1"),
        (("episodes = 3", "overrides = { reward_lr = inf }"), "reward_lr = inf: expected a finite"),
        (("episodes = 3", 'overrides = { rho = "0.5" }'), 'rho = "0.5": expected a finite number'),
        (("episodes = 3", "overrides = { episodes = 2.0 }"), "episodes = 2.0: expected an integer"),
        (("episodes = 3", "overrides = { typo = 1 }"), "typo = 1: unknown hyper-parameter"),
        (("episodes = 3", 'overrides = { paper_literal = "maybe" }'), "expected true or false"),
        (('methods = ["rpcl"]', 'methods = "rpcl"'), 'methods = "rpcl": expected a list'),
        (('methods = ["rpcl"]', "methods = []"), "methods = []: must not be empty"),
        (("[[group]]", "[[group]]\nepisodes = 2.5"), "episodes = 2.5: episodes must be a posit"),
        (("[[group]]", "[[group]]\nbogus = 1"), "[[group]] #1: bogus = 1: unknown key"),
        (('task = "cartpole"', "task = 3"), "[[robot]] #1: task = 3: expected a string"),
        (("seeds = [0]", "seeds = [0]\nextra = 1"), "extra = 1: unknown top-level key"),
        (
            (
                "episodes = 3",
                'surface = { x = "x", y = "theta", x_range = [1, -1], y_range = [0, 1] }',
            ),
            "surface.x_range = [1, -1]: a range [low, high] needs low < high",
        ),
        (("episodes = 3", 'surface = { x = "x" }'), "surface.y = (missing): a surface needs"),
    ],
)
def test_a_bad_value_is_reported_with_file_key_value_and_why(edit, message):
    text = GOOD.replace(*edit)
    assert text != GOOD
    with pytest.raises(SuiteError) as err:
        expand(parse_suite(text, source="my.toml"))
    assert str(err.value).startswith("my.toml: ") and message in str(err.value), err.value
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('task = "cartpole"', 'task = "cartpol"'), 'task = "cartpol": unknown robot; registered'),
        (('methods = ["rpcl"]', 'methods = ["rcpl"]'), 'methods: "rcpl": unknown method; known'),
        (('demonstrator = "lqr"', 'demonstrator = "lqq"'), '"lqq": unknown demonstrator'),
        (('demonstrator = "lqr"', 'demonstrator = "energy"'), '"energy" does not drive this'),
        (("[[group]]", '[[group]]\nrobots = ["walker"]'), 'robot "walker" has no [[robot]] block'),
        (('demonstrator = "lqr"', ""), "learns from demonstrations; name one of lqr"),
        (
            (
                "episodes = 3",
                'surface = { x = "x", y = "phi", x_range = [-1, 1], y_range = [0, 1] }',
            ),
            'surface: "phi" is not an observation of cartpole; its observations: x, ',
        ),
        (
            (
                'methods = ["rpcl"]\n[[robot]]\ntask = "cartpole"\ndemonstrator = "lqr"',
                'methods = ["maxent"]\n[[robot]]\ntask = "cartpole"',
            ),
            "the suite has no cell to run (cartpole: maxent skipped",
        ),
        (("rho", "rho"), None),  # the good suite itself expands
    ],
)
def test_every_name_is_resolved(edit, message):
    text = GOOD.replace(*edit)
    if message is None:
        assert len(expand(parse_suite(text)).cells) == 2
        return
    with pytest.raises(SuiteError, match=None) as err:
        expand(parse_suite(text, source="my.toml"))
    assert message in str(err.value), err.value


def test_a_suite_whose_names_are_all_misspelt_fails_before_any_work(tmp_path, run_cli):
    suite = tmp_path / "typo.toml"
    suite.write_text(GOOD.replace('"cartpole"', '"cartpoel"').replace('"rpcl"', '"rpcll"'))
    out = tmp_path / "results"
    rc, _, err = run_cli("bench", "--preset", suite, "--out", out)
    assert rc == 2 and "unknown robot" in err and str(suite) in err and "Traceback" not in err
    assert not out.exists()
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    before = _tree(out)
    rc, _, err = run_cli("bench", "--preset", suite, "--out", out)
    assert rc == 2 and _tree(out) == before  # exactly as it was


# -- --set ----------------------------------------------------------------------------------
def test_set_grammar_one_form_for_all():
    assert parse_overrides(['stop="utility"']) == parse_overrides(["stop=utility"])
    assert parse_overrides(["stop=utility"]) == {"stop": "utility"}
    assert parse_overrides(["gammas=0.9,0.995"]) == {"gammas": (0.9, 0.995)}
    assert parse_overrides(["gammas=[0.9, 0.995]"]) == {"gammas": (0.9, 0.995)}
    assert parse_overrides(["policy_hidden=[64,64]", "rho=0"]) == {
        "policy_hidden": (64, 64),
        "rho": 0.0,
    }
    assert parse_overrides(["paper_literal=true"]) == PAPER_LITERAL
    assert parse_overrides(["paper_literal=true", "entropy_coef=0.5"])["entropy_coef"] == 0.5
    assert parse_overrides(["paper_literal=false"]) == {}
    from rpcl.baselines import parse_overrides as method_overrides

    assert method_overrides("maxent", ["bins=30,30", "maxent_policy=soft", "rho=0.5"]) == {
        "bins": (30, 30),
        "maxent_policy": "soft",
        "rho": 0.5,
    }


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("paper_literal=maybe", "--set paper_literal=maybe: expected true or false"),
        ("paper_literal=1", "expected true or false"),
        ("reward_lr=inf", "--set reward_lr=inf: expected a finite number"),
        ("reward_lr=NaN", "expected a finite number"),
        ("episodes=1.5", "--set episodes=1.5: expected an integer"),
        ('episodes="3"', "expected an integer"),
        ("advantage_norm=yes", "expected true or false"),
        ("gammas=0.9,x", "expected a list of finite numbers"),
        ("policy_hidden=[32.5]", "expected a list of integers"),
        ("nosuch=1", "--set nosuch: unknown hyper-parameter; known: "),
        ("rho", "expects key=value"),
        ("rho=1" + "0" * 400, "expected a finite number"),
        ("episodes=" + "9" * 5000, "expected an integer"),
        ("policy_hidden=" + "[" * 5000, "expected a list of integers"),
    ],
)
def test_set_refuses_with_key_value_and_why(item, message):
    with pytest.raises(ConfigError) as err:
        parse_overrides([item])
    text = str(err.value)
    assert message in text and "\n" not in text and "9" * 100 not in text  # values cut short


def test_set_ranges_are_validate_s(run_cli, tmp_path):
    with pytest.raises(ConfigError, match="at least one hidden layer"):
        make_config(parse_overrides(["policy_hidden=[]"]))
    out = tmp_path / "run"
    for argv, message in (
        (["--set", "policy_hidden=[]"], "policy_hidden=(): at least one hidden layer"),
        (["--set", "reward_lr=inf"], "expected a finite number"),
        (["--set", "paper_literal=maybe"], "expected true or false"),
        (["--set", "episodes=0", "--episodes", "2"], "E is given twice"),
        (["--set", "episodes=0"], "episodes=0: must be >= 1"),
        (["--method", "nope"], "unknown method 'nope'"),
        (["--demonstrator", "nosuch"], "unknown demonstrator 'nosuch'"),
    ):
        rc, _, err = run_cli("train", "cartpole", "--demonstrator", "lqr", "--out", out, *argv)
        assert rc == 2 and message in err and "Traceback" not in err, (argv, err)
        assert not out.exists()  # nothing left behind


def test_demonstrator_parameters_are_typed(run_cli, tmp_path):
    rc, _, err = run_cli("eval", "cartpole", "--policy", "lqr", "--set", "r=abc")
    assert rc == 2 and "--set r=abc: expected a finite number" in err
    rc, _, err = run_cli("eval", "cartpole", "--policy", "lqr", "--set", "q_weights=[1,2,3,x]")
    assert rc == 2 and "q_weights" in err
    rc, _, err = run_cli("eval", "cartpole", "--policy", "lqr", "--set", "gain=2")
    assert (
        rc == 2
        and "--set gain: unknown parameter of demonstrator 'lqr'; known: q_weights, r" in err
    )
    rc, _, err = run_cli(
        "eval", "cartpole", "--policy", "lqr", "--episodes", "2", "--set", "r=2", "--set",
        "q_weights=1,1,1,1",
    )  # fmt: skip
    assert rc == 0, err
    out_file = tmp_path / "d.npz"
    rc, _, err = run_cli("record", "cartpole", "--demonstrator", "lqr", "--episodes", "1",
                         "--out", out_file, "--set", "r=true")  # fmt: skip
    assert rc == 2 and "expected a finite number" in err and not out_file.exists()


def test_rerunning_a_finished_run_with_fewer_episodes_refuses(run_cli, tmp_path):
    out = tmp_path / "run"
    base = ["train", "cartpole", "--method", "ac-env", "--out", out]
    rc, _, err = run_cli(*base, "--episodes", "3")
    assert rc == 0, err
    before = _tree(out)
    rc, _, err = run_cli(*base, "--episodes", "2")
    assert rc == 2 and "already trained for 3 episodes, more than E = 2" in err
    assert _tree(out) == before
    assert json.loads((out / "config.json").read_text())["config"]["episodes"] == 3


# -- fuzz -----------------------------------------------------------------------------------
_FUZZ = settings(max_examples=300)  # the conftest profile: derandomized
_KEYS = ["rho", "episodes", "gammas", "policy_hidden", "stop", "paper_literal", "advantage_norm"]


@_FUZZ
@given(
    st.lists(
        st.tuples(st.sampled_from([*_KEYS, "nosuch", ""]), st.sampled_from(["=", ":", ""]),
                  st.text(max_size=12)),
        max_size=4,
    )
)  # fmt: skip
def test_fuzz_set_grammar(items):
    pairs = [k + sep + v for k, sep, v in items]
    try:
        values = parse_overrides(pairs)
    except ConfigError:
        return
    try:
        make_config(values)
    except ConfigError:
        pass


@_FUZZ
@given(st.text(max_size=20), st.sampled_from([int, float, bool, str, tuple[int, ...],
                                              tuple[float, ...] | None,
                                              Literal["none", "utility"]]))  # fmt: skip
def test_fuzz_parse_text(text, annotation):
    try:
        parse_text(text, annotation)
    except SchemaError:
        pass
    with pytest.raises(SchemaError):
        parse_assignments([f"k{text}=1"], {}, "key")


_TOML_VALUE = st.one_of(
    st.integers(-3, 5000).map(str),
    st.floats(allow_nan=True).map(lambda x: repr(x).replace("inf", "inf")),
    st.sampled_from(['"01"', '"x"', "true", "[]", "[0.7]", "[0, 0]", '["rpcl"]', "{}",
                     '{ reward_lr = inf }', '{ a = 1 }', '"default"', "[1, \"a\"]"]),
)  # fmt: skip
FUZZ_SUITE = GOOD.replace(
    "[[group]]", '[variants]\nv = { rho = 0.5 }\n[[group]]\nvariants = ["v"]'
).replace("episodes = 3", "episodes = 3\noverrides = { reward_steps = 1 }")
_SLOTS = ["seeds = [0]", "eval_states = 5", 'methods = ["rpcl"]', 'task = "cartpole"',
          'demonstrator = "lqr"', "episodes = 3", "rho = 0.5", "reward_steps = 1",
          'variants = ["v"]', "overrides = { reward_steps = 1 }"]  # fmt: skip


def test_the_fuzzed_suite_is_good():
    assert len(expand(parse_suite(FUZZ_SUITE)).cells) == 2


@_FUZZ
@given(st.lists(st.tuples(st.sampled_from(_SLOTS), _TOML_VALUE), min_size=1, max_size=3))
def test_fuzz_suite_values(edits):
    text = FUZZ_SUITE
    for slot, value in edits:
        text = text.replace(slot, f"{slot.split(' = ')[0]} = {value}")
    try:
        expand(parse_suite(text))
    except SuiteError:
        pass


@_FUZZ
@given(st.integers(0, 200), st.integers(0, 40), st.text(max_size=8))
def test_fuzz_suite_text(start, length, insert):
    text = FUZZ_SUITE[:start] + insert + FUZZ_SUITE[start + length :]
    try:
        expand(parse_suite(text))
    except RobotError:  # SuiteError is a RobotError
        pass


@pytest.mark.parametrize("command", [[], ["eval"], ["train"], ["bench"], ["record"]])
def test_help_states_the_exit_codes(run_cli, command):
    rc, out, _ = run_cli(*command, "--help")
    assert rc == 0 and "exit status:" in out
    for code in ("0 ", "1 ", "2 ", "130"):
        assert f"\n  {code}" in out
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert "### Exit status" in readme and "| 130 | interrupted" in readme


@pytest.mark.parametrize(("error", "code"), [(RobotError("boom"), 2), (KeyboardInterrupt(), 130)])
def test_a_run_stopped_before_its_first_episode_leaves_no_out(run_cli, tmp_path, monkeypatch,
                                                              error, code):  # fmt: skip
    from rpcl.learner import RPCL

    def fail(self, *args, **kwargs):
        raise error

    monkeypatch.setattr(RPCL, "train", fail)
    out = tmp_path / "run"
    rc, _, _ = run_cli("train", "cartpole", "--method", "ac-env", "--out", out)
    assert rc == code and not out.exists()
    out.mkdir()
    (out / "mine.txt").write_text("x")
    rc, _, _ = run_cli("train", "cartpole", "--method", "ac-env", "--out", out)
    assert rc == code and _tree(out) == {"mine.txt": b"x"}  # exactly as it was


def test_a_demonstrator_name_is_resolved_even_where_unused(run_cli, tmp_path):
    out = tmp_path / "run"
    rc, _, err = run_cli("train", "cartpole", "--method", "ac-env", "--demonstrator", "lqq",
                         "--out", out)  # fmt: skip
    assert rc == 2 and "unknown demonstrator 'lqq' for cartpole; available: lqr" in err
    rc, _, err = run_cli("train", "cartpole", "--method", "ac-env", "--demonstrator", "energy",
                         "--out", out)  # fmt: skip
    assert rc == 2 and "unknown demonstrator 'energy'" in err and not out.exists()


_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner,
                                                                  max_size=2),
    max_leaves=8,
)  # fmt: skip
_TYPES = [int, float, bool, str, tuple[int, ...], tuple[float, float], list[str],
          dict[str, float], float | None, tuple[float, ...] | None, Literal["a", "b"],
          Literal["x"] | None]  # fmt: skip


@_FUZZ
@given(_VALUES, st.sampled_from(_TYPES))
def test_fuzz_check_value(value, annotation):
    from rpcl.schema import check_value

    try:
        check_value(value, annotation)
    except SchemaError:
        pass


@_FUZZ
@given(
    st.sampled_from(["rpcl", "bc", "gail", "max-margin", "maxent"]),
    st.lists(st.tuples(st.sampled_from(["bins", "disc_hidden", "bc_lr", "demo_episodes",
                                        "maxent_policy", "rho", "nope"]),
                       st.text(max_size=10)), max_size=3),
)  # fmt: skip
def test_fuzz_method_settings(method, items):
    from robots import load_task
    from rpcl.baselines import baseline_config
    from rpcl.baselines import parse_overrides as method_overrides

    try:
        values = method_overrides(method, [f"{k}={v}" for k, v in items])
        if method != "rpcl":
            baseline_config(load_task("cartpole"), method, values)
    except RobotError:
        pass


def test_unreadable_suite_files(tmp_path, run_cli):
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xcf\xff\x00garbage")
    folder = tmp_path / "d.toml"
    folder.mkdir()
    for path, message in ((binary, "cannot read the suite file"), (folder, "is not a file")):
        rc, _, err = run_cli("bench", "--preset", path, "--out", tmp_path / "out")
        assert rc == 2 and message in err and str(path) in err
    assert not (tmp_path / "out").exists()


# -- depth and size limits (each refused in one line before any work) -----------------------
def _nested(depth: int, kind: str) -> str:
    """A TOML value nested ``depth`` arrays, inline tables or both (alternating) deep."""
    opens, closes = [], []
    for i in range(depth):
        table = kind == "table" or (kind == "mixed" and i % 2)
        opens.append("{ a = " if table else "[")
        closes.append(" }" if table else "]")
    return "".join(opens) + "1" + "".join(reversed(closes))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("seeds = [0]", "seeds = " + _nested(5000, "array")), "nested more than 64 arrays"),
        (("seeds = [0]", "x = " + _nested(5000, "table")), "nested more than 64 arrays"),
        (("episodes = 3", "episodes = 99999999999999999999"), "must be at most 10000000"),
        (("[[group]]", "[[group]]\nepisodes = 10000001"), "at most 10000000 episodes"),
        (("seeds = [0]", "seeds = [4294967296]"), "seeds must be in [0, 4294967295]"),
        (("seeds = [0]", f"seeds = {list(range(1001))}"), "at most 1000 seeds"),
        (("seeds = [0]", "workers = 1000000000000000000000000000000"), "must be at most 1024"),
        (("episodes = 3", "overrides = { policy_hidden = [1000000000000] }"), "at most 4096"),
        (("episodes = 3", "overrides = { reward_steps = 1000000000000 }"), "at most 100000"),
        (("episodes = 3", "overrides = { demo_episodes = 1000000000000 }",
          'methods = ["rpcl"]', 'methods = ["bc"]'), "demo_episodes=1000000000000: must be at"),
        (
            ("[[group]]", "[variants]\n" + "\n".join(f"v{i} = {{}}" for i in range(1001))
             + "\n[[group]]"),
            "1001 variants; a suite defines at most 1000",
        ),
        (
            ("seeds = [0]", f"seeds = {list(range(1000))}",
             "[[group]]", "[variants]\n" + "\n".join(f"v{i} = {{}}" for i in range(30))
             + "\n[[group]]\nvariants = " + json.dumps([f"v{i}" for i in range(30)])),
            "the groups ask for 30000 training cells",
        ),
        (("seeds = [0]", "seeds = [0]\n#" + "x" * 1_000_000), "a suite file holds at most"),
    ],
)  # fmt: skip
def test_depth_and_size_limits_of_a_suite(tmp_path, run_cli, edit, message):
    text = GOOD
    for old, new in zip(edit[::2], edit[1::2], strict=True):
        text = text.replace(old, new)
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    start = time.perf_counter()
    rc, _, err = run_cli("bench", "--preset", path, "--out", out)
    assert rc == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and str(path) in err
    assert not out.exists()
    assert time.perf_counter() - start < 30  # refused before any work (316 s before)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("expect = 5\n", "expect = 5: expected [[expect]] tables"),
        ("meta = 5\n[[expect]]\nrobot = 'cartpole'\n", "meta = 5: expected a [meta] table"),
        ("x = " + _nested(5000, "array") + "\n", "nested more than 64 arrays or tables"),
        ("x = " + _nested(5000, "table") + "\n", "nested more than 64 arrays or tables"),
        ("[[expect]]\nrobot = 'cartpole'\nop = '>='\nvalue = 'x'\n",
         "expectation 1: key value='x': expected a finite number"),
        ("[[expect]]\nrobot = 1\n", "expectation 1: key robot=1: expected a string"),
    ],
)  # fmt: skip
def test_a_malformed_reference_file_is_one_line(tmp_path, run_cli, text, message):
    from tests.helpers import fake_store

    ref = tmp_path / "ref.toml"
    ref.write_text(text)
    fake_store(tmp_path / "out", [np.ones(10)])
    rc, _, err = run_cli("bench", "check", "--against", ref, "--out", tmp_path / "out")
    assert rc == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "policy_hidden=[1000000000000]"], "policy_hidden=(1000000000000,): must be"),
        (["--set", "reward_hidden=[1000000000000]"], "at most 4096 units per layer"),
        (["--set", "critic_hidden=[1000000000000]"], "at most 4096 units per layer"),
        (["--set", "policy_hidden=[8,8,8,8,8,8,8,8,8]"], "at most 8 hidden layers"),
        (["--set", "reward_steps=1000000000000"], "reward_steps=1000000000000: must be at most"),
        (["--episodes", "100000000000000000000"], "episodes=100000000000000000000: must be"),
        (["--method", "bc", "--set", "demo_episodes=1000000000000"], "must be at most 100000"),
    ],
)
def test_sizes_have_a_documented_maximum(tmp_path, run_cli, args, message):
    out = tmp_path / "run"
    rc, _, err = run_cli("train", "cartpole", "--demonstrator", "lqr", "--out", out, *args)
    assert rc == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_checkpoint_config_beyond_a_size_is_refused(tmp_path, cartpole):
    import torch

    from rpcl.checkpoint import FORMAT, FORMAT_VERSION, CheckpointError, load_policy

    path = tmp_path / "wide.pt"
    torch.save({"format": FORMAT, "format_version": FORMAT_VERSION,
                "learner": {"task": "cartpole", "config": {"policy_hidden": [10**12]},
                            "policy": {}}}, path)  # fmt: skip
    with pytest.raises(CheckpointError, match=r"policy_hidden=.*at most 4096"):
        load_policy(path, cartpole)


# -- the fuzz of depth and size: nesting to 10 000 levels, integers to 10**30 -------------
# Bounded in CI: a fixed number of derandomized examples, each within the deadline.
_LIMITS = settings(max_examples=150, deadline=timedelta(seconds=5))


def _integer_fields() -> list[str]:
    from benchmarks.suite import override_types

    return sorted(k for k, t in override_types().items()
                  if t is int or t == tuple[int, ...])  # fmt: skip


@_LIMITS
@given(
    slot=st.sampled_from(_SLOTS),
    depth=st.integers(1, 10_000),
    kind=st.sampled_from(["array", "table", "mixed"]),
)
def test_fuzz_suite_nesting(slot, depth, kind):
    text = FUZZ_SUITE.replace(slot, f"{slot.split(' = ')[0]} = {_nested(depth, kind)}")
    try:
        expand(parse_suite(text))
    except SuiteError as exc:
        assert "\n" not in str(exc)


@_LIMITS
@given(depth=st.integers(1, 10_000), kind=st.sampled_from(["array", "table", "mixed"]))
def test_fuzz_reference_nesting(tmp_path, depth, kind):
    from benchmarks.check import CheckError, load_reference

    ref = tmp_path / "ref.toml"
    ref.write_text(f"[[expect]]\nrobot = 'cartpole'\nop = '>='\nvalue = {_nested(depth, kind)}\n")
    with pytest.raises(CheckError):
        load_reference(ref)


@_LIMITS
@given(
    key=st.sampled_from(_integer_fields()),
    value=st.integers(-(10**30), 10**30) | st.integers(-3, 3000),
    as_list=st.booleans(),
    method=st.sampled_from(["rpcl", "bc", "gail", "max-margin", "maxent"]),
)
def test_fuzz_integer_fields_to_1e30(key, value, as_list, method):
    """Every integer field, in --set and in a suite: refused in one line or within its
    documented maximum (never a crash, an allocation or a run without end)."""
    from rpcl.baselines import baseline_config
    from rpcl.baselines import parse_overrides as method_overrides
    from rpcl.config import size_problem

    written = json.dumps([value] if as_list else value)
    try:
        values = method_overrides(method, [f"{key}={written}"])
        if method == "rpcl":
            make_config(values)
        else:
            baseline_config(load_task("mountaincar" if method == "maxent" else "cartpole"),
                            method, values)  # fmt: skip
    except RobotError as exc:
        assert "\n" not in str(exc)
    else:
        assert size_problem(key, values.get(key)) is None
    text = FUZZ_SUITE.replace("reward_steps = 1", f"{key} = {written}")
    try:
        expand(parse_suite(text))
    except RobotError as exc:
        assert "\n" not in str(exc)
