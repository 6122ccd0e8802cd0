"""Runs stored before an option was retired still load, so their report's figures (reward
surfaces, reward scale, filmstrips) render as before: a checkpoint's config holding
``s0 = "sample"`` (the option's one value) is read without it."""

from __future__ import annotations

import pytest

from rpcl.config import ConfigError, RPCLConfig, make_config


def test_a_retired_option_at_its_one_value_is_dropped():
    assert make_config({"s0": "sample", "gamma": 0.9}) == RPCLConfig(gamma=0.9)


def test_a_retired_option_at_another_value_is_still_refused():
    with pytest.raises(ConfigError, match="s0"):
        make_config({"s0": "fixed"})
