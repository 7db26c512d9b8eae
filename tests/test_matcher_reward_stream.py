"""The ROS-free core of matcher_node: name-keyed sample extraction, skipping, pairing, alignment.

Runs on the real correspondence model of the pendulum pair (double pendulum learner, single
pendulum expert), so every reward is checked against ``CorrespondenceModel.reward``.
"""

from __future__ import annotations

import math
from array import array

import numpy as np
import pytest

from c4il_matcher.body.robots import load_robot
from c4il_matcher.errors import ParameterError
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.stream.alignment import LatestAlignment
from c4il_matcher.stream.joint_samples import (
    DUPLICATE_JOINT,
    DUPLICATE_STAMP,
    MISSING_JOINT,
    MISSING_POSITION,
    NON_FINITE_POSITION,
    NON_FINITE_REWARD,
    JointSelector,
    SampleError,
)
from c4il_matcher.stream.reward_stream import (
    ModelScorer,
    RewardStream,
    StreamConfig,
    parse_episode_tag,
)

LEARNER = ["slider", "hinge", "hinge2"]
EXPERT = ["slider", "hinge"]
S = 1_000_000_000  # one second in ns


@pytest.fixture(scope="module")
def model() -> CorrespondenceModel:
    return CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), MatchParams()
    )


def stream(model: CorrespondenceModel, **config: object) -> RewardStream:
    graph_l, graph_e = model.learner, model.expert
    assert graph_l.joint_names == LEARNER and graph_e.joint_names == EXPERT
    return RewardStream(LEARNER, EXPERT, ModelScorer(model), StreamConfig(**config))  # type: ignore[arg-type]


# -- JointSelector ---------------------------------------------------------------------------


def test_selector_takes_joints_by_name_in_any_order_ignoring_extras() -> None:
    sel = JointSelector(LEARNER, "/learner/joint_states")
    q = sel.select(["hinge2", "extra", "slider", "hinge"], array("d", [3.0, math.nan, 1.0, 2.0]))
    assert q.tolist() == [1.0, 2.0, 3.0]
    # the same from a plain list, and again from the cached name list
    assert sel.select(["hinge2", "extra", "slider", "hinge"], [6.0, 0.0, 4.0, 5.0]).tolist() == [
        4.0,
        5.0,
        6.0,
    ]


@pytest.mark.parametrize(
    ("names", "positions", "reason", "mentions"),
    [
        (["slider", "hinge"], [0.0, 0.0], MISSING_JOINT, "hinge2"),
        (["slider", "hinge", "hinge2"], [0.0, math.nan, 0.0], NON_FINITE_POSITION, "hinge"),
        (["slider", "hinge", "hinge2"], [0.0, math.inf, 0.0], NON_FINITE_POSITION, "hinge"),
        (["slider", "hinge", "hinge2"], [0.0, 0.0], MISSING_POSITION, "2 position(s) for 3 name(s)"),
        (["slider", "hinge", "hinge2"], [], MISSING_POSITION, "0 position(s)"),
        (["slider", "hinge", "hinge", "hinge2"], [0.0] * 4, DUPLICATE_JOINT, "'hinge' appears twice"),
    ],
)
def test_selector_rejects_unusable_samples_naming_the_problem(
    names: list[str], positions: list[float], reason: str, mentions: str
) -> None:
    sel = JointSelector(LEARNER, "/learner/joint_states")
    with pytest.raises(SampleError) as info:
        sel.select(names, positions)
    assert info.value.reason == reason
    assert mentions in str(info.value) and "/learner/joint_states" in str(info.value)


def test_selector_nan_in_an_unneeded_joint_is_harmless() -> None:
    sel = JointSelector(EXPERT, "/expert/joint_states")
    assert sel.select(["hinge", "wheel", "slider"], [0.5, math.nan, 0.25]).tolist() == [0.25, 0.5]


def test_parse_episode_tag() -> None:
    assert parse_episode_tag("episode_3") == (3, None)
    assert parse_episode_tag("episode_3/sample_17") == (3, 17)
    assert parse_episode_tag("base_link") is None
    assert parse_episode_tag("") is None


# -- time alignment with steps (lock-step training) ------------------------------------------


def test_time_alignment_gives_one_reward_per_step_in_any_arrival_order(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="time")
    rng = np.random.default_rng(0)
    outs = []
    orders = [("state", "step", "expert"), ("expert", "state", "step"), ("step", "expert", "state")]
    expected = []
    for t in range(9):
        stamp = (t + 1) * S // 50
        ql, qe = rng.normal(size=3), rng.normal(size=2)
        expected.append((stamp, t, model.reward(ql, qe), model.distance(ql, qe)))
        for piece in orders[t % 3]:
            if piece == "state":
                outs += rs.on_learner_state(stamp, ["hinge", "slider", "hinge2"], [ql[1], ql[0], ql[2]])
            elif piece == "step":
                outs += rs.on_learner_step(stamp, 1, t)
            else:
                outs += rs.on_expert(stamp, EXPERT, qe.tolist(), "episode_1")
    assert [(o.stamp_ns, o.step_id) for o in outs] == [(e[0], e[1]) for e in expected]
    for o, (_, t, reward, distance) in zip(outs, expected, strict=True):
        assert o.episode_id == 1 and o.expert_episode == 1 and o.expert_sample == t
        assert o.reward == pytest.approx(reward, rel=1e-12) and o.distance == pytest.approx(
            distance, rel=1e-12
        )
    assert rs.n_pending == 0 and rs.n_expert_buffered == 0
    assert rs.counts["reward"]["published"] == 9 and rs.counts["reward"]["dropped"] == 0


def test_waiting_pieces_are_dropped_when_stale_or_too_many(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="time", max_pending=3, stale_after_ns=5 * S)
    # a state whose step never comes, a step whose state never comes, a state without expert
    rs.on_learner_state(1 * S, LEARNER, [0.0, 0.0, 0.0])
    rs.on_learner_step(2 * S, 1, 1)
    rs.on_learner_state(3 * S, LEARNER, [0.0, 0.0, 0.0])
    rs.on_learner_step(3 * S, 1, 2)
    rs.on_expert(4 * S, EXPERT, [0.0, 0.0])  # an expert sample no learner state will claim
    assert rs.n_pending == 3
    # stamp 10 s: everything before 5 s is stale
    out = rs.on_learner_state(10 * S, LEARNER, [0.0, 0.0, 0.0])
    assert out == [] and rs.n_pending == 1
    c = rs.counts
    assert c["reward"]["dropped.no_step"] == 1
    assert c["reward"]["dropped.no_state"] == 1
    assert c["reward"]["dropped.no_expert"] == 1
    assert c["expert"]["dropped.unmatched"] == 1
    # overflow: the oldest goes first
    for k in range(4):
        rs.on_learner_step(11 * S + k, 1, 10 + k)
    assert rs.n_pending == 3 and c["reward"]["dropped"] == 5


def test_a_resent_step_gets_its_reward_again(model: CorrespondenceModel) -> None:
    """A learner that re-sends a step (it did not get the reward: a restarted matcher's first
    reward can go out before the learner's subscription matched it) gets the same reward again."""
    rs = stream(model, alignment="time")
    rs.on_expert(S, EXPERT, [0.0, 0.0])
    rs.on_learner_step(S, 1, 0)
    (first,) = rs.on_learner_state(S, LEARNER, [0.1, 0.2, 0.3])
    # The re-sent step's state and step again (its state is not read again: the first is kept).
    assert rs.on_learner_state(S, LEARNER, [0.0, 0.0, 0.0]) == []
    assert rs.on_learner_step(S, 1, 0) == [first]
    c = rs.counts
    assert c["learner"]["repeated"] == 1 and c["learner_step"]["repeated"] == 1
    assert c["reward"]["republished"] == 1 and c["reward"]["published"] == 1
    assert c["learner"]["skipped"] == 0 and rs.n_pending == 0


def test_a_second_piece_for_a_waiting_stamp_is_skipped(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="time")
    rs.on_learner_step(S, 1, 0)
    with pytest.raises(SampleError) as info:
        rs.on_learner_step(S, 1, 0)
    assert info.value.reason == DUPLICATE_STAMP
    assert rs.counts["learner_step"]["skipped." + DUPLICATE_STAMP] == 1 and rs.n_pending == 1


def test_skipped_samples_are_counted_and_never_rewarded(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="latest", use_steps=False)
    rs.on_expert(0, EXPERT, [0.0, 0.0])
    with pytest.raises(SampleError):
        rs.on_learner_state(1, ["slider", "hinge"], [0.0, 0.0])
    with pytest.raises(SampleError):
        rs.on_learner_state(2, LEARNER, [0.0, math.nan, 0.0])
    with pytest.raises(SampleError):
        rs.on_expert(3, ["hinge"], [0.0])
    c = rs.counts
    assert c["learner"]["received"] == 2 and c["learner"]["skipped"] == 2
    assert (
        c["learner"]["skipped." + MISSING_JOINT] == 1 and c["learner"]["skipped." + NON_FINITE_POSITION] == 1
    )
    assert c["expert"]["received"] == 2 and c["expert"]["skipped"] == 1
    assert c["reward"]["published"] == 0


def test_a_non_finite_distance_is_never_published(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="latest", use_steps=False)
    rs.on_expert(0, EXPERT, [0.0, 0.0])
    # finite positions whose poses overflow: the distance is infinite
    assert rs.on_learner_state(1, LEARNER, [1e308, 0.0, 0.0]) == []
    assert rs.counts["learner"]["skipped." + NON_FINITE_REWARD] == 1
    assert rs.counts["reward"]["published"] == 0


# -- latest and nearest ----------------------------------------------------------------------


def test_latest_without_steps_rewards_every_state_with_ids_zero(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="latest", use_steps=False)
    # before any expert sample: nothing to compare with, counted
    assert rs.on_learner_state(0, LEARNER, [0.0, 0.0, 0.0]) == []
    assert rs.counts["reward"]["dropped.no_expert"] == 1
    for k in range(3):
        rs.on_expert(0, EXPERT, [0.1 * k, 0.0])
    # stamp 0 every time (a robot without clock): still one reward each
    outs = [rs.on_learner_state(0, LEARNER, [0.0, 0.2, 0.0])[0] for _ in range(2)]
    for o in outs:
        assert (o.episode_id, o.step_id, o.stamp_ns, o.expert_sample) == (0, 0, 0, 2)
        assert o.reward == pytest.approx(model.reward([0.0, 0.2, 0.0], [0.2, 0.0]), rel=1e-12)


def test_latest_with_steps_holds_states_until_the_first_expert_sample(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="latest")
    rs.on_learner_state(5, LEARNER, [0.0, 0.0, 0.0])
    rs.on_learner_step(5, 2, 0)
    rs.on_learner_step(6, 2, 1)
    rs.on_learner_state(6, LEARNER, [0.0, 0.1, 0.0])
    outs = rs.on_expert(100, EXPERT, [0.0, 0.0], "episode_4")
    assert [(o.episode_id, o.step_id, o.expert_episode) for o in outs] == [(2, 0, 4), (2, 1, 4)]


def test_nearest_takes_the_closest_buffered_expert_sample(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="nearest", use_steps=False, nearest_capacity=50)
    rng = np.random.default_rng(1)
    expert = rng.normal(scale=0.5, size=(80, 2))
    for i, qe in enumerate(expert):
        rs.on_expert(i, EXPERT, qe.tolist(), "episode_1")
    kept = expert[30:]  # the ring keeps the last 50
    for _ in range(5):
        ql = rng.normal(scale=0.5, size=3)
        (out,) = rs.on_learner_state(0, LEARNER, ql.tolist())
        d = model.distance_batch(np.broadcast_to(ql, (50, 3)), kept)
        best = int(np.argmin(d))
        assert out.expert_sample == 30 + best  # index inside episode 1
        assert out.distance == pytest.approx(float(d[best]), rel=1e-12)


def test_expert_episode_and_index_follow_the_frame_id(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="latest", use_steps=False)
    seen = []
    for frame in ["episode_1", "episode_1", "episode_2", "episode_2", "episode_2", "", "episode_5/sample_9"]:
        rs.on_expert(0, EXPERT, [0.0, 0.0], frame)
        assert isinstance(rs.alignment, LatestAlignment)
        sample = rs.alignment.match(0, np.zeros(3), (0, 0, 0), rs.scorer)
        assert sample is not None
        seen.append((sample.episode, sample.index))
    assert seen == [(1, 0), (1, 1), (2, 0), (2, 1), (2, 2), (0, 0), (5, 9)]


def test_set_scorer_changes_the_reward_from_the_next_sample_on(model: CorrespondenceModel) -> None:
    rs = stream(model, alignment="latest", use_steps=False)
    rs.on_expert(0, EXPERT, [0.0, 0.3])
    before = rs.on_learner_state(0, LEARNER, [0.0, 0.0, 0.0])[0]
    hot = CorrespondenceModel.build(model.learner, model.expert, MatchParams(tau=0.1))
    rs.set_scorer(ModelScorer(hot))
    after = rs.on_learner_state(0, LEARNER, [0.0, 0.0, 0.0])[0]
    assert after.reward == pytest.approx(hot.reward([0.0, 0.0, 0.0], [0.0, 0.3]), rel=1e-12)
    assert after.reward < before.reward


@pytest.mark.parametrize(
    ("config", "mentions"),
    [({"alignment": "closest"}, "alignment must be one of"), ({"max_pending": 0}, "max_pending")],
)
def test_stream_config_is_validated(
    config: dict[str, object], mentions: str, model: CorrespondenceModel
) -> None:
    with pytest.raises(ParameterError, match=mentions):
        stream(model, **config)
