"""Demonstrations as rosbag2 bags: write them, and read ours or any bag `ros2 bag record` wrote.

ROS-free (the pure-Python `rosbags` library only), so that the learner can load a demonstration
in-process and tests need no ROS graph.

Layout of a bag written here (the *demonstration format*):

- one topic of `sensor_msgs/msg/JointState` (default ``/expert/joint_states``), one message per
  environment sample: the sample after ``reset`` and the one after every step, so an episode of
  ``T`` steps has ``T + 1`` samples. Standard types only, so `ros2 bag play` works on any machine.
- the bag timestamp of a message equals its ``header.stamp``.
- episode boundaries, twice:
    1. in the bag's custom metadata (rosbag2 metadata version 9, ``custom_data``), key
       ``c4il.episodes``: a JSON list of ``{"index", "first", "length", "seed", "return",
       "terminated", "truncated"}``; plus the recording's provenance (``c4il.env_id``,
       ``c4il.seed``, ``c4il.policy``, ``c4il.policy_sha256``, ``c4il.dt``, ...).
    2. in every message's ``header.frame_id``: ``episode_<k>`` (k = 1, 2, ...). JointState's
       frame id names no TF frame (joint states live in joint space), so it is free to carry the
       episode, and unlike custom metadata it survives `ros2 bag play` -> `ros2 bag record`, a
       single-topic recording, or a `recorder_node` recording of the bag player's output.
  The reader uses (1) when it is present and consistent, else (2) (a new episode wherever k
  changes; ``episode_<k>/sample_<i>`` is accepted too), else it treats the whole topic as one
  episode.
- written to ``<out>.partial/<name>/`` (with a marker file ``RECORDING_IN_PROGRESS`` in
  ``<out>.partial/``) and renamed to ``<out>`` only after rosbags has closed the bag (the sqlite3
  writer commits and the MCAP writer writes its footer only at close): a recording that is
  killed leaves a ``.partial`` folder that the reader recognises and refuses, never a bag at
  ``<out>``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore

from c4il_sim.conventions import episode_tag, parse_episode_tag
from c4il_sim.errors import SimError

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
DEFAULT_TOPIC = "/expert/joint_states"
FORMAT_VERSION = "c4il-demonstration-1"
PARTIAL_SUFFIX = ".partial"
PARTIAL_MARKER = "RECORDING_IN_PROGRESS"
Storage = Literal["mcap", "sqlite3"]
STORAGES: tuple[Storage, ...] = ("mcap", "sqlite3")

_PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_JointState = _TYPESTORE.types[JOINT_STATE_TYPE]
_Header = _TYPESTORE.types["std_msgs/msg/Header"]
_Time = _TYPESTORE.types["builtin_interfaces/msg/Time"]


class BagError(SimError):
    """A bag is missing, incomplete, corrupt or not a demonstration; or a bag cannot be written."""


# --------------------------------------------------------------------------------------------
# What rosbag2 (Jazzy) writes, so that our bags look like `ros2 bag record`'s to every tool

#: ``ros_distro`` in metadata.yaml (rosbags writes ``rosbags``; `ros2 bag record` its distro).
ROS_DISTRO = "jazzy"
# rclpy's "infinite" duration, as rosbag2 writes it for deadline, lifespan and lease.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)
#: The profile our publishers offer for joint states (c4il_sim.node_runtime.STREAM_QOS: reliable,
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


class _Rosbag2Writer(Writer):
    """A rosbags Writer whose bags carry what rosbag2 Jazzy writes (see `_McapStorage`)."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: _McapStorage, StoragePlugin.SQLITE3: _Sqlite3Storage}  # noqa: RUF012

    def close(self) -> None:
        super().close()
        self.metapath.write_text(_as_jazzy(self.metapath.read_text("utf8")), "utf8")


@dataclass(frozen=True)
class RecordingInfo:
    """Provenance of a recorded demonstration; every field is None when the bag does not say.

    :param env_id: Gymnasium environment id, e.g. ``InvertedPendulum-v5``.
    :param seed: the seed of the first episode (episode k was reset with ``seed + k - 1``).
    :param policy: the policy file as given to the recorder.
    :param policy_sha256: SHA-256 of the policy file's bytes.
    :param dt: environment time step in seconds (the spacing of the samples' stamps).
    :param deterministic: whether the policy's actions were deterministic.
    :param recorder: what wrote the bag (``c4il record``, ``recorder_node``, ...).
    """

    env_id: str | None = None
    seed: int | None = None
    policy: str | None = None
    policy_sha256: str | None = None
    dt: float | None = None
    deterministic: bool | None = None
    recorder: str | None = None

    def to_custom_data(self) -> dict[str, str]:
        """This info as rosbag2 custom metadata (string values, keys ``c4il.<field>``)."""
        out: dict[str, str] = {"c4il.format": FORMAT_VERSION}
        for name, value in self.__dict__.items():
            if value is not None:
                out[f"c4il.{name}"] = json.dumps(value) if not isinstance(value, str) else value
        return out

    @classmethod
    def from_custom_data(cls, custom: Mapping[str, str]) -> RecordingInfo:
        """Parse what `to_custom_data` wrote; unknown or unparsable values become None."""

        def get(name: str, kind: type) -> Any:
            raw = custom.get(f"c4il.{name}")
            if raw is None:
                return None
            if kind is str:
                return raw
            try:
                value = json.loads(raw)
            except ValueError:
                return None
            if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
                return float(value)
            return (
                value if isinstance(value, kind) and not (kind is int and isinstance(value, bool)) else None
            )

        return cls(
            env_id=get("env_id", str),
            seed=get("seed", int),
            policy=get("policy", str),
            policy_sha256=get("policy_sha256", str),
            dt=get("dt", float),
            deterministic=get("deterministic", bool),
            recorder=get("recorder", str),
        )


@dataclass(frozen=True)
class Episode:
    """One episode of joint states, in the bag's order.

    :param index: 1-based episode number.
    :param positions: (T, n) joint positions, columns in `Demonstration.joint_names` order.
    :param velocities: (T, n) joint velocities, or None when the bag's messages carry none.
    :param efforts: (T, n) joint efforts, or None when the bag's messages carry none.
    :param stamps_ns: (T,) int64 header stamps in nanoseconds.
    :param log_times_ns: (T,) int64 times the recorder received each message (the bag's own
        timestamps, what `ros2 bag play` paces by); None when not known.
    :param seed: the reset seed of this episode, when the bag records it.
    :param total_return: the environment's return of this episode, when the bag records it.
    :param terminated: whether the episode ended in a terminal state, when the bag records it.
    :param truncated: whether the episode ended by a time limit, when the bag records it.
    """

    index: int
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64] | None
    efforts: NDArray[np.float64] | None
    stamps_ns: NDArray[np.int64]
    seed: int | None = None
    total_return: float | None = None
    terminated: bool | None = None
    truncated: bool | None = None
    log_times_ns: NDArray[np.int64] | None = None

    def __len__(self) -> int:
        return int(self.positions.shape[0])


EpisodeSource = Literal["metadata", "frame_id", "single"]


@dataclass(frozen=True)
class Demonstration:
    """A bag's joint-state topic, split into episodes.

    :param path: the bag that was read.
    :param topic: the JointState topic that was read.
    :param joint_names: the n joint names, in the column order of every episode's arrays.
    :param episodes: the episodes, at least one, none empty.
    :param info: provenance from the bag's custom metadata (all None for foreign bags).
    :param custom_data: the bag's raw custom metadata (empty when it has none).
    :param episode_source: where the episode boundaries came from: ``metadata`` (our custom
        data), ``frame_id`` (the ``episode_<k>`` tags) or ``single`` (no boundaries known: the
        whole topic is one episode).
    :param notes: what the reader left out and why (messages without the chosen joints, velocity
        or effort fields with NaN, as ros2_control publishes for joints without such an interface).
    """

    path: Path
    topic: str
    joint_names: tuple[str, ...]
    episodes: tuple[Episode, ...]
    info: RecordingInfo = field(default_factory=RecordingInfo)
    custom_data: Mapping[str, str] = field(default_factory=dict)
    episode_source: EpisodeSource = "single"
    notes: tuple[str, ...] = ()

    @property
    def n_samples(self) -> int:
        """Number of joint-state messages over all episodes."""
        return sum(len(e) for e in self.episodes)

    def summary(self) -> str:
        """One line for logs: topic, joints, episode lengths and provenance."""
        lengths = [len(e) for e in self.episodes]
        parts = [
            f"{self.path.name}: {self.topic}, {len(self.episodes)} episode(s) of {lengths} samples",
            f"joints {list(self.joint_names)}",
            f"episodes from {self.episode_source}",
        ]
        if self.info.env_id:
            parts.append(f"env {self.info.env_id}, seed {self.info.seed}, policy {self.info.policy}")
        return "; ".join(parts)


# --------------------------------------------------------------------------------------------
# Writing


def partial_path(out: Path) -> Path:
    """The temporary sibling folder a recording to ``out`` is written in."""
    return out.with_name(out.name + PARTIAL_SUFFIX)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _prepare_partial(out: Path) -> Path:
    """Create ``<out>.partial`` with its marker; clear a stale one left by a killed recording."""
    tmp = partial_path(out)
    if tmp.exists():
        marker = tmp / PARTIAL_MARKER
        if not marker.is_file():
            raise BagError(
                f"{tmp} exists and is not an interrupted recording (no {PARTIAL_MARKER} in it); "
                "move it away to record to " + str(out)
            )
        try:
            pid = int(marker.read_text().split()[0])
        except (ValueError, IndexError, OSError):
            pid = -1
        if pid > 0 and pid != os.getpid() and _pid_alive(pid):
            raise BagError(f"another recording to {out} is in progress (process {pid}, folder {tmp})")
        # A recording that was killed: its bag was never closed and cannot be read; drop it.
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    (tmp / PARTIAL_MARKER).write_text(f"{os.getpid()}\nrecording to {out.name}; incomplete until renamed\n")
    return tmp


def _as_row(values: Sequence[float] | NDArray[np.float64] | None, n: int, what: str) -> NDArray[np.float64]:
    if values is None:
        return np.zeros(0, dtype=np.float64)
    row = np.asarray(values, dtype=np.float64).reshape(-1)
    if row.shape[0] not in (0, n):
        raise BagError(f"{what} has {row.shape[0]} values; expected {n} (one per joint) or none")
    if not np.all(np.isfinite(row)):
        raise BagError(f"{what} is not finite: {row.tolist()}; a demonstration never stores NaN/inf")
    return row


class DemonstrationWriter:
    """Writes one demonstration bag, episode by episode; use as a context manager.

    >>> with DemonstrationWriter(Path("bags/demo"), ["slider", "hinge"], info=info) as w:
    ...     w.start_episode(seed=0)
    ...     w.add_sample(stamp_ns, positions, velocities)  # (n,), (n,)
    ...     w.end_episode(total_return=1000.0, terminated=False, truncated=True)

    Leaving the block normally finishes the bag (closes it, renames it to ``out``); leaving it
    by an exception aborts and deletes the temporary folder.
    """

    def __init__(
        self,
        out: Path | str,
        joint_names: Sequence[str],
        *,
        topic: str = DEFAULT_TOPIC,
        storage: Storage = "mcap",
        info: RecordingInfo | None = None,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        self.out = Path(out)
        if self.out.exists():
            raise BagError(f"{self.out} exists already; choose another output path or delete it")
        if storage not in _PLUGINS:
            raise BagError(f"unknown storage {storage!r}; expected one of {list(STORAGES)}")
        if not joint_names or len(set(joint_names)) != len(joint_names):
            raise BagError(f"joint names must be non-empty and unique; got {list(joint_names)}")
        if not topic.startswith("/"):
            raise BagError(f"topic must be absolute (start with '/'); got {topic!r}")
        self.joint_names = tuple(joint_names)
        self.topic = topic
        self.storage: Storage = storage
        self.info = info or RecordingInfo()
        self.custom_data = dict(custom_data or {})
        self._episodes: list[dict[str, Any]] = []
        self._current: dict[str, Any] | None = None
        self._count = 0
        self._last_stamp = -1
        self._tmp: Path | None = None
        self._writer: Writer | None = None
        self._connection: Any = None

    # The writer's life cycle ---------------------------------------------------------------

    def open(self) -> None:
        """Create the temporary bag; nothing exists at ``out`` until `close`."""
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = _prepare_partial(self.out)
        self._writer = _Rosbag2Writer(
            self._tmp / self.out.name, version=9, storage_plugin=_PLUGINS[self.storage]
        )
        self._writer.open()
        self._connection = self._writer.add_connection(
            self.topic, JOINT_STATE_TYPE, typestore=_TYPESTORE, offered_qos_profiles=[OFFERED_QOS]
        )

    def close(self) -> Path:
        """Finish the bag: store the metadata, close it, move it to ``out``. Returns ``out``."""
        if self._writer is None or self._tmp is None:
            raise BagError("the writer is not open")
        if self._current is not None:
            self.end_episode()
        if not self._episodes:
            raise BagError("no samples were written; a demonstration needs at least one episode")
        for key, value in {**self.custom_data, **self.info.to_custom_data()}.items():
            self._writer.set_custom_data(key, value)
        self._writer.set_custom_data("c4il.topic", self.topic)
        self._writer.set_custom_data("c4il.joint_names", json.dumps(list(self.joint_names)))
        self._writer.set_custom_data("c4il.episodes", json.dumps(self._episodes))
        self._writer.close()
        self._writer = None
        if self.out.exists():
            raise BagError(f"{self.out} appeared while recording; the new bag stays at {self._tmp}")
        # Atomic on one file system: `out` is either absent or a complete bag.
        (self._tmp / self.out.name).rename(self.out)
        shutil.rmtree(self._tmp)
        self._tmp = None
        return self.out

    def abort(self) -> None:
        """Drop the temporary bag (after an error); ``out`` is never created."""
        writer, self._writer = self._writer, None
        if writer is not None:
            # The folder goes anyway; a failing abort must not hide the error that led here.
            with contextlib.suppress(Exception):
                writer.abort()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self) -> DemonstrationWriter:
        self.open()
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # Episodes and samples ---------------------------------------------------------------

    def start_episode(self, seed: int | None = None) -> int:
        """Begin a new episode (ends the current one first). Returns its 1-based index."""
        if self._current is not None:
            self.end_episode()
        self._current = {
            "index": len(self._episodes) + 1,
            "first": self._count,
            "length": 0,
            "seed": seed,
            "return": None,
            "terminated": None,
            "truncated": None,
        }
        return int(self._current["index"])

    def add_sample(
        self,
        stamp_ns: int,
        positions: Sequence[float] | NDArray[np.float64],
        velocities: Sequence[float] | NDArray[np.float64] | None = None,
        efforts: Sequence[float] | NDArray[np.float64] | None = None,
    ) -> None:
        """Write one joint state of the current episode.

        :param stamp_ns: header stamp and bag time in ns; not earlier than the previous sample's.
        :param positions: (n,) positions in `joint_names` order.
        :param velocities: (n,) velocities, or None.
        :param efforts: (n,) efforts, or None.
        """
        if self._writer is None:
            raise BagError("the writer is not open")
        if self._current is None:
            raise BagError("add_sample before start_episode")
        stamp_ns = int(stamp_ns)
        if stamp_ns < 0 or stamp_ns < self._last_stamp:
            raise BagError(f"stamp {stamp_ns} ns is negative or earlier than the previous {self._last_stamp}")
        n = len(self.joint_names)
        pos = _as_row(positions, n, "positions")
        if pos.shape[0] != n:
            raise BagError(f"positions has {pos.shape[0]} values; expected {n} (one per joint)")
        msg = _JointState(
            header=_Header(
                stamp=_Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000),
                frame_id=episode_tag(int(self._current["index"])),
            ),
            name=list(self.joint_names),
            position=pos,
            velocity=_as_row(velocities, n, "velocities"),
            effort=_as_row(efforts, n, "efforts"),
        )
        data = bytes(_TYPESTORE.serialize_cdr(msg, JOINT_STATE_TYPE))
        self._writer.write(self._connection, stamp_ns, data)
        self._count += 1
        self._last_stamp = stamp_ns
        self._current["length"] += 1

    def end_episode(
        self,
        *,
        total_return: float | None = None,
        terminated: bool | None = None,
        truncated: bool | None = None,
    ) -> None:
        """Close the current episode, with its outcome when known. An empty episode is dropped."""
        if self._current is None:
            raise BagError("end_episode without start_episode")
        current, self._current = self._current, None
        if current["length"] == 0:
            return
        if total_return is not None:
            if not math.isfinite(total_return):
                raise BagError(f"episode return {total_return} is not finite")
            current["return"] = float(total_return)
        current["terminated"] = None if terminated is None else bool(terminated)
        current["truncated"] = None if truncated is None else bool(truncated)
        self._episodes.append(current)


# --------------------------------------------------------------------------------------------
# Reading


def _check_readable(path: Path) -> None:
    """Refuse what is not a complete bag, before rosbags sees it, with a useful reason."""
    if not path.exists():
        raise BagError(f"no bag at {path}: the path does not exist")
    # The temporary folder itself, the bag folder in it, or the storage file in that.
    candidates = (path, path.parent, path.parent.parent)
    if any(p.name.endswith(PARTIAL_SUFFIX) and (p / PARTIAL_MARKER).exists() for p in candidates):
        raise BagError(
            f"{path} is a half-written recording (its recorder was interrupted or is still running); "
            "it is never a complete bag: record again"
        )
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
        hint = (
            f"; it holds {storage}: an interrupted recording (for a `ros2 bag record` bag, run "
            "`ros2 bag reindex` or pass the storage file itself)"
            if storage
            else ""
        )
        raise BagError(f"{path} is not a complete rosbag2 bag: metadata.yaml is missing{hint}")
    if path.is_file() and path.suffix not in (".mcap", ".db3"):
        raise BagError(f"{path} is not a bag: expected a bag folder, a .mcap or a .db3 file")


def _fail(path: Path, err: BaseException) -> BagError:
    return BagError(f"cannot read bag {path}: it is truncated or corrupt ({type(err).__name__}: {err})")


def _raw_messages(path: Path, topic: str | None) -> tuple[str, dict[str, str], list[Any], list[int]]:
    """Open the bag, choose the JointState topic, deserialize its messages in bag order; with the
    bag's timestamp (receive time) of each."""
    try:
        reader = Reader(path)
        reader.open()
    except BagError:
        raise
    except Exception as err:  # rosbags, sqlite3, yaml and OS errors all mean: not readable
        raise _fail(path, err) from err
    try:
        custom = dict(reader.storage.metadata.custom or {})
        topics = {c.topic: c.msgtype for c in reader.connections}
        joint_topics = sorted(t for t, kind in topics.items() if kind == JOINT_STATE_TYPE)
        if topic is not None:
            if topics.get(topic) != JOINT_STATE_TYPE:
                found = f"of type {topics[topic]}" if topic in topics else "not in the bag"
                raise BagError(
                    f"topic {topic!r} of {path} is {found}; its {JOINT_STATE_TYPE} topics: {joint_topics}"
                )
            chosen = topic
        elif not joint_topics:
            raise BagError(
                f"{path} has no {JOINT_STATE_TYPE} topic; its topics: "
                + (", ".join(f"{t} ({k})" for t, k in sorted(topics.items())) or "none")
            )
        elif custom.get("c4il.topic") in joint_topics:
            chosen = custom["c4il.topic"]
        elif len(joint_topics) == 1:
            chosen = joint_topics[0]
        else:
            raise BagError(
                f"{path} has several {JOINT_STATE_TYPE} topics {joint_topics}; choose one "
                "(bag_player -p bag_topic:=..., c4il train / experiment --expert-topic ...)"
            )
        connections = [c for c in reader.connections if c.topic == chosen]
        messages = []
        log_times = []
        for i, (_conn, t, data) in enumerate(reader.messages(connections=connections)):
            try:
                messages.append(_TYPESTORE.deserialize_cdr(bytes(data), JOINT_STATE_TYPE))
            except Exception as err:
                raise BagError(f"message {i} on {chosen} of {path} is not a valid JointState: {err}") from err
            log_times.append(int(t))
        return chosen, custom, messages, log_times
    except BagError:
        raise
    except Exception as err:
        raise _fail(path, err) from err
    finally:
        # Closing a corrupt bag may fail too; the first error is the one to see.
        with contextlib.suppress(Exception):
            reader.close()


def _column_orders(
    messages: Sequence[Any], joint_names: Sequence[str] | None, path: Path, topic: str
) -> tuple[tuple[str, ...], list[NDArray[np.int64] | None], list[int], list[str]]:
    """Which columns of each message give the joints, in the demonstration's order.

    Returns (joint names, per kept message the column order (None: as they are), the kept
    messages' indices, notes on what was left out).

    :param joint_names: the joints to take; None: every joint of the first message. Given, a
        message with these joints and others has the others ignored, one without all of them is
        left out (and counted), and messages that carry no names at all (some drivers publish
        JointState with an empty ``name``) are read as these joints in this order.
    """
    if joint_names is not None:
        names = tuple(joint_names)
        if not names or len(set(names)) != len(names):
            raise BagError(f"joint_names must be non-empty and unique; got {list(names)}")
    else:
        names = tuple(messages[0].name)
        if not names:
            raise BagError(
                f"the messages on {topic} of {path} carry no joint names (an empty name field); "
                "say which joints their positions are: joint_names (bag_player -p "
                'joint_names:="[a, b]", c4il train / experiment --expert-joint-names a,b)'
            )
        if len(set(names)) != len(names):
            raise BagError(f"the first message on {topic} of {path} repeats joint names: {list(names)}")
    orders: list[NDArray[np.int64] | None] = []
    kept: list[int] = []
    lacking = 0
    for i, m in enumerate(messages):
        got = tuple(m.name)
        if got == names:
            order = None
        elif not got and joint_names is not None:
            if len(m.position) != len(names):
                raise BagError(
                    f"message {i} on {topic} of {path} has no names and {len(m.position)} positions; "
                    f"joint_names gives {len(names)} joints"
                )
            order = None
        else:
            index = {name: j for j, name in enumerate(got)}
            if joint_names is None and (set(got) != set(names) or len(got) != len(names)):
                raise BagError(
                    f"joint names change inside {topic} of {path}: first {list(names)}, in message {i} "
                    f"{list(got)}; choose the joints to read with joint_names"
                )
            if any(name not in index for name in names):
                lacking += 1
                continue
            order = np.array([index[name] for name in names], dtype=np.int64)
        if len(m.position) != len(got or names):
            raise BagError(
                f"message {i} on {topic} of {path} has {len(m.position)} positions for {len(got)} names"
            )
        orders.append(order)
        kept.append(i)
    notes = [f"{lacking} message(s) without all of {list(names)} left out"] if lacking else []
    if not kept:
        raise BagError(f"no message on {topic} of {path} carries all of the joints {list(names)}")
    return names, orders, kept, notes


def _field(
    messages: Sequence[Any], orders: Sequence[NDArray[np.int64] | None], n: int, attr: str
) -> tuple[NDArray[np.float64] | None, str | None]:
    """Stack one field of the kept messages into (N, n) in joint order; None (and why) when a
    message lacks it or it is not finite (velocity and effort are optional in JointState)."""
    out = np.empty((len(messages), n), dtype=np.float64)
    for i, (m, order) in enumerate(zip(messages, orders, strict=True)):
        values = np.asarray(getattr(m, attr), dtype=np.float64)
        short = values.shape[0] != n if order is None else values.shape[0] <= int(order.max())
        if short:
            empty = all(len(getattr(x, attr)) == 0 for x in messages)
            return None, None if empty else f"{attr} left out: message {i} has {values.shape[0]} values"
        out[i] = values if order is None else values[order]
    bad = ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        return None, f"{attr} left out: not finite in {int(bad.sum())} message(s)"
    return out, None


def _episode_slices(
    custom: Mapping[str, str], tags: Sequence[str], count: int
) -> tuple[EpisodeSource, list[tuple[int, int, dict[str, Any]]]]:
    """Episode boundaries as (first, length, extra) from metadata, else frame-id tags, else one."""
    raw = custom.get("c4il.episodes")
    if raw is not None:
        try:
            entries = json.loads(raw)
            slices = [(int(e["first"]), int(e["length"]), e) for e in entries]
            if slices and slices[0][0] == 0 and all(length > 0 for _f, length, _e in slices):
                contiguous = all(a[0] + a[1] == b[0] for a, b in itertools.pairwise(slices))
                if contiguous and slices[-1][0] + slices[-1][1] == count:
                    return "metadata", slices
        except (ValueError, TypeError, KeyError):
            pass  # unusable metadata: fall back to the tags, which every message carries
    parsed = [parse_episode_tag(t) for t in tags]
    if parsed and all(p is not None for p in parsed):
        numbers = [p[0] for p in parsed if p is not None]
        slices = []
        start = 0
        for i in range(1, count + 1):
            # A new episode wherever the number changes (a replay that loops repeats numbers).
            if i == count or numbers[i] != numbers[start]:
                slices.append((start, i - start, {"index": numbers[start]}))
                start = i
        return "frame_id", slices
    return "single", [(0, count, {"index": 1})]


def read_demonstration(
    path: Path | str, topic: str | None = None, joint_names: Sequence[str] | None = None
) -> Demonstration:
    """Read a demonstration: a bag we wrote, or any rosbag2 bag (sqlite3 or MCAP) with JointState.

    :param path: a bag folder (with metadata.yaml), or a bare ``.mcap`` / ``.db3`` file.
    :param topic: the JointState topic to read. None: the one our metadata names, else the only
        JointState topic; with several and none chosen, a BagError lists them.
    :param joint_names: the joints to read, in this order (others are ignored); needed for
        messages without names. None: those of the first message.
    :raises BagError: missing path, half-written or interrupted recording, truncated or corrupt
        bag, no (or no such) JointState topic, no messages, no usable positions. Messages with
        non-finite positions or without the chosen joints are left out and said in ``notes``.
    """
    path = Path(path)
    _check_readable(path)
    chosen, custom, messages, log_times = _raw_messages(path, topic)
    if not messages:
        raise BagError(f"topic {chosen} of {path} has no messages")
    names, orders, kept, notes = _column_orders(messages, joint_names, path, chosen)
    n = len(names)
    positions = np.empty((len(kept), n), dtype=np.float64)
    for row, (i, order) in enumerate(zip(kept, orders, strict=True)):
        values = np.asarray(messages[i].position, dtype=np.float64)
        positions[row] = values if order is None else values[order]
    finite = np.all(np.isfinite(positions), axis=1)
    if not finite.all():
        notes.append(f"{int((~finite).sum())} message(s) with non-finite positions left out")
        if not finite.any():
            raise BagError(f"no message on {chosen} of {path} has finite positions")
        positions = positions[finite]
        kept = [i for i, ok in zip(kept, finite, strict=True) if ok]
        orders = [o for o, ok in zip(orders, finite, strict=True) if ok]
    chosen_msgs = [messages[i] for i in kept]
    velocities, why_v = _field(chosen_msgs, orders, n, "velocity")
    efforts, why_e = _field(chosen_msgs, orders, n, "effort")
    notes += [why for why in (why_v, why_e) if why]
    stamps = np.array(
        [int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec) for m in chosen_msgs],
        dtype=np.int64,
    )
    received = np.array([log_times[i] for i in kept], dtype=np.int64)
    # Episode boundaries from our metadata count every message; they hold only when none was left out.
    usable_custom = custom if len(kept) == len(messages) else {}
    source, slices = _episode_slices(
        usable_custom, [str(m.header.frame_id) for m in chosen_msgs], len(chosen_msgs)
    )
    episodes: list[Episode] = []
    for first, length, extra in slices:
        part = slice(first, first + length)
        ret = extra.get("return")
        episodes.append(
            Episode(
                index=int(extra.get("index", len(episodes) + 1)),
                positions=positions[part],
                velocities=None if velocities is None else velocities[part],
                efforts=None if efforts is None else efforts[part],
                stamps_ns=stamps[part],
                seed=extra["seed"] if isinstance(extra.get("seed"), int) else None,
                total_return=float(ret) if isinstance(ret, int | float) else None,
                terminated=extra.get("terminated") if isinstance(extra.get("terminated"), bool) else None,
                truncated=extra.get("truncated") if isinstance(extra.get("truncated"), bool) else None,
                log_times_ns=received[part],
            )
        )
    return Demonstration(
        path=path,
        topic=chosen,
        joint_names=names,
        episodes=tuple(episodes),
        info=RecordingInfo.from_custom_data(custom),
        custom_data=custom,
        episode_source=source,
        notes=tuple(notes),
    )
