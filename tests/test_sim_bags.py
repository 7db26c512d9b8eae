"""Demonstration bags (c4il_sim.demonstrations.bags): round trips, foreign bags, and every way a bag can be
bad."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from c4il_sim.demonstrations.bags import (
    DEFAULT_TOPIC,
    PARTIAL_MARKER,
    BagError,
    DemonstrationWriter,
    RecordingInfo,
    partial_path,
    read_demonstration,
)
from c4il_sim.errors import SimError

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "bags" / "inverted_pendulum_expert"
SHIPPED_POLICY = REPO / "bags" / "inverted_pendulum_expert.zip"
TS = get_typestore(Stores.ROS2_JAZZY)
JS = "sensor_msgs/msg/JointState"
NAMES = ["slider", "hinge", "elbow"]
INFO = RecordingInfo(
    env_id="InvertedPendulum-v5",
    seed=7,
    policy="expert.zip",
    policy_sha256="ab" * 32,
    dt=0.04,
    deterministic=True,
    recorder="test",
)


def _episodes(rng: np.random.Generator, lengths: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(rng.normal(size=(n, len(NAMES))), rng.normal(size=(n, len(NAMES)))) for n in lengths]


def _write_ours(out: Path, storage: str, episodes: list[tuple[np.ndarray, np.ndarray]], t0: int) -> list[int]:
    """Write with DemonstrationWriter; returns every sample's stamp."""
    stamps = []
    k = 0
    with DemonstrationWriter(out, NAMES, storage=storage, info=INFO) as w:  # type: ignore[arg-type]
        for e, (pos, vel) in enumerate(episodes):
            w.start_episode(seed=7 + e)
            for p, v in zip(pos, vel, strict=True):
                stamp = t0 + k * 40_000_000
                w.add_sample(stamp, p, v)
                stamps.append(stamp)
                k += 1
            w.end_episode(total_return=float(len(pos)), terminated=e == 0, truncated=e != 0)
    return stamps


def _js(stamp_ns: int, names: list[str], pos: list[float], vel: list[float], frame_id: str = "") -> object:
    Header = TS.types["std_msgs/msg/Header"]
    Time = TS.types["builtin_interfaces/msg/Time"]
    return TS.types[JS](
        header=Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame_id),
        name=names,
        position=np.array(pos, dtype=np.float64),
        velocity=np.array(vel, dtype=np.float64),
        effort=np.zeros(0, dtype=np.float64),
    )


def _write_foreign(path: Path, storage: StoragePlugin, topics: dict[str, list[object]]) -> None:
    """A bag as `ros2 bag record` leaves it: no custom metadata, bag time = receive time."""
    with Writer(path, version=9, storage_plugin=storage) as w:
        for topic, msgs in topics.items():
            kind = msgs[0].__msgtype__  # type: ignore[attr-defined]
            conn = w.add_connection(topic, kind, typestore=TS)
            for i, m in enumerate(msgs):
                # Receive time lags the header stamp, as it does in a live recording.
                w.write(conn, 1_000_000_000_000 + i * 10_000_000 + 123, bytes(TS.serialize_cdr(m, kind)))


# --------------------------------------------------------------------------------------------
# Round trips


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_gives_the_same_messages(tmp_path: Path, storage: str) -> None:
    rng = np.random.default_rng(1)
    episodes = _episodes(rng, [5, 8, 3])
    out = tmp_path / "demo"
    stamps = _write_ours(out, storage, episodes, t0=1_700_000_000_123_456_789)

    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]  # no temporary left beside it
    demo = read_demonstration(out)
    assert demo.topic == DEFAULT_TOPIC
    assert demo.joint_names == tuple(NAMES)
    assert demo.episode_source == "metadata"
    assert [len(e) for e in demo.episodes] == [5, 8, 3]
    assert [e.index for e in demo.episodes] == [1, 2, 3]
    assert [e.seed for e in demo.episodes] == [7, 8, 9]
    assert [e.total_return for e in demo.episodes] == [5.0, 8.0, 3.0]
    assert [e.terminated for e in demo.episodes] == [True, False, False]
    assert demo.info == INFO
    for (pos, vel), e in zip(episodes, demo.episodes, strict=True):
        np.testing.assert_array_equal(e.positions, pos)
        assert e.velocities is not None
        np.testing.assert_array_equal(e.velocities, vel)
        assert e.efforts is None
    np.testing.assert_array_equal(np.concatenate([e.stamps_ns for e in demo.episodes]), stamps)

    # The raw bag: metadata version 9, the requested storage, bag time = header stamp, tags.
    with Reader(out) as reader:
        assert reader.storage.metadata.custom["c4il.format"] == "c4il-demonstration-1"
        raw = [(t, TS.deserialize_cdr(bytes(d), JS)) for _c, t, d in reader.messages()]
    meta = (out / "metadata.yaml").read_text()
    assert "version: 9" in meta and f"storage_identifier: {storage}" in meta
    assert [t for t, _m in raw] == stamps
    tags = [m.header.frame_id for _t, m in raw]
    assert tags == ["episode_1"] * 5 + ["episode_2"] * 8 + ["episode_3"] * 3


def test_writer_refuses_an_existing_output_and_bad_samples(tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagError, match="exists already"):
        DemonstrationWriter(tmp_path / "taken", NAMES)
    with pytest.raises(BagError, match="unknown storage"):
        DemonstrationWriter(tmp_path / "x", NAMES, storage="rosbag1")  # type: ignore[arg-type]

    out = tmp_path / "demo"
    with pytest.raises(BagError, match="not finite"), DemonstrationWriter(out, NAMES) as w:
        w.start_episode()
        w.add_sample(10, [0.0, 1.0, 2.0])
        w.add_sample(20, [0.0, float("nan"), 2.0])
    # The failed recording left nothing: neither a bag nor its temporary folder.
    assert sorted(tmp_path.iterdir()) == [tmp_path / "taken"]

    with pytest.raises(BagError, match="expected 3"), DemonstrationWriter(out, NAMES) as w:
        w.start_episode()
        w.add_sample(10, [0.0, 1.0])
    assert not out.exists() and not partial_path(out).exists()


def test_bag_error_is_a_sim_error() -> None:
    assert issubclass(BagError, SimError)


# --------------------------------------------------------------------------------------------
# Bags from elsewhere


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_reads_a_ros2_bag_record_style_bag(tmp_path: Path, storage: StoragePlugin) -> None:
    # No custom metadata, another topic name, another topic beside it, joint order that changes
    # between messages, header stamps that differ from bag times.
    msgs = [
        _js(5_000_000_000, ["a", "b"], [1.0, 2.0], [0.1, 0.2]),
        _js(5_020_000_000, ["b", "a"], [4.0, 3.0], [0.4, 0.3]),
        _js(5_040_000_000, ["a", "b"], [5.0, 6.0], [0.5, 0.6]),
    ]
    other = [TS.types["std_msgs/msg/String"](data="hello")]
    bag = tmp_path / "rosbag2_2026_01_01-00_00_00"
    _write_foreign(bag, storage, {"/robot/joint_states": msgs, "/chatter": other})

    demo = read_demonstration(bag)
    assert demo.topic == "/robot/joint_states"
    assert demo.joint_names == ("a", "b")
    assert demo.episode_source == "single" and len(demo.episodes) == 1
    assert demo.info == RecordingInfo() and demo.custom_data == {}
    ep = demo.episodes[0]
    np.testing.assert_array_equal(ep.positions, [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    assert ep.velocities is not None
    np.testing.assert_array_equal(ep.velocities, [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    np.testing.assert_array_equal(ep.stamps_ns, [5_000_000_000, 5_020_000_000, 5_040_000_000])

    # The bare storage file reads too (what is left of an interrupted `ros2 bag record`).
    storage_file = next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    np.testing.assert_array_equal(read_demonstration(storage_file).episodes[0].positions, ep.positions)


def test_episode_tags_split_a_bag_without_metadata(tmp_path: Path) -> None:
    # What `ros2 bag play` of our bag re-recorded gives: the tags, no custom data.
    tags = ["episode_3", "episode_3", "episode_4/sample_0", "episode_4/sample_1", "episode_4", "episode_3"]
    msgs = [_js(10**9 + i, ["j"], [float(i)], [0.0], tag) for i, tag in enumerate(tags)]
    bag = tmp_path / "replayed"
    _write_foreign(bag, StoragePlugin.MCAP, {"/expert/joint_states": msgs})
    demo = read_demonstration(bag)
    assert demo.episode_source == "frame_id"
    assert [(e.index, len(e)) for e in demo.episodes] == [(3, 2), (4, 3), (3, 1)]
    np.testing.assert_array_equal(demo.episodes[1].positions[:, 0], [2.0, 3.0, 4.0])


def test_several_joint_state_topics_need_a_choice(tmp_path: Path) -> None:
    left = [_js(10**9, ["l"], [1.0], [])]
    right = [_js(10**9, ["r"], [2.0], []), _js(2 * 10**9, ["r"], [3.0], [])]
    bag = tmp_path / "two"
    _write_foreign(bag, StoragePlugin.SQLITE3, {"/left/joint_states": left, "/right/joint_states": right})
    with pytest.raises(BagError, match=r"several .*\['/left/joint_states', '/right/joint_states'\]"):
        read_demonstration(bag)
    demo = read_demonstration(bag, topic="/right/joint_states")
    assert demo.joint_names == ("r",)
    np.testing.assert_array_equal(demo.episodes[0].positions[:, 0], [2.0, 3.0])
    assert demo.episodes[0].velocities is None  # the messages carry none
    with pytest.raises(BagError, match=r"'/middle' of .* is not in the bag"):
        read_demonstration(bag, topic="/middle")


def test_no_joint_state_topic(tmp_path: Path) -> None:
    bag = tmp_path / "strings"
    _write_foreign(bag, StoragePlugin.MCAP, {"/chatter": [TS.types["std_msgs/msg/String"](data="x")]})
    with pytest.raises(BagError, match=r"no sensor_msgs/msg/JointState topic; its topics: /chatter"):
        read_demonstration(bag)


def test_non_finite_positions_are_left_out_and_said_and_names_must_not_change(tmp_path: Path) -> None:
    nan = [
        _js(10**9, ["a"], [1.0], []),
        _js(2 * 10**9, ["a"], [float("nan")], []),
        _js(3 * 10**9, ["a"], [2.0], []),
    ]
    _write_foreign(tmp_path / "nan", StoragePlugin.MCAP, {"/js": nan})
    demo = read_demonstration(tmp_path / "nan")
    np.testing.assert_array_equal(demo.episodes[0].positions[:, 0], [1.0, 2.0])
    assert demo.notes == ("1 message(s) with non-finite positions left out",)
    only_nan = [_js(10**9, ["a"], [float("inf")], [])]
    _write_foreign(tmp_path / "only_nan", StoragePlugin.MCAP, {"/js": only_nan})
    with pytest.raises(BagError, match=r"no message on /js .* has finite positions"):
        read_demonstration(tmp_path / "only_nan")
    renamed = [_js(10**9, ["a"], [1.0], []), _js(2 * 10**9, ["z"], [1.0], [])]
    _write_foreign(tmp_path / "renamed", StoragePlugin.MCAP, {"/js": renamed})
    with pytest.raises(BagError, match=r"joint names change .* choose the joints to read with joint_names"):
        read_demonstration(tmp_path / "renamed")


def test_a_broadcaster_stream_shuffled_extra_joints_nan_velocities(tmp_path: Path) -> None:
    """What ros2_control's joint_state_broadcaster publishes: any order, joints we do not want,
    NaN where a joint has no velocity interface."""
    msgs = [
        _js(10**9, ["gripper", "hinge", "slider"], [9.0, 0.1, 0.2], [float("nan"), 1.0, 2.0]),
        _js(2 * 10**9, ["slider", "gripper", "hinge"], [0.4, 9.0, 0.3], [2.0, float("nan"), 1.0]),
        _js(3 * 10**9, ["hinge"], [0.5], [1.0]),  # a second publisher on the topic: only one joint
    ]
    _write_foreign(tmp_path / "js", StoragePlugin.MCAP, {"/joint_states": msgs})
    demo = read_demonstration(tmp_path / "js", joint_names=["slider", "hinge"])
    assert demo.joint_names == ("slider", "hinge")
    np.testing.assert_array_equal(demo.episodes[0].positions, [[0.2, 0.1], [0.4, 0.3]])
    np.testing.assert_array_equal(demo.episodes[0].velocities, [[2.0, 1.0], [2.0, 1.0]])
    assert demo.notes == ("1 message(s) without all of ['slider', 'hinge'] left out",)
    everything = read_demonstration(tmp_path / "js", joint_names=["gripper", "hinge"])
    assert everything.episodes[0].velocities is None  # NaN for the gripper: the field is left out
    assert "velocity left out: not finite in 2 message(s)" in everything.notes
    with pytest.raises(BagError, match="joint names change"):
        read_demonstration(tmp_path / "js")


def test_messages_without_names_need_joint_names(tmp_path: Path) -> None:
    msgs = [_js(0, [], [0.1, 0.2], []), _js(0, [], [0.3, 0.4], [])]  # as some Humble drivers publish
    _write_foreign(tmp_path / "nameless", StoragePlugin.SQLITE3, {"/joint_states": msgs})
    with pytest.raises(BagError, match=r"carry no joint names .* joint_names"):
        read_demonstration(tmp_path / "nameless")
    demo = read_demonstration(tmp_path / "nameless", joint_names=["slider", "hinge"])
    np.testing.assert_array_equal(demo.episodes[0].positions, [[0.1, 0.2], [0.3, 0.4]])
    with pytest.raises(BagError, match="no names and 2 positions; joint_names gives 3"):
        read_demonstration(tmp_path / "nameless", joint_names=["a", "b", "c"])


def test_receive_times_are_kept_beside_the_header_stamps(tmp_path: Path) -> None:
    msgs = [_js(0, ["a"], [float(i)], []) for i in range(3)]  # all-zero stamps, as real bags carry
    _write_foreign(tmp_path / "zero", StoragePlugin.MCAP, {"/js": msgs})
    episode = read_demonstration(tmp_path / "zero").episodes[0]
    np.testing.assert_array_equal(episode.stamps_ns, [0, 0, 0])
    assert episode.log_times_ns is not None
    np.testing.assert_array_equal(episode.log_times_ns - episode.log_times_ns[0], [0, 10_000_000, 20_000_000])


# --------------------------------------------------------------------------------------------
# Missing, half-written, truncated, corrupt


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        read_demonstration(tmp_path / "nope")


def test_half_written_bag_is_recognised(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    w = DemonstrationWriter(out, NAMES)
    w.open()
    w.start_episode()
    for i in range(50):
        w.add_sample(i, [0.0, 1.0, 2.0])
    # Mid-recording (as a killed recorder leaves it): nothing at `out`, a marked temporary beside.
    tmp = partial_path(out)
    assert not out.exists() and (tmp / PARTIAL_MARKER).is_file()
    with pytest.raises(BagError, match="does not exist"):
        read_demonstration(out)
    for path in (tmp, tmp / out.name, next((tmp / out.name).iterdir())):
        with pytest.raises(BagError, match="half-written recording"):
            read_demonstration(path)
    w.abort()
    assert not tmp.exists()


def test_folder_without_metadata_is_not_a_bag(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    _write_ours(out, "sqlite3", _episodes(np.random.default_rng(0), [4]), t0=0)
    (out / "metadata.yaml").unlink()
    with pytest.raises(BagError, match=r"metadata.yaml is missing.*\['demo.db3'\].*ros2 bag reindex"):
        read_demonstration(out)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_truncated_bag_gives_a_clear_error(tmp_path: Path, storage: str) -> None:
    out = tmp_path / "demo"
    _write_ours(out, storage, _episodes(np.random.default_rng(0), [400]), t0=0)
    data_file = next(p for p in out.iterdir() if p.suffix in (".mcap", ".db3"))
    size = data_file.stat().st_size
    with data_file.open("r+b") as f:
        f.truncate(size // 2)
    with pytest.raises(BagError, match="truncated or corrupt"):
        read_demonstration(out)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_corrupt_bag_gives_a_clear_error(tmp_path: Path, storage: str) -> None:
    out = tmp_path / "demo"
    _write_ours(out, storage, _episodes(np.random.default_rng(0), [50]), t0=0)
    data_file = next(p for p in out.iterdir() if p.suffix in (".mcap", ".db3"))
    data_file.write_bytes(os.urandom(data_file.stat().st_size))
    with pytest.raises(BagError, match="truncated or corrupt"):
        read_demonstration(out)


def test_corrupt_metadata_gives_a_clear_error(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    _write_ours(out, "mcap", _episodes(np.random.default_rng(0), [5]), t0=0)
    (out / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: [")
    with pytest.raises(BagError, match="truncated or corrupt"):
        read_demonstration(out)


def test_inconsistent_episode_metadata_falls_back_to_the_tags(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    _write_ours(out, "mcap", _episodes(np.random.default_rng(0), [3, 2]), t0=0)
    meta = out / "metadata.yaml"
    text = meta.read_text()
    assert '"length": 3' in text
    meta.write_text(text.replace('"length": 3', '"length": 30'))
    demo = read_demonstration(out)
    assert demo.episode_source == "frame_id"
    assert [len(e) for e in demo.episodes] == [3, 2]


# --------------------------------------------------------------------------------------------
# The shipped demonstration


def test_shipped_demonstration() -> None:
    demo = read_demonstration(SHIPPED)
    assert demo.joint_names == ("slider", "hinge")
    assert demo.episode_source == "metadata"
    assert [len(e) for e in demo.episodes] == [1001] * 5
    assert [e.total_return for e in demo.episodes] == [1000.0] * 5  # balanced the full 1000 steps
    assert demo.info.env_id == "InvertedPendulum-v5" and demo.info.dt == pytest.approx(0.04)
    assert demo.info.policy_sha256 == hashlib.sha256(SHIPPED_POLICY.read_bytes()).hexdigest()
    for e in demo.episodes:
        np.testing.assert_allclose(np.diff(e.stamps_ns), 40_000_000)
        assert np.abs(e.positions[:, 1]).max() < 0.2  # the pole stayed up (hinge angle, rad)
    assert "c4il record" in demo.custom_data["c4il.command"]
    assert json.loads(demo.custom_data["c4il.joint_names"]) == ["slider", "hinge"]
    size = sum(p.stat().st_size for p in SHIPPED.rglob("*"))
    assert size < 5 * 2**20 and SHIPPED_POLICY.stat().st_size < 5 * 2**20


def test_bags_module_is_ros_free() -> None:
    code = (
        "import sys, c4il_sim.demonstrations.bags, c4il_sim.demonstrations.playback, "
        "c4il_sim.demonstrations.recorder; print('rclpy' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"
