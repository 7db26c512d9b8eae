"""matcher_node on a simulator of n environments: sim_node ``num_envs:=3`` publishes one
StepResultBatch per vector step, matcher_node (``learner_batch_topic``) answers each with one
CorrespondenceRewardBatch, and every environment's reward is exactly what a simulator of one gets."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from c4il_msgs.msg import ActionBatch, CorrespondenceRewardBatch, StepResultBatch
from c4il_msgs.srv import Reset

from c4il_matcher.batch_rewards import BatchRewardStream
from c4il_matcher.expert_alignment import ExpertTrajectories
from c4il_matcher.matcher_qos import RELIABLE_QOS
from c4il_matcher.presets import PRESETS
from c4il_matcher.reward import CorrespondenceModel
from c4il_matcher.reward_stream import ModelScorer, RewardStream, StreamConfig
from c4il_matcher.robots import load_robot
from c4il_sim.bags import read_demonstration
from c4il_sim.batch_messages import action_batch, step_rows
from c4il_sim.env_batch import ActionRow, SimBatch, StepRow
from ros_procs import ros_client, start_node

BAG = Path(__file__).resolve().parent.parent / "bags" / "inverted_pendulum_expert"
ENV = "InvertedDoublePendulum-v5"
STEPS = 12  # a short time limit: episodes end and auto reset within the test
N = 3


def _stream_of_one() -> RewardStream:
    """What matcher_node builds for a simulator of one with these settings (time alignment)."""
    model = CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), PRESETS["thesis"]
    )
    trajectories = ExpertTrajectories.from_demonstration(read_demonstration(BAG), model.expert.joint_names)
    return RewardStream(model.learner.joint_names, model.expert.joint_names, ModelScorer(model),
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
