"""Our bags carry what rosbag2 writes, checked field by field against a bag its recorder wrote
(tests/data/bags/, from the rosbag2 repository)."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

import pytest
import yaml

from c4il_sim.demonstrations.bags import ROS_DISTRO, BagError, DemonstrationWriter, read_demonstration
from mcap_records import read_mcap_summary

REAL = Path(__file__).parent / "data" / "bags" / "rosbag2_topics_and_service_events"
# Metadata version 8 wrote QoS enums as rmw's numbers; version 9 (Jazzy) writes their names.
V8_NAMES = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown"},
}


def _info(bag: Path) -> dict[str, Any]:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def _qos(topic_metadata: dict[str, Any]) -> list[dict[str, Any]]:
    """offered_qos_profiles in version 9's form (a list of dicts with named enums)."""
    raw = topic_metadata["offered_qos_profiles"]
    profiles = yaml.safe_load(raw) if isinstance(raw, str) else raw
    for profile in profiles:
        for key, names in V8_NAMES.items():
            if isinstance(profile[key], int):
                profile[key] = names[profile[key]]
    return list(profiles)


@pytest.fixture(scope="module")
def ours(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ours") / "demo"
    with DemonstrationWriter(out, ["slider", "hinge"]) as w:
        w.start_episode(seed=0)
        for i in range(3):
            w.add_sample(10**9 + i * 10**7, [0.1 * i, 0.2], [0.0, 0.0])
    return out


def test_the_real_bag_is_what_rosbag2_wrote() -> None:
    info = _info(REAL)
    assert info["storage_identifier"] == "mcap" and info["version"] == 8
    mcap = read_mcap_summary(REAL / info["relative_file_paths"][0])
    assert mcap.profile == "ros2" and mcap.library.startswith("libmcap")
    # Not a JointState bag: the reader says so and lists what it holds.
    with pytest.raises(
        BagError, match=r"no sensor_msgs/msg/JointState topic; its topics: /events/write_split"
    ):
        read_demonstration(REAL)


def test_metadata_yaml_has_every_field_rosbag2_writes(ours: Path) -> None:
    real, mine = _info(REAL), _info(ours)
    assert set(mine) == set(real)
    assert mine["version"] == 9 and mine["ros_distro"] == ROS_DISTRO == "jazzy"
    assert set(mine["files"][0]) == set(real["files"][0])
    real_topic = real["topics_with_message_count"][0]
    (my_topic,) = mine["topics_with_message_count"]
    assert set(my_topic) == set(real_topic) and set(my_topic["topic_metadata"]) == set(
        real_topic["topic_metadata"]
    )
    assert my_topic["topic_metadata"]["type_description_hash"].startswith("RIHS01_")


def test_one_offered_qos_profile_per_topic_in_rosbag2s_form(ours: Path) -> None:
    real_profiles = [_qos(t["topic_metadata"]) for t in _info(REAL)["topics_with_message_count"]]
    (mine,) = _qos(_info(ours)["topics_with_message_count"][0]["topic_metadata"])
    assert all(len(p) == 1 for p in real_profiles)
    # A plain publisher's profile, recorded: the one of /test_topic1 (reliable, volatile).
    (real,) = next(p for p in real_profiles if p[0]["durability"] == "volatile")
    assert mine == real


def test_mcap_channels_carry_rosbag2s_metadata(ours: Path) -> None:
    real_info, my_info = _info(REAL), _info(ours)
    real = read_mcap_summary(REAL / real_info["relative_file_paths"][0])
    mine = read_mcap_summary(ours / my_info["relative_file_paths"][0])
    assert mine.profile == real.profile == "ros2"
    assert (
        {enc for _n, enc in mine.schemas.values()}
        == {enc for _n, enc in real.schemas.values()}
        == {"ros2msg"}
    )
    hashes = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
        for t in my_info["topics_with_message_count"]
    }
    real_keys = {frozenset(c["metadata"]) for c in real.channels.values()}
    assert real_keys == {frozenset({"offered_qos_profiles", "topic_type_hash"})}
    for topic, channel in mine.channels.items():
        assert channel["message_encoding"] == "cdr"
        meta = channel["metadata"]
        assert isinstance(meta, dict) and set(meta) == {"offered_qos_profiles", "topic_type_hash"}
        assert meta["topic_type_hash"] == hashes[topic]
        assert _qos({"offered_qos_profiles": meta["offered_qos_profiles"]}) == _qos(
            my_info["topics_with_message_count"][0]["topic_metadata"]
        )
    # The bag's metadata is in the file too (a bare .mcap describes itself), with the same distro.
    assert {name for name, _m in mine.metadata} == {name for name, _m in real.metadata} == {"rosbag2"}
    (serialized,) = [m["serialized_metadata"] for name, m in mine.metadata if name == "rosbag2"]
    assert yaml.safe_load(serialized)["ros_distro"] == "jazzy"


def test_sqlite3_bags_carry_the_distro_in_their_database(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    with DemonstrationWriter(out, ["a"], storage="sqlite3") as w:
        w.start_episode()
        w.add_sample(0, [0.0])
    assert _info(out)["ros_distro"] == "jazzy"
    (db,) = out.glob("*.db3")
    with sqlite3.connect(db) as con:
        (text,) = con.execute("SELECT metadata FROM metadata").fetchone()
    assert yaml.safe_load(text)["ros_distro"] == "jazzy"
