"""Choices are ``Literal[...]`` fields: RPCLConfig's and the baselines' allowed values, and
the help of every hyper-parameter, come from the one definition, for the schema (suite
files, stored configurations), ``RPCLConfig`` itself, ``rpcl train --help`` and ``--set``;
a bad choice is one line naming the field, the value and the allowed values."""

from __future__ import annotations

import pytest

from benchmarks.suite import SuiteError, expand, parse_suite
from robots import RobotError
from rpcl.config import ConfigError, make_config
from rpcl.schema import parse_text
from tests.helpers import tiny_suite

CHOICE = "choose one of ['none', 'utility']"


def test_a_choice_is_its_literal_field_in_every_path():
    """The allowed values come from RPCLConfig's annotation: the schema's check (suite files,
    stored configurations), make_config and RPCLConfig itself give the same one line."""
    from rpcl.config import RPCLConfig, config_types
    from rpcl.schema import check_values, choices, describe

    assert choices(config_types()["stop"]) == ("none", "utility")
    assert describe(config_types()["stop"]) == "one of ['none', 'utility']"
    for make in (
        lambda: check_values({"stop": "x"}, config_types(), "hyper-parameter"),
        lambda: make_config({"stop": "x"}),
        lambda: RPCLConfig(stop="x"),
        lambda: RPCLConfig(stop=1),
    ):
        with pytest.raises(RobotError) as err:  # SchemaError, or ConfigError from RPCLConfig
            make()
        text = str(err.value)
        assert text.startswith("hyper-parameter stop=") and text.endswith(CHOICE), text
        assert "\n" not in text
    suite = tiny_suite(methods=("rpcl",), episodes=3) + 'overrides = { stop = "x" }\n'
    with pytest.raises(SuiteError, match=r"stop = \"x\": choose one of \['none', 'utility'\]"):
        expand(parse_suite(suite))


@pytest.mark.parametrize(
    ("method", "name", "allowed"),
    [
        ("bc", "continuous_loss", ["nll", "mse"]),
        ("gail", "gail_reward", ["positive", "negative", "logit"]),
        ("max-margin", "select", ["closest", "last"]),
        ("maxent", "maxent_policy", ["greedy", "soft"]),
    ],
)
def test_a_baseline_choice_is_its_literal_field(method, name, allowed):
    from rpcl.baselines import parse_overrides as method_overrides
    from rpcl.baselines import settings_class

    with pytest.raises(ConfigError) as err:
        method_overrides(method, [f"{name}=x"])
    assert str(err.value) == f"--set {name}=x: choose one of {allowed}"
    with pytest.raises(ConfigError) as err:
        settings_class(method)(**{name: "x"})
    assert str(err.value) == f"hyper-parameter {name}='x': choose one of {allowed}"


def test_every_field_has_a_docstring_and_its_default_reads_back():
    from rpcl.config import RPCLConfig, config_types
    from rpcl.schema import attribute_docs, choices, written

    docs, default = attribute_docs(RPCLConfig), RPCLConfig()
    assert set(docs) == set(config_types()), set(config_types()) ^ set(docs)
    for name, annotation in config_types().items():
        value = getattr(default, name)
        assert parse_text(written(value), annotation) == value, name
        if (allowed := choices(annotation)) is not None:
            assert value in allowed, name


def test_train_help_lists_every_hyper_parameter_from_its_field(run_cli):
    from rpcl.config import RPCLConfig, config_types
    from rpcl.schema import attribute_docs

    rc, out, _ = run_cli("train", "--help")
    assert rc == 0
    flat = " ".join(out.split())
    for name in config_types():
        assert f"\n  {name}=" in out, name
    assert "stop=none (one of ['none', 'utility'])" in flat
    assert "policy_learner=ac (one of ['ac', 'ppo', 'sac', 'dqn'])" in flat
    assert "gammas=[0.9,0.995] (a list of finite numbers)" in flat
    first = " ".join(attribute_docs(RPCLConfig)["reward_rollouts"].split("\n\n")[0].split())
    assert first in flat
    assert "paper_literal=false (true or false) true sets reward_optimizer=sgd" in flat


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("stop=x", "--set stop=x: " + CHOICE),
        ("stop=1", "--set stop=1: " + CHOICE),  # a bare number for a choice of strings
        ("reward_scale=[1]", "--set reward_scale=[1]: choose one of ['none', 'tanh', 'weight"),
    ],
)
def test_set_refuses_a_value_outside_a_choice(run_cli, tmp_path, item, message):
    rc, _, err = run_cli("train", "cartpole", "--demonstrator", "lqr", "--set", item,
                         "--out", tmp_path / "o")  # fmt: skip
    assert rc == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o").exists()
