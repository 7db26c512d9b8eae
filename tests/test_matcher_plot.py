"""Correspondence drawings: a valid PNG for side views and for flat robots seen from above."""

from __future__ import annotations

from pathlib import Path

import pytest

from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.plot import draw_correspondence
from c4il_matcher.reward.model import CorrespondenceModel


@pytest.mark.parametrize(
    ("learner", "expert"), [("human", "dolphin"), ("ant", "half_cheetah"), ("cartpole", "inverted_pendulum")]
)
def test_draw_writes_png(tmp_path: Path, learner: str, expert: str) -> None:
    model = CorrespondenceModel.build(
        load_robot(learner), load_robot(expert), MatchParams(scale_by_reach=True)
    )
    target = tmp_path / f"{learner}.png"
    draw_correspondence(model, target, title="test")
    data = target.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_draw_at_a_given_configuration(tmp_path: Path) -> None:
    model = CorrespondenceModel.build(load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"))
    target = tmp_path / "q.png"
    draw_correspondence(model, target, q_learner=[0.2, 0.4, -0.3], q_expert={"slider": 0.1, "hinge": 0.2})
    assert target.stat().st_size > 5000
