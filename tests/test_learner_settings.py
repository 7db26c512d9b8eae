"""One definition per setting (c4il_learner.training.settings): `c4il train`'s flags, the bounds validate()
checks and the learner node's ROS parameters (description, range) all come from TrainConfig's
fields."""

from __future__ import annotations

import argparse
import math
from typing import Any

import pytest
import rclpy

from c4il_learner.commands import train as train_cli
from c4il_learner.errors import ConfigError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.settings import Setting, add_flags, default_of, flag_values, settings_of

FLAGGED = [(f, s) for f, s in settings_of(TrainConfig) if s.flag is not None]
BOUNDED = [(f, s) for f, s in settings_of(TrainConfig) if s.bounded]


def test_every_field_is_a_setting_with_a_description() -> None:
    import dataclasses

    names = {f.name for f in dataclasses.fields(TrainConfig)}
    assert {f.name for f, _ in settings_of(TrainConfig)} == names
    assert all(len(s.doc) > 10 and "\n" not in s.doc for _, s in settings_of(TrainConfig))


def _sample_text(name: str, default: object) -> str:
    """A command-line value other than the default, for each kind of setting."""
    if name == "match_overrides":
        return '{"base_offset": true}'
    if isinstance(default, tuple) or name == "expert_joint_names":
        return "3,4" if name == "net_arch" else "a, b"
    if isinstance(default, int):
        return str(default + 1)
    if isinstance(default, float) or name == "tau":
        return "0.25"
    return "something_else"


@pytest.mark.parametrize("field_setting", FLAGGED, ids=[f.name for f, _ in FLAGGED])
def test_each_flag_of_c4il_train_sets_its_field_and_only_it(field_setting: tuple) -> None:
    f, s = field_setting
    parser = argparse.ArgumentParser()
    train_cli.configure(parser)
    default = default_of(f)
    given = [s.flag] if isinstance(default, bool) else [s.flag, _sample_text(f.name, default)]
    values = flag_values(parser.parse_args(given), TrainConfig)
    assert list(values) == [f.name]
    assert values[f.name] != default
    assert flag_values(parser.parse_args([]), TrainConfig) == {}  # no flag: --config and defaults rule


def test_a_command_can_show_its_own_default_in_the_help() -> None:
    parser = argparse.ArgumentParser()
    add_flags(parser, TrainConfig, only=["total_timesteps", "seed"], defaults={"total_timesteps": 7})
    text = parser.format_help()
    assert "--timesteps" in text and "(default: 7)" in text and "--lr" not in text


@pytest.mark.parametrize("field_setting", BOUNDED, ids=[f.name for f, _ in BOUNDED])
def test_validate_rejects_a_value_just_outside_each_declared_range(field_setting: tuple) -> None:
    f, s = field_setting
    integer = isinstance(default_of(f), int)
    low, high = s.closed_range(integer=integer)
    outside = (low - 1 if integer else low - 0.5) if s.above is None else s.above
    if s.high is not None:
        outside = high + (1 if integer else 0.5)
    bad: dict[str, Any] = {f.name: outside}
    with pytest.raises(ConfigError, match=f.name):
        TrainConfig(**bad).validate()
    inside = (low + high) / 2 if math.isfinite(high) else low + 1
    fine: dict[str, Any] = {f.name: int(inside) if integer else float(inside)}
    TrainConfig(**fine).validate()


def test_closed_range_is_what_a_ros_range_can_hold() -> None:
    assert Setting("x", above=0).closed_range(integer=True) == (1, 2**63 - 1)
    assert Setting("x", above=0, high=1).closed_range(integer=False) == (0, 1)
    assert (
        Setting("x", low=0).bounds_text() == ">= 0"
        and Setting("x", above=0, high=1).bounds_text() == "in (0, 1]"
    )


def test_learner_node_parameters_carry_each_settings_description_and_range() -> None:
    from c4il_learner.ros.learner_node import LINK_PARAMETERS, MATCHER_SIDE, LearnerNode
    from c4il_learner.ros.sim_link import LinkConfig

    rclpy.init()
    try:
        node = LearnerNode()
        try:
            for f, s in settings_of(TrainConfig):
                if f.name in MATCHER_SIDE:
                    assert not node.has_parameter(f.name)
                    continue
                desc = node.describe_parameter(f.name)
                assert desc.description == s.doc and desc.read_only
                ranges = list(desc.integer_range) + list(desc.floating_point_range)
                assert len(ranges) == (1 if s.bounded else 0), f.name
                if s.bounded:
                    integer = bool(desc.integer_range)
                    low, high = s.closed_range(integer=integer)
                    assert (ranges[0].from_value, ranges[0].to_value) == (low, high)
            link_settings = {f.name: s for f, s in settings_of(LinkConfig)}
            assert set(LINK_PARAMETERS.values()) == set(link_settings)
            for name, field in LINK_PARAMETERS.items():
                desc = node.describe_parameter(name)
                assert desc.description == link_settings[field].doc
                ranged = bool(desc.floating_point_range or desc.integer_range)
                assert ranged == link_settings[field].bounded, name
            assert node.links() == [LinkConfig()]  # the parameters' defaults are LinkConfig's
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()
