"""The learner's side of a simulator of n environments (``sim_node -p num_envs:=n``).

`BatchSim` holds the one publisher, subscriptions and reset client of such a simulator; each of
its environments is an `EnvSlot`, a `SimLink` in all but the transport. A vector step's actions
go out as one c4il_msgs/ActionBatch once every slot has queued its action (`flush_links`); the
rows of the simulator's StepResultBatch and of the matcher's CorrespondenceRewardBatch go to
their slots by ``env_index``. Everything else is `SimLink`'s, per environment: ids, buffers, the
handshake, auto resets, and riding out outages (a re-sent action is a batch of one row; a
restore is a Reset with the slot's ``env_index``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from c4il_msgs.msg import ActionBatch, CorrespondenceRewardBatch, StepResultBatch
from c4il_msgs.srv import Reset
from rclpy.event_handler import PublisherEventCallbacks, QoSPublisherMatchedInfo
from rclpy.node import Node

from c4il_learner.ros.sim_link import FloatArray, LinkConfig, SimLink
from c4il_sim.env.batch import ActionRow
from c4il_sim.nodes.batch_messages import BatchError, action_batch, step_rows
from c4il_sim.nodes.runtime import STEP_QOS

__all__ = ["BatchSim", "EnvSlot", "flush_links", "make_links"]


@dataclass(frozen=True, slots=True)
class _RowReward:
    reward: float


class BatchSim:
    """One simulator of ``config.num_envs`` environments, and its matcher's reward batches."""

    def __init__(self, node: Node, config: LinkConfig, *, needs_reward: bool) -> None:
        self.node = node
        self.config = config
        self.action_pub = node.create_publisher(
            ActionBatch,
            config.topic("action_batch"),
            STEP_QOS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched),
        )
        self.reset_client = node.create_client(Reset, config.topic("reset"))
        self.slots = [EnvSlot(self, i, needs_reward) for i in range(config.num_envs)]
        self._subs = [
            node.create_subscription(StepResultBatch, config.topic("step_batch"), self._on_batch, STEP_QOS)
        ]
        if needs_reward:
            self._subs.append(
                node.create_subscription(
                    CorrespondenceRewardBatch, config.reward_batch_topic, self._on_rewards, STEP_QOS
                )
            )
        self._queued: dict[int, ActionRow] = {}
        self.malformed = 0

    def _on_matched(self, info: QoSPublisherMatchedInfo) -> None:
        for slot in self.slots:
            slot._on_action_matched(info)

    def _on_batch(self, msg: StepResultBatch) -> None:
        try:
            rows = step_rows(msg)
        except BatchError as exc:
            self.malformed += 1
            self.node.get_logger().warning(f"{self.config.topic('step_batch')}: batch refused: {exc}",
                                           throttle_duration_sec=5.0)  # fmt: skip
            return
        for row in rows:
            if 0 <= row.env_index < len(self.slots):
                self.slots[row.env_index]._results[(row.episode_id, row.step_id)] = row

    def _on_rewards(self, msg: CorrespondenceRewardBatch) -> None:
        n = len(msg.env_index)
        if not all(len(getattr(msg, f)) == n for f in ("episode_id", "step_id", "reward")):
            self.malformed += 1
            return
        for i, episode, step, reward in zip(
            msg.env_index, msg.episode_id, msg.step_id, msg.reward, strict=True
        ):
            if 0 <= i < len(self.slots) and np.isfinite(reward):
                self.slots[i]._rewards[(int(episode), int(step))] = _RowReward(float(reward))

    def queue(self, row: ActionRow) -> None:
        self._queued[row.env_index] = row
        if len(self._queued) == len(self.slots):
            self.flush()

    def flush(self) -> None:
        """Publish the queued actions as one ActionBatch."""
        if self._queued:
            self.publish([self._queued[i] for i in sorted(self._queued)])
            self._queued.clear()

    def publish(self, rows: Sequence[ActionRow]) -> None:
        msg = action_batch(ActionBatch(), rows, int(rows[0].action.size))
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.action_pub.publish(msg)


class EnvSlot(SimLink):
    """Environment ``env_index`` of a `BatchSim`, as a `SimLink`."""

    def __init__(self, batch: BatchSim, env_index: int, needs_reward: bool) -> None:
        self.batch = batch
        self.env_index = env_index
        super().__init__(batch.node, batch.config, needs_reward=needs_reward)

    def _connect(self) -> None:
        self._action_pub = self.batch.action_pub  # for its subscriber count
        self._reset_client = self.batch.reset_client
        self._subs = []

    def _reset_request(self, **fields: Any) -> Any:
        return Reset.Request(env_index=self.env_index, **fields)

    @property
    def step_topic(self) -> str:
        return f"{self.config.topic('step_batch')} (environment {self.env_index})"

    def send_action(self, action: FloatArray) -> None:
        row = ActionRow(
            self.env_index, self.episode_id, self.step_id, np.asarray(action, dtype=np.float64).ravel()
        )
        self._last_action = row
        self.batch.queue(row)

    def flush(self) -> None:
        self.batch.flush()

    def resend(self) -> None:
        if self._last_action is not None:
            self.batch.publish([self._last_action])

    def missing(self) -> str:
        text = super().missing()
        return text.replace(
            self.config.reward_topic, f"{self.config.reward_batch_topic} (environment {self.env_index})"
        )


def make_links(node: Node, configs: Sequence[LinkConfig], *, needs_reward: bool) -> list[SimLink]:
    """One link per environment: a `SimLink` per simulator of one, an `EnvSlot` per environment of
    a simulator of batches, in the order of ``configs``."""
    links: list[SimLink] = []
    for config in configs:
        if config.batched:
            links.extend(BatchSim(node, config, needs_reward=needs_reward).slots)
        else:
            links.append(SimLink(node, config, needs_reward=needs_reward))
    return links


def flush_links(links: Sequence[SimLink]) -> None:
    """Send what the links queued (after `SimLink.send_action` on each of them)."""
    for link in links:
        link.flush()
