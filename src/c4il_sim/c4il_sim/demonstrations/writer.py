"""Write a demonstration bag (`DemonstrationWriter`): episode by episode, into ``<out>.partial``,
renamed to ``<out>`` only once complete (the layout is described in `c4il_sim.demonstrations.bags`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Writer

from c4il_sim.conventions import episode_tag
from c4il_sim.demonstrations.demonstration import (
    DEFAULT_TOPIC,
    JOINT_STATE_TYPE,
    PARTIAL_MARKER,
    PARTIAL_SUFFIX,
    BagError,
    RecordingInfo,
)
from c4il_sim.demonstrations.rosbag2_storage import (
    OFFERED_QOS,
    PLUGINS,
    STORAGES,
    TYPESTORE,
    Rosbag2Writer,
    Storage,
)

_JointState = TYPESTORE.types[JOINT_STATE_TYPE]
_Header = TYPESTORE.types["std_msgs/msg/Header"]
_Time = TYPESTORE.types["builtin_interfaces/msg/Time"]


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
        if storage not in PLUGINS:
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
        self._writer = Rosbag2Writer(
            self._tmp / self.out.name, version=9, storage_plugin=PLUGINS[self.storage]
        )
        self._writer.open()
        self._connection = self._writer.add_connection(
            self.topic, JOINT_STATE_TYPE, typestore=TYPESTORE, offered_qos_profiles=[OFFERED_QOS]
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
        data = bytes(TYPESTORE.serialize_cdr(msg, JOINT_STATE_TYPE))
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
