"""rosbags' writer made to write what rosbag2 (Jazzy) writes, so that our bags look like
`ros2 bag record`'s to every tool: the storage plugins, the message type store, the ``ros_distro``,
the offered QoS profile and the MCAP channel metadata.
"""

from __future__ import annotations

from io import BytesIO
from typing import Literal

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore

Storage = Literal["mcap", "sqlite3"]
STORAGES: tuple[Storage, ...] = ("mcap", "sqlite3")

#: rosbags' storage plugin of each `Storage`.
PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
#: The message definitions of ROS 2 Jazzy, for serializing and deserializing CDR.
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: ``ros_distro`` in metadata.yaml (rosbags writes ``rosbags``; `ros2 bag record` its distro).
ROS_DISTRO = "jazzy"
# rclpy's "infinite" duration, as rosbag2 writes it for deadline, lifespan and lease.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)
#: The profile our publishers offer for joint states (c4il_sim.nodes.runtime.STREAM_QOS: reliable,
#: volatile) as `ros2 bag record` stores an offered profile (history and depth are not offered,
#: so rosbag2 writes ``unknown`` and 0); `ros2 bag play` republishes with it.
OFFERED_QOS = Qos(
    history=QosHistory.UNKNOWN,
    depth=0,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE,
    deadline=_INFINITE,
    lifespan=_INFINITE,
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=_INFINITE,
    avoid_ros_namespace_conventions=False,
)


def _as_jazzy(metadata: str) -> str:
    return metadata.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}")


class _McapStorage(McapWriter):
    """rosbags' MCAP writer, with rosbag2's channel metadata (``topic_type_hash`` as well as
    ``offered_qos_profiles``) and its ``ros_distro`` in the embedded bag metadata."""

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        metadata = BytesIO()
        write_string(metadata, "offered_qos_profiles")
        write_string(metadata, offered_qos_profiles)
        write_string(metadata, "topic_type_hash")
        write_string(metadata, connection.digest)
        channel = Channel(connection.id, connection.msgtype, connection.topic, "cdr", metadata.getvalue())
        self.channels.append(channel)
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, channel, self.schemas)

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _as_jazzy(metadata))


class _Sqlite3Storage(Sqlite3Writer):
    def close(self, version: int, metadata: str) -> None:
        super().close(version, _as_jazzy(metadata))


class Rosbag2Writer(Writer):
    """A rosbags Writer whose bags carry what rosbag2 Jazzy writes (see `_McapStorage`)."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: _McapStorage, StoragePlugin.SQLITE3: _Sqlite3Storage}  # noqa: RUF012

    def close(self) -> None:
        super().close()
        self.metapath.write_text(_as_jazzy(self.metapath.read_text("utf8")), "utf8")
