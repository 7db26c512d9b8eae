"""`recorder_node` as a real process: records a live JointState topic, episodes from StepResults."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from c4il_msgs.msg import StepResult
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from c4il_sim.demonstrations.bags import read_demonstration
from ros_procs import ros_client, start_node

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000)


def _joint_state(stamp: Time, names: list[str], positions: list[float]) -> JointState:
    msg = JointState(name=names, position=positions, velocity=[0.5] * len(positions))
    msg.header.stamp = stamp
    return msg


def test_records_a_live_topic_with_episodes_from_step_results(tmp_path: Path) -> None:
    out = tmp_path / "live"
    params = {
        "topic": "/rec/joint_states",
        "step_result_topic": "/rec/step_result",
        "out": str(out),
        "storage": "sqlite3",
        "max_samples": 8,
    }
    with start_node("recorder_node", params=params) as proc, ros_client("recorder_probe") as client:
        js_pub = client.node.create_publisher(JointState, "/rec/joint_states", RELIABLE)
        step_pub = client.node.create_publisher(StepResult, "/rec/step_result", RELIABLE)
        client.wait_matched(js_pub, "recorder_node's joint_states subscription", proc=proc)
        client.wait_matched(step_pub, "recorder_node's step_result subscription", proc=proc)
        # Bad ones first: they are refused and counted, the node keeps recording.
        js_pub.publish(_joint_state(Time(sec=1), ["slider", "hinge"], [0.0, math.nan]))
        js_pub.publish(_joint_state(Time(sec=1), ["slider"], [0.0, 1.0]))
        k = 0
        for episode in (1, 2):
            for step in range(4):
                stamp = Time(sec=10 + k)
                result = StepResult(episode_id=episode, step_id=step)
                result.header.stamp = stamp
                # Either order: the node pairs them by stamp, not by arrival.
                if step % 2:
                    step_pub.publish(result)
                js_pub.publish(_joint_state(stamp, ["hinge", "slider"], [float(k), -float(k)]))
                if not step % 2:
                    step_pub.publish(result)
                k += 1
        assert proc.wait(timeout=30) == 0, proc.output()
        assert "2 refused" in proc.output()

    demo = read_demonstration(out)
    assert demo.topic == "/rec/joint_states" and demo.joint_names == ("hinge", "slider")
    assert [len(e) for e in demo.episodes] == [4, 4]
    positions = np.concatenate([e.positions for e in demo.episodes])
    np.testing.assert_array_equal(positions, [[float(i), -float(i)] for i in range(8)])
    assert demo.custom_data["c4il.episode_boundaries_from"] == "step_result"
    assert demo.info.recorder == "recorder_node"


def test_refuses_an_existing_out(tmp_path: Path) -> None:
    with start_node("recorder_node", params={"out": str(tmp_path)}) as proc:
        assert proc.wait(timeout=30) == 1
        assert "exists already" in proc.output()
