"""matcher_node on a simulator of n environments: sim_node ``num_envs:=3`` publishes one
StepResultBatch per vector step, matcher_node (``learner_batch_topic``) answers each with one
CorrespondenceRewardBatch, and every environment's reward is exactly what a simulator of one gets."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from c4il_msgs.msg import ActionBatch, CorrespondenceRewardBatch, StepResultBatch
from c4il_msgs.srv import Reset

from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.presets import PRESETS
from c4il_matcher.node.qos import RELIABLE_QOS
from c4il_matcher.reward.expert_alignment import ExpertTrajectories
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.stream.batch_rewards import BatchRewardStream
from c4il_matcher.stream.reward_stream import ModelScorer, RewardStream, StreamConfig
from c4il_sim.demonstrations.bags import read_demonstration
from c4il_sim.env.batch import ActionRow, SimBatch, StepRow
from c4il_sim.nodes.batch_messages import action_batch, step_rows
from ros_procs import ros_client, start_node

BAG = Path(__file__).resolve().parent.parent / "bags" / "inverted_pendulum_expert"
ENV = "InvertedDoublePendulum-v5"
STEPS = 12  # a short time limit: episodes end and auto reset within the test
N = 3


@functools.cache
def _scorer_and_demonstration() -> tuple[ModelScorer, ExpertTrajectories]:
    model = CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), PRESETS["thesis"]
    )
    return ModelScorer(model), ExpertTrajectories.from_demonstration(
        read_demonstration(BAG), model.expert.joint_names
    )


def _stream_of_one() -> RewardStream:
    """What matcher_node builds for a simulator of one with these settings (time alignment); every
    such stream shares one scorer, as the node's streams of a batch do."""
    scorer, trajectories = _scorer_and_demonstration()
    model = scorer.model
    return RewardStream(model.learner.joint_names, model.expert.joint_names, scorer,
                        StreamConfig(alignment="time"), trajectories)  # fmt: skip


def _alone(
    rows_by_env: dict[int, list[tuple[int, StepRow]]], names: list[str]
) -> dict[tuple[int, int, int], float]:
    """Each environment's rows through a stream of its own, as JointState + StepResult pairs."""
    rewards = {}
    for env, rows in rows_by_env.items():
        stream = _stream_of_one()
        for stamp, row in rows:
            stream.on_learner_state(stamp, names, row.position.tolist(), row.velocity.tolist())
            for out in stream.on_learner_step(stamp, row.episode_id, row.step_id, row.episode_index):
                rewards[(env, out.episode_id, out.step_id)] = out.reward
    return rewards


def test_a_batch_stream_gives_each_environment_its_own_reward() -> None:
    batch = SimBatch(ENV, N, 3, auto_reset=True, max_episode_steps=STEPS)
    streams = BatchRewardStream(_stream_of_one)
    try:
        rows = batch.reset_all()
        seen: dict[int, list[tuple[int, StepRow]]] = {i: [] for i in range(N)}
        got = {}
        rng = np.random.default_rng(2)
        for t in range(2 * STEPS):
            stamp = 1_000_000 * (t + 1)
            rewards, skipped = streams.on_rows(stamp, batch.joint_names, rows)
            assert skipped == []
            got.update({(r.env_index, r.out.episode_id, r.out.step_id): r.out.reward for r in rewards})
            counts: dict[int, int] = {}
            for row in rows:  # an environment's second row of a batch is stamped one ns later
                seen[row.env_index].append((stamp + counts.get(row.env_index, 0), row))
                counts[row.env_index] = counts.get(row.env_index, 0) + 1
            latest = {r.env_index: r for r in rows}
            rows, refused = batch.step(
                [ActionRow(i, r.episode_id, r.step_id, rng.uniform(-1, 1, 1)) for i, r in latest.items()]
            )
            assert refused == []
        alone = _alone(seen, list(batch.joint_names))
        assert got == alone and len(got) > 2 * STEPS * N  # auto resets' step 0 rows included
        assert len({v for v in got.values()}) > N  # the rewards differ: the bodies move
        assert streams.counts["reward"]["published"] == len(got)
    finally:
        batch.close()


@pytest.mark.ros
def test_matcher_node_answers_each_batch_with_one_message_of_exactly_the_rewards_of_one() -> None:
    sim_params = {"env_id": ENV, "num_envs": N, "seed": 5, "auto_reset": True, "max_episode_steps": STEPS}
    matcher_params = {"expert_bag": str(BAG), "learner_batch_topic": "/learner/step_batch",
                      "preset": "thesis", "status_period": 0.2}  # fmt: skip
    with (
        start_node("sim_node", ns="/learner", params=sim_params) as sim,
        start_node("matcher_node", params=matcher_params) as matcher,
        ros_client("batch_matcher_probe") as client,
    ):
        node = client.node
        batches: list[StepResultBatch] = []
        rewards: list[CorrespondenceRewardBatch] = []
        batch_sub = node.create_subscription(
            StepResultBatch, "/learner/step_batch", batches.append, RELIABLE_QOS
        )
        reward_sub = node.create_subscription(
            CorrespondenceRewardBatch, "/correspondence/reward_batch", rewards.append, RELIABLE_QOS
        )
        pub = node.create_publisher(ActionBatch, "/learner/action_batch", RELIABLE_QOS)
        reset = node.create_client(Reset, "/learner/reset")
        client.wait_matched(reward_sub, "matcher_node's reward batch", proc=matcher)
        client.wait_matched(pub, "sim_node's action batch", proc=sim)
        client.wait_matched(batch_sub, "sim_node's step batch", proc=sim)

        # What is published before the matcher has discovered the simulator is lost: reset
        # environment 0 until its step 0 comes back rewarded; from then on every batch must be.
        deadline = time.monotonic() + 60.0
        while True:
            episode = client.call(reset, Reset.Request(env_index=0, seed=7), proc=sim).episode_id
            until = time.monotonic() + 1.0

            def rewarded(ep: int = episode) -> bool:
                return any((0, ep, 0) == (r.env_index[0], r.episode_id[0], r.step_id[0]) for r in rewards)

            while time.monotonic() < until and not rewarded():
                client.executor.spin_once(timeout_sec=0.01)
            if rewarded():
                break
            assert time.monotonic() < deadline, f"no reward within 60 s:\n{matcher.output()}"
        for i in (1, 2):
            assert client.call(reset, Reset.Request(env_index=i, seed=7 + i), proc=sim).success
        # From the batch of that reset on, every batch must be answered, stamp for stamp.
        start = next(k for k, b in enumerate(batches) if (b.env_index[0], b.episode_id[0]) == (0, episode))
        batches[:] = batches[start:]

        def stamp_of(msg: StepResultBatch | CorrespondenceRewardBatch) -> int:
            return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

        def answered(n: int) -> Callable[[], bool]:
            return lambda: (
                len(batches) >= n and {stamp_of(b) for b in batches} <= {stamp_of(r) for r in rewards}
            )

        client.spin_until(answered(3), 20.0, "the resets' rewards", matcher)
        rng = np.random.default_rng(4)
        for _ in range(2 * STEPS):
            latest = {r.env_index: r for b in batches for r in step_rows(b)}
            msg = action_batch(ActionBatch(), [ActionRow(i, r.episode_id, r.step_id, rng.uniform(-1, 1, 1))
                                               for i, r in sorted(latest.items())], 1)  # fmt: skip
            pub.publish(msg)
            client.spin_until(answered(len(batches) + 1), 20.0, "a vector step's batch and rewards", matcher)
        by_stamp = {stamp_of(r): r for r in rewards}
        assert len(by_stamp) == len(rewards)  # one reward message per batch, never two
        seen: dict[int, list[tuple[int, StepRow]]] = {i: [] for i in range(N)}
        answers = []
        for b in batches:
            r = by_stamp[stamp_of(b)]
            answers.append(r)
            rows = step_rows(b)
            assert [(row.env_index, row.episode_id, row.step_id) for row in rows] == list(
                zip(r.env_index, r.episode_id, r.step_id, strict=True)
            )
            counts: dict[int, int] = {}
            for row in rows:
                seen[row.env_index].append((stamp_of(b) + counts.get(row.env_index, 0), row))
                counts[row.env_index] = counts.get(row.env_index, 0) + 1
        published = {
            (e, ep, st): v
            for r in rewards
            for e, ep, st, v in zip(r.env_index, r.episode_id, r.step_id, r.reward, strict=True)
        }
        alone = _alone(seen, list(batches[0].joint_names))
        assert published == alone  # exactly: the same code and arithmetic as a simulator of one
        assert all(0.0 < v <= 1.0 for v in published.values())
        assert any(len(b.env_index) > N for b in batches)  # an auto reset's two rows in one batch

        # A batch whose arrays disagree is refused whole and said so; the node goes on.
        bad_pub = node.create_publisher(StepResultBatch, "/learner/step_batch", RELIABLE_QOS)
        client.wait_matched(bad_pub, "matcher_node's batch subscription", proc=matcher)
        bad = batches[-1]
        bad.position = bad.position[:-1]
        bad.header.stamp.nanosec = (bad.header.stamp.nanosec + 1) % 1_000_000_000
        before = len(rewards)
        bad_pub.publish(bad)
        refusal = "learner_batch message failed: BatchError: position has"
        client.spin_until(lambda: refusal in matcher.output(), 20.0, "the matcher's refusal", matcher)
        assert len(rewards) == before
        for proc in (sim, matcher):
            assert proc.alive(), proc.output()


@pytest.mark.parametrize(
    ("learner", "expert", "preset"),
    [
        ("inverted_double_pendulum", "inverted_pendulum", "thesis"),
        ("ant", "half_cheetah", "body"),
        ("walker2d", "half_cheetah", "thesis"),
    ],
)
def test_distance_rows_gives_each_rows_distance_to_the_last_bit(
    learner: str, expert: str, preset: str
) -> None:
    """The matcher's one call per batch: `distance_rows` is `distance` row by row, exactly (not
    within a tolerance), for any number of rows; a bad shape is refused with both shapes."""
    model = CorrespondenceModel.build(load_robot(learner), load_robot(expert), PRESETS[preset])
    rng = np.random.default_rng(7)
    ql = rng.uniform(-1.5, 1.5, (17, model.learner.chain.n_joints))
    qe = rng.uniform(-1.5, 1.5, (17, model.expert.chain.n_joints))
    one_by_one = [model.distance(a, b) for a, b in zip(ql, qe, strict=True)]
    assert len(set(one_by_one)) == 17
    for rows in (1, 2, 8, 17):
        assert model.distance_rows(ql[:rows], qe[:rows]).tolist() == one_by_one[:rows]
    with pytest.raises(Exception, match=r"R learner and R expert .* got shapes \(3, \d+\) and \(2, \d+\)"):
        model.distance_rows(ql[:3], qe[:2])


def test_a_batch_sent_again_gets_its_rewards_again_and_the_counts_of_streams_of_one() -> None:
    """A simulator that publishes a batch again (its action was sent again) gets the same rewards
    republished; and every counter is what streams of one, fed piece by piece, count."""
    batch = SimBatch(ENV, N, 5, auto_reset=True, max_episode_steps=STEPS)
    streams = BatchRewardStream(_stream_of_one)
    alone = {i: _stream_of_one() for i in range(N)}
    try:
        rows = batch.reset_all()
        rng = np.random.default_rng(3)
        for t in range(STEPS + 3):
            stamp = 1_000_000 * (t + 1)
            for _sent in range(2 if t % 4 == 1 else 1):  # every fourth batch twice
                rewards, _ = streams.on_rows(stamp, batch.joint_names, rows)
                expected = []
                seen: dict[int, int] = {}
                for row in rows:
                    one = alone[row.env_index]
                    k = seen[row.env_index] = seen.get(row.env_index, -1) + 1
                    one.on_learner_state(
                        stamp + k, batch.joint_names, row.position.tolist(), row.velocity.tolist()
                    )
                    outs = one.on_learner_step(stamp + k, row.episode_id, row.step_id, row.episode_index)
                    expected += [(row.env_index, out) for out in outs]
                assert [(r.env_index, r.out) for r in rewards] == expected and len(expected) >= N
            latest = {r.env_index: r for r in rows}
            rows, _ = batch.step(
                [ActionRow(i, r.episode_id, r.step_id, rng.uniform(-1, 1, 1)) for i, r in latest.items()]
            )
        for i in range(N):
            assert streams.streams[i].counts == alone[i].counts
        assert streams.counts["reward"]["republished"] > 0
    finally:
        batch.close()


class _CountingScorer(ModelScorer):
    def __init__(self, model: CorrespondenceModel) -> None:
        super().__init__(model)
        self.calls = {"distance": 0, "distance_rows": 0}

    def distance(self, q_l: np.ndarray, q_e: np.ndarray) -> float:
        self.calls["distance"] += 1
        return super().distance(q_l, q_e)

    def distance_rows(self, q_l: np.ndarray, q_e: np.ndarray) -> np.ndarray:
        self.calls["distance_rows"] += 1
        return super().distance_rows(q_l, q_e)


def test_a_batch_is_scored_in_one_call() -> None:
    stream = _stream_of_one()
    scorer = _CountingScorer(stream.scorer.model)  # type: ignore[attr-defined]
    streams = BatchRewardStream(_stream_of_one)
    batch = SimBatch(ENV, N, 0)
    try:
        rows = batch.reset_all()
        streams.on_rows(1_000, batch.joint_names, rows)  # makes the streams
        streams.set_scorer(scorer)
        rows, _ = batch.step([ActionRow(r.env_index, r.episode_id, r.step_id, np.zeros(1)) for r in rows])
        rewards, _ = streams.on_rows(2_000, batch.joint_names, rows)
        assert len(rewards) == N and scorer.calls == {"distance": 0, "distance_rows": 1}
    finally:
        batch.close()
