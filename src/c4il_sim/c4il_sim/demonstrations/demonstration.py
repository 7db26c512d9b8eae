"""What a demonstration is: the format's names (topic type, default topic, format version, the
marker of a half-written recording), `BagError`, and the records a bag is read into (`Demonstration`,
`Episode`, `RecordingInfo`, the provenance kept in the bag's custom metadata).

The layout of a demonstration bag is described in `c4il_sim.demonstrations.bags`, the public module.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from c4il_sim.errors import SimError

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
DEFAULT_TOPIC = "/expert/joint_states"
FORMAT_VERSION = "c4il-demonstration-1"
PARTIAL_SUFFIX = ".partial"
PARTIAL_MARKER = "RECORDING_IN_PROGRESS"


class BagError(SimError):
    """A bag is missing, incomplete, corrupt or not a demonstration; or a bag cannot be written."""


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
