"""``bag_player``: replay a demonstration bag's joint states onto a topic.

    ros2 run c4il_sim bag_player --ros-args -p bag:=bags/inverted_pendulum_expert -p mode:=lockstep

Modes (the choice of sample is `c4il_sim.demonstrations.playback`):

- ``realtime``, as ``ros2 bag play``: the samples at the spacing they were recorded with (the
  bag's receive times; ``pace:=header`` for their header stamps) times ``rate``, episode after
  episode, stamped with the time of publishing. It starts once ``wait_for_subscribers``
  subscribers are matched and ``start_delay`` seconds have passed, so that nothing is played to
  nobody; with ``loop:=false`` it exits 0 after the last sample (once subscribers acknowledged it).
- ``lockstep``: for every c4il_msgs/StepResult on ``step_result_topic`` (the learner's steps),
  expert sample ``min(step_id, len - 1)`` of expert episode ``episode_index mod n_episodes``
  (`c4il_sim.demonstrations.playback.lockstep_sample`, the alignment of both training paths), stamped with the
  StepResult's own stamp so that a consumer can pair the two.

Published messages carry ``header.frame_id = episode_<k>/sample_<i>`` (the expert episode and
the sample's index in it, see `c4il_sim.demonstrations.bags`). The demonstration's description (JSON in
std_msgs/String) is latched on ``info_topic``. It plays bags of any origin (``ros2 bag record``
too); ``bag_topic`` picks the JointState topic when a bag has several, ``joint_names`` the joints
(needed when the messages carry no names). The replay's history, depth and reliability may be retuned
the ROS way (``-p qos_overrides./<topic>.publisher.reliability:=best_effort``).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from typing import Any

from c4il_msgs.msg import StepResult
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from c4il_sim.conventions import episode_tag
from c4il_sim.demonstrations.demonstration import DEFAULT_TOPIC, Demonstration
from c4il_sim.demonstrations.playback import PACES, RealtimeSchedule, lockstep_sample
from c4il_sim.demonstrations.reader import read_demonstration
from c4il_sim.errors import SimError
from c4il_sim.nodes.runtime import (
    LATCHED_QOS,
    STEP_QOS,
    STREAM_QOS,
    descriptor,
    retunable_publisher,
    run_node,
)

MODES = ("realtime", "lockstep")


def _parameters() -> list[tuple[str, Any, ParameterDescriptor]]:
    """The node's parameters: (name, default, descriptor), all read-only."""
    return [
        ("bag", "", descriptor("the demonstration: a rosbag2 folder, or a .mcap / .db3 file")),
        ("bag_topic", "", descriptor("the bag's JointState topic to play ('': the only / the recorded one)")),
        ("topic", DEFAULT_TOPIC, descriptor("where the expert joint states are published")),
        ("mode", "realtime", descriptor("'realtime' or 'lockstep'")),
        ("rate", 1.0, descriptor("realtime playback speed (1.0: as recorded)", floats=(0.01, 100.0))),
        (
            "loop",
            True,
            descriptor("realtime: start again at the first episode after the last; false: exit 0"),
        ),
        (
            "pace",
            "recorded",
            descriptor("realtime: keep the spacing of 'recorded' (receive) times or 'header' stamps"),
        ),
        (
            "wait_for_subscribers",
            1,
            descriptor(
                "realtime: start playing once this many subscribers are matched (0: at once)", ints=(0, 1000)
            ),
        ),
        (
            "start_delay",
            0.0,
            descriptor(
                "realtime: seconds to wait before playing (after the subscribers)", floats=(0.0, 3600.0)
            ),
        ),
        (
            "joint_names",
            Parameter.Type.STRING_ARRAY,
            descriptor("the joints to play, in this order (needed when the messages carry no names)"),
        ),
        (
            "step_result_topic",
            "/learner/step_result",
            descriptor("lockstep: the learner's c4il_msgs/StepResult"),
        ),
        (
            "info_topic",
            "/expert/demonstration_info",
            descriptor("latched JSON description of the demonstration"),
        ),
    ]


class BagPlayerNode(Node):
    """Reads the bag at start (a bad bag fails the start) and publishes its samples."""

    def __init__(self) -> None:
        super().__init__("bag_player")
        value = {p.name: p.value for p in self.declare_parameters("", _parameters())}
        bag, bag_topic, topic = value["bag"], value["bag_topic"], value["topic"]
        mode, rate, loop, pace = value["mode"], value["rate"], value["loop"], value["pace"]
        wait_for, start_delay = value["wait_for_subscribers"], value["start_delay"]
        joint_names, step_topic = value["joint_names"], value["step_result_topic"]
        info_topic = value["info_topic"]

        if mode not in MODES:
            raise SimError(f"parameter mode must be one of {list(MODES)}, got {mode!r}")
        if pace not in PACES:
            raise SimError(f"parameter pace must be one of {list(PACES)}, got {pace!r}")
        if not bag:
            raise SimError("parameter bag is required: the path of a demonstration bag")
        self.demo: Demonstration = read_demonstration(
            bag, topic=bag_topic or None, joint_names=list(joint_names) if joint_names else None
        )
        for note in self.demo.notes:
            self.get_logger().warning(f"{bag}: {note}")
        self.mode: str = mode
        self._names = list(self.demo.joint_names)
        self._rows = [self._episode_rows(i) for i in range(len(self.demo.episodes))]
        self.published = 0
        self.rejected = 0

        # Lock-step: nothing may be dropped. Real time is a stream (like `ros2 bag play`): reliable so
        # that reliable and best-effort subscribers receive it, shallow so a slow one gets no old data.
        qos = STEP_QOS if mode == "lockstep" else STREAM_QOS
        # These are the defaults; a user may retune the replay (qos_overrides./<topic>.publisher.*).
        self._pub = retunable_publisher(self, JointState, topic, qos)
        self._info_pub = self.create_publisher(String, info_topic, LATCHED_QOS)
        self._info_pub.publish(String(data=json.dumps(self._describe())))

        if mode == "lockstep":
            self._lengths = [len(e) for e in self.demo.episodes]
            # The learner's steps: a lock-step protocol topic, its profile fixed (no step may be lost).
            self.create_subscription(StepResult, step_topic, self._on_step_result, STEP_QOS)
            self.get_logger().info(f"lockstep: {step_topic} -> {topic}; {self.demo.summary()}")
        else:
            self._schedule = RealtimeSchedule(self.demo, rate=rate, loop=loop, pace=pace)
            self._wait_for = int(wait_for)
            self._start_delay_ns = int(start_delay * 1e9)
            self._created_ns = time.monotonic_ns()
            self._t0: int | None = None  # when playback began: after the subscribers and the delay
            self._waiting_logged_ns = 0
            #: Done once a non-looping playback has played (and delivered) its last sample.
            self.finished: Future = Future()
            self._timer = self.create_timer(self._schedule.period_s, self._on_tick)
            self.get_logger().info(
                f"realtime x{rate} by {pace} times (loop {loop}) -> {topic}; {self.demo.summary()}"
            )

    def _episode_rows(self, position: int) -> list[tuple[list[float], list[float], list[float]]]:
        """Per sample (positions, velocities, efforts) as float lists, converted once at start."""
        e = self.demo.episodes[position]
        empty: list[float] = []
        pos = e.positions.tolist()
        vel = e.velocities.tolist() if e.velocities is not None else [empty] * len(e)
        eff = e.efforts.tolist() if e.efforts is not None else [empty] * len(e)
        return list(zip(pos, vel, eff, strict=True))

    def _describe(self) -> dict[str, object]:
        info = self.demo.info
        return {
            "bag": str(self.demo.path),
            "bag_topic": self.demo.topic,
            "mode": self.mode,
            "joint_names": self._names,
            "episode_lengths": [len(e) for e in self.demo.episodes],
            "episode_source": self.demo.episode_source,
            "env_id": info.env_id,
            "seed": info.seed,
            "policy": info.policy,
            "policy_sha256": info.policy_sha256,
            "dt": info.dt,
        }

    def _message(self, position: int, index: int, stamp: object) -> JointState:
        pos, vel, eff = self._rows[position][index]
        msg = JointState()
        msg.header.stamp = stamp
        # Episode and sample index: the matcher reports which expert sample each reward used.
        msg.header.frame_id = episode_tag(self.demo.episodes[position].index, index)
        msg.name = self._names
        msg.position = pos
        msg.velocity = vel
        msg.effort = eff
        return msg

    def _on_step_result(self, step: StepResult) -> None:
        try:
            position, index = lockstep_sample(self._lengths, int(step.episode_index), int(step.step_id))
            self._pub.publish(self._message(position, index, step.header.stamp))
            self.published += 1
        except Exception as err:  # a bad message is logged and counted, never fatal
            self.rejected += 1
            self.get_logger().warning(
                f"step result (episode {step.episode_id}, step {step.step_id}) not answered: {err} "
                f"({self.rejected} rejected so far)"
            )

    def _ready_to_start(self, now_ns: int) -> bool:
        matched = self._pub.get_subscription_count()
        if matched < self._wait_for:
            if now_ns - self._waiting_logged_ns > 5_000_000_000:
                self._waiting_logged_ns = now_ns
                self.get_logger().info(
                    f"waiting for {self._wait_for} subscriber(s) on {self._pub.topic_name} "
                    f"({matched} so far; wait_for_subscribers:=0 plays at once)"
                )
            return False
        return now_ns - self._created_ns >= self._start_delay_ns

    def _on_tick(self) -> None:
        now_ns = time.monotonic_ns()
        if self._t0 is None:
            if not self._ready_to_start(now_ns):
                return
            self._t0 = now_ns
            self.get_logger().info(f"playing to {self._pub.get_subscription_count()} subscriber(s)")
        stamp = self.get_clock().now().to_msg()
        for position, index in self._schedule.due(now_ns - self._t0):
            self._pub.publish(self._message(position, index, stamp))
            self.published += 1
        if self._schedule.finished:
            self._timer.cancel()
            # Reliable subscribers get the last samples before the process goes.
            acked = self._pub.wait_for_all_acked(Duration(seconds=5))
            self.get_logger().info(
                f"played all {len(self.demo.episodes)} episode(s) ({self.published} samples"
                f"{'' if acked else '; not all acknowledged within 5 s'}); exiting"
            )
            self.finished.set_result(None)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run c4il_sim bag_player`` (exit status 2 when the bag cannot be played)."""
    return run_node("bag_player", BagPlayerNode, args, start_errors=(SimError, ParameterException))


if __name__ == "__main__":
    sys.exit(main())
