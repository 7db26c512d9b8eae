"""``recorder_node``: record a JointState topic of a running graph into one demonstration bag.

    ros2 run c4il_sim recorder_node --ros-args -p topic:=/expert/joint_states \
        -p step_result_topic:=/expert/step_result -p out:=bags/live_demo

Records until stopped (SIGINT / SIGTERM) or until ``max_samples`` joint states were accepted,
then writes the bag (`c4il_sim.demonstrations.recorder`: episodes from the StepResults when a
``step_result_topic`` is given, else from ``episode_<k>`` frame ids) and exits. Malformed joint
states (unknown joints, wrong lengths, NaN, stamps going back) are refused, logged and counted;
they never stop the recording. The recorded topic's subscription may be retuned the ROS way
(``-p qos_overrides./<topic>.subscription.reliability:=best_effort``, history, depth).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path

import rclpy
from c4il_msgs.msg import StepResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from c4il_sim.demonstrations.demonstration import DEFAULT_TOPIC, BagError, RecordingInfo
from c4il_sim.demonstrations.recorder import JointStateBuffer
from c4il_sim.demonstrations.rosbag2_storage import STORAGES
from c4il_sim.errors import SimError
from c4il_sim.nodes.runtime import StartError, descriptor, retunable_subscription

# After max_samples, StepResults of the last steps may still be on their way.
_SETTLE_S = 0.5


class RecorderNode(Node):
    """Collects joint states (and step ids) in a `JointStateBuffer`; `finish` writes the bag."""

    def __init__(self) -> None:
        super().__init__("recorder_node")
        topic = self.declare_parameter(
            "topic", DEFAULT_TOPIC, descriptor("the JointState topic to record")
        ).value
        step_topic = self.declare_parameter(
            "step_result_topic", "", descriptor("c4il_msgs/StepResult of the same steps ('': none)")
        ).value
        out = self.declare_parameter("out", "", descriptor("the bag folder to create (must not exist)")).value
        self.storage = self.declare_parameter("storage", "mcap", descriptor("'mcap' or 'sqlite3'")).value
        self.max_samples = self.declare_parameter(
            "max_samples",
            0,
            descriptor("stop after this many joint states (0: until stopped)", ints=(0, 2**31 - 1), step=1),
        ).value
        best_effort = self.declare_parameter(
            "best_effort", False, descriptor("subscribe best-effort (to record sensor-data publishers)")
        ).value
        if not out:
            raise SimError("parameter out is required: the bag folder to create")
        if self.storage not in STORAGES:
            raise SimError(f"parameter storage must be one of {list(STORAGES)}, got {self.storage!r}")
        self.out = Path(out)
        if self.out.exists():
            raise SimError(f"out {self.out} exists already; choose a new name or delete it")

        qos = QoSProfile(
            reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
            history=HistoryPolicy.KEEP_LAST,
            depth=1000,
        )
        self.buffer = JointStateBuffer()
        self.done_at: float | None = None
        # The recorded stream may be retuned (qos_overrides./<topic>.subscription.*) to match its
        # publisher; the StepResults are the simulator's lock-step protocol topic: fixed.
        self._js_sub = retunable_subscription(self, JointState, topic, self._on_joint_state, qos)
        self.topic = self._js_sub.topic_name
        if step_topic:
            self.create_subscription(StepResult, step_topic, self._on_step, qos)
        self.get_logger().info(
            f"recording {self.topic}"
            + (f" with episodes from {step_topic}" if step_topic else "")
            + f" -> {out}"
        )

    def _on_joint_state(self, msg: JointState) -> None:
        if self.done_at is not None:
            return
        try:
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            self.buffer.add_joint_state(
                stamp, msg.name, msg.position, msg.velocity, msg.effort, msg.header.frame_id
            )
        except Exception as err:  # a bad message is counted, never fatal
            self.buffer.rejected[type(err).__name__] += 1
            self.get_logger().warning(
                f"joint state refused: {err} ({sum(self.buffer.rejected.values())} refused so far)",
                throttle_duration_sec=1.0,
            )
            return
        if self.max_samples and len(self.buffer) >= self.max_samples:
            self.done_at = time.monotonic()

    def _on_step(self, msg: StepResult) -> None:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        self.buffer.add_step(stamp, int(msg.episode_id))

    def finish(self) -> int:
        """Write the bag; 0 when written, 1 when there was nothing valid to write."""
        refused = sum(self.buffer.rejected.values())
        try:
            self.buffer.write(self.out, self.topic, self.storage, RecordingInfo(recorder="recorder_node"))
        except BagError as err:
            self.get_logger().error(f"no bag written: {err} ({refused} joint states refused)")
            return 1
        source, slices = self.buffer.episode_slices()
        self.get_logger().info(
            f"wrote {self.out}: {len(self.buffer)} joint states, {len(slices)} episode(s) from {source}, "
            f"{refused} refused"
        )
        return 0


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``recorder_node``: 0 when a bag was written, 1 otherwise."""
    rclpy.init(args=args)
    node: RecorderNode | None = None
    try:
        node = RecorderNode()
        while rclpy.ok() and (node.done_at is None or time.monotonic() - node.done_at < _SETTLE_S):
            rclpy.spin_once(node, timeout_sec=0.1)
    except (SimError, ParameterException, StartError) as err:
        print(f"recorder_node: {err}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # stopping is how a recording usually ends: write what came
    finally:
        code = node.finish() if node is not None else 1
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
