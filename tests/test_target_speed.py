"""The yardstick of a transfer between bodies: the expert's speed scaled by sqrt(reach ratio), and the
goal counted per seed."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_learner.experiments.results import EPISODE_LIMIT, _speed_fractions
from c4il_learner.experiments.target_speed import TargetSpeed, target_speed
from c4il_learner.training.config import TrainConfig
from c4il_sim.demonstrations.bags import read_demonstration

ROOT = Path(__file__).resolve().parents[1]
RUNNER = ROOT / "bags" / "half_cheetah_runner"


def _config(learner: str, bag: Path = RUNNER, expert: str = "half_cheetah") -> TrainConfig:
    return TrainConfig(expert_bag=str(bag), expert_robot=expert, learner_robot=learner, preset="motion")


def test_expert_speed_agrees_with_the_recorded_returns() -> None:
    """HalfCheetah's return per step is x_velocity minus a control cost in [0, 0.1 * 6]: the bag's
    mean rootx velocity times the steps lies within that of each episode's recorded return."""
    speed = target_speed(_config("half_cheetah"))
    demo = read_demonstration(RUNNER)
    returns = [e.total_return for e in demo.episodes]
    assert all(r is not None for r in returns)
    total = float(sum(r for r in returns if r is not None))
    steps = sum(len(e.positions) - 1 for e in demo.episodes)  # the reset sample is not a step
    assert speed.forward_joint == "rootx"
    assert 0.0 <= speed.expert_speed * steps - total <= 0.6 * steps
    # the same body: no scaling
    assert speed.scale == pytest.approx(1.0)
    assert speed.target == pytest.approx(speed.expert_speed)


def test_a_larger_learner_has_a_faster_target_by_the_square_root_of_its_size() -> None:
    walker = target_speed(_config("walker2d"))
    assert walker.learner_reach > walker.expert_reach
    assert walker.target == pytest.approx(
        walker.expert_speed * math.sqrt(walker.learner_reach / walker.expert_reach)
    )
    four = TargetSpeed(expert_speed=2.0, expert_reach=1.0, learner_reach=4.0, forward_joint="rootx")
    assert four.target == pytest.approx(4.0)
    assert four.fraction(2.0) == pytest.approx(0.5)
    assert four.to_dict()["target"] == pytest.approx(4.0)


def test_an_expert_that_does_not_travel_or_a_bag_without_velocities_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="fixed base"):
        target_speed(
            _config(
                "inverted_double_pendulum", ROOT / "bags" / "inverted_pendulum_expert", "inverted_pendulum"
            )
        )
    with pytest.raises(ExpertDataError, match="no expert demonstration"):
        target_speed(TrainConfig(expert_robot="half_cheetah", learner_robot="walker2d", preset="motion"))
    with pytest.raises(ExpertDataError, match="cannot read"):
        target_speed(_config("walker2d", tmp_path / "no_such_bag"))


def test_the_goal_counts_seeds_fast_enough_and_up_long_enough() -> None:
    target = TargetSpeed(expert_speed=2.0, expert_reach=1.0, learner_reach=1.0, forward_joint="rootx")
    finals = [
        {"mean_forward_velocity": 1.2, "mean_length": float(EPISODE_LIMIT)},  # 60 %, up: meets it
        {"mean_forward_velocity": 1.6, "mean_length": 0.5 * EPISODE_LIMIT},  # fast, but fell: does not
        {"mean_forward_velocity": 0.8, "mean_length": float(EPISODE_LIMIT)},  # 40 %: does not
    ]
    out = _speed_fractions(finals, target)
    assert out["seeds_meeting_goal"] == 1
    assert out["final_speed_fraction"]["mean"] == pytest.approx((0.6 + 0.8 + 0.4) / 3)
    assert _speed_fractions(finals, None) == {}
