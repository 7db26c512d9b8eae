"""`bag_player` as a real process: lock-step answers to StepResults, real-time replay, bad starts."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from c4il_msgs.msg import StepResult
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from c4il_sim.demonstrations.bags import read_demonstration
from ros_procs import ros_client, start_node

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "bags" / "inverted_pendulum_expert"
RELIABLE = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000)
LATCHED = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
TOPICS = {"topic": "/bp/joint_states", "step_result_topic": "/bp/step_result", "info_topic": "/bp/info"}


def test_lockstep_answers_each_step_with_the_expert_sample() -> None:
    demo = read_demonstration(SHIPPED)
    # (learner episode index, learner step): steps in order, a second episode, a step past the end
    # of the expert episode (held at its last sample), and indices beyond the 5 expert episodes.
    steps = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0), (1, 1), (2, 5), (0, 5000), (5, 7), (9, 1000)]
    expected = [(e % 5, min(s, 1000)) for e, s in steps]
    got: list[JointState] = []
    info: list[String] = []
    params = {"bag": str(SHIPPED), "mode": "lockstep", **TOPICS}
    with start_node("bag_player", params=params) as proc, ros_client("lockstep_probe") as client:
        pub = client.node.create_publisher(StepResult, "/bp/step_result", RELIABLE)
        sub = client.node.create_subscription(JointState, "/bp/joint_states", got.append, RELIABLE)
        client.node.create_subscription(String, "/bp/info", info.append, LATCHED)
        client.wait_matched(pub, "bag_player's step_result subscription", proc=proc)
        client.wait_matched(sub, "bag_player's joint_states", proc=proc)
        for i, (episode, step) in enumerate(steps):
            # The episode id is the simulator's own count; the expert follows the episode index.
            msg = StepResult(episode_id=episode + 7, step_id=step, episode_index=episode)
            msg.header.stamp = Time(sec=100 + i, nanosec=1000 * i)
            pub.publish(msg)
        client.spin_until(lambda: len(got) >= len(steps), 20.0, f"{len(steps)} expert samples", proc)
        client.spin_until(lambda: bool(info), 10.0, "the latched demonstration info", proc)
        # Exactly one answer per step: nothing more arrives in the next half second.
        quiet_until = time.monotonic() + 0.5
        client.spin_until(
            lambda: len(got) > len(steps) or time.monotonic() > quiet_until, 5.0, "a quiet topic", proc
        )
        assert proc.alive()
    assert len(got) == len(steps)
    for i, (msg, (episode, index)) in enumerate(zip(got, expected, strict=True)):
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (100 + i, 1000 * i)
        assert msg.header.frame_id == f"episode_{episode + 1}/sample_{index}"
        assert list(msg.name) == ["slider", "hinge"]
        np.testing.assert_array_equal(msg.position, demo.episodes[episode].positions[index])
        velocities = demo.episodes[episode].velocities
        assert velocities is not None
        np.testing.assert_array_equal(msg.velocity, velocities[index])
    description = json.loads(info[0].data)
    assert description["episode_lengths"] == [1001] * 5
    assert description["env_id"] == "InvertedPendulum-v5" and description["mode"] == "lockstep"


def _sample_index(demo_positions: list[np.ndarray], msg: JointState) -> int:
    """Which sample of the episode this message is (positions are unique along an episode)."""
    hits = [i for i, p in enumerate(demo_positions) if np.array_equal(p, msg.position)]
    assert len(hits) == 1, f"message {list(msg.position)} matches samples {hits}"
    return hits[0]


def test_shipped_bag_replays_in_realtime() -> None:
    demo = read_demonstration(SHIPPED)
    first = list(demo.episodes[0].positions)
    got: list[JointState] = []
    params = {"bag": str(SHIPPED), "mode": "realtime", "rate": 4.0, **TOPICS}
    with start_node("bag_player", params=params) as proc, ros_client("realtime_probe") as client:
        client.node.create_subscription(JointState, "/bp/joint_states", got.append, RELIABLE)
        client.spin_until(lambda: len(got) >= 60, 30.0, "60 replayed joint states", proc)
    # We joined a stream already running: the samples are consecutive ones of episode 1.
    assert all(m.header.frame_id.startswith("episode_1/sample_") for m in got)
    indices = [_sample_index(first, m) for m in got]
    assert indices == list(range(indices[0], indices[0] + len(got)))
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps == sorted(stamps)


def _foreign_bag(path: Path) -> None:
    """A `ros2 bag record`-style bag with two JointState topics and no custom metadata."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    js = ts.types["sensor_msgs/msg/JointState"]
    header, stamp = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        for topic, offset in (("/arm/joint_states", 0.0), ("/other/joint_states", 100.0)):
            conn = w.add_connection(topic, "sensor_msgs/msg/JointState", typestore=ts)
            for i in range(3):
                msg = js(
                    header=header(stamp=stamp(sec=50, nanosec=i * 10_000_000), frame_id=""),
                    name=["a", "b"],
                    position=np.array([offset + i, -i], dtype=np.float64),
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                data = bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
                w.write(conn, 50 * 10**9 + i * 10_000_000 + 7, data)


def test_foreign_bag_topic_by_parameter_loops(tmp_path: Path) -> None:
    bag = tmp_path / "recorded"
    _foreign_bag(bag)
    got: list[JointState] = []
    params = {"bag": str(bag), "bag_topic": "/arm/joint_states", "loop": True, **TOPICS}
    with start_node("bag_player", params=params) as proc, ros_client("foreign_probe") as client:
        client.node.create_subscription(JointState, "/bp/joint_states", got.append, RELIABLE)
        client.spin_until(lambda: len(got) >= 12, 30.0, "12 replayed joint states", proc)
    # Three samples of /arm, over and over (never /other's), without velocities.
    slider = [m.position[0] for m in got]
    start = slider.index(0.0)
    assert slider[start : start + 9] == [0.0, 1.0, 2.0] * 3
    assert all(len(m.velocity) == 0 and m.header.frame_id.startswith("episode_1/") for m in got)


def test_bad_starts_fail_with_a_clear_message(tmp_path: Path) -> None:
    bag = tmp_path / "recorded"
    _foreign_bag(bag)
    cases = [
        ({"bag": str(tmp_path / "missing")}, "the path does not exist"),
        (
            {"bag": str(bag)},
            "several sensor_msgs/msg/JointState topics ['/arm/joint_states', '/other/joint_states']",
        ),
        ({"bag": str(SHIPPED), "mode": "fast"}, "parameter mode must be one of ['realtime', 'lockstep']"),
    ]
    for params, message in cases:
        with start_node("bag_player", params=params) as proc:
            assert proc.wait(timeout=30) == 2  # the one exit-code policy: cannot start
            assert message in proc.output()


def _driver_bag(path: Path, n: int, spacing_ns: int) -> None:
    """As a real robot's bag often is: header stamps all zero, no joint names; only the recorder's
    receive times say when each sample came."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    js = ts.types["sensor_msgs/msg/JointState"]
    header, stamp = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        for i in range(n):
            msg = js(
                header=header(stamp=stamp(sec=0, nanosec=0), frame_id=""),
                name=[],
                position=np.array([0.01 * i, -0.02 * i], dtype=np.float64),
                velocity=np.array([float("nan"), 1.0]),
                effort=np.zeros(0),
            )
            w.write(
                conn, 1_700_000_000 * 10**9 + i * spacing_ns, bytes(ts.serialize_cdr(msg, js.__msgtype__))
            )


def test_plays_a_driver_bag_once_paced_by_receive_times_to_a_late_subscriber(tmp_path: Path) -> None:
    bag = tmp_path / "robot"
    n, spacing_ns = 20, 50_000_000
    _driver_bag(bag, n, spacing_ns)
    got: list[JointState] = []
    params = {"bag": str(bag), "loop": False, "joint_names": ["slider", "hinge"], **TOPICS}
    with start_node("bag_player", params=params) as proc:
        # However late the subscriber comes, nothing is played before it is there.
        assert "waiting for 1 subscriber(s) on /bp/joint_states" in _wait_output(proc, "waiting for")
        with ros_client("late_probe") as client:
            client.node.create_subscription(JointState, "/bp/joint_states", got.append, RELIABLE)
            client.spin_until(lambda: len(got) >= n, 30.0, f"{n} joint states", proc)
            assert proc.wait(timeout=30) == 0  # loop:=false: done after the last sample
    assert [list(m.position) for m in got] == [[0.01 * i, -0.02 * i] for i in range(n)]
    assert all(list(m.name) == ["slider", "hinge"] for m in got)
    assert all(len(m.velocity) == 0 for m in got)  # NaN velocities were left out, never played
    assert "velocity left out: not finite in 20 message(s)" in proc.output()
    # Paced by receive times: never sooner than recorded (later is the machine's business).
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps[-1] - stamps[0] >= (n - 1) * spacing_ns - 5_000_000


def _wait_output(proc: object, text: str, timeout: float = 30.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = proc.output()  # type: ignore[attr-defined]
        if text in out:
            return str(out)
        time.sleep(0.1)
    raise AssertionError(f"{text!r} not in the node's output within {timeout} s: {proc.output()}")  # type: ignore[attr-defined]
