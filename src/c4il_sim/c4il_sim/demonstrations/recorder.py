"""Collect a live JointState stream and write it as one demonstration bag: the core of
``recorder_node`` (ROS-free: it gets plain values, not messages).

Episode boundaries of a live stream come from, in this order:

1. the c4il_msgs/StepResult of the same steps (``sim_node`` publishes one per JointState, with
   the identical stamp): a sample starts a new episode when its step's ``episode_id`` changes;
2. ``episode_<k>`` frame ids (what ``bag_player`` publishes);
3. nothing: the whole stream is one episode.

The samples are kept in memory and written when recording stops, through
`c4il_sim.demonstrations.writer.DemonstrationWriter` (temporary path, renamed when complete).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from c4il_sim.demonstrations.demonstration import BagError, RecordingInfo
from c4il_sim.demonstrations.rosbag2_storage import Storage
from c4il_sim.demonstrations.writer import DemonstrationWriter

_TAG = re.compile(r"^episode_(\d+)(?:[/:.]sample_\d+)?$")


@dataclass(frozen=True)
class _Sample:
    stamp_ns: int
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64] | None
    efforts: NDArray[np.float64] | None
    tag: int | None


class JointStateBuffer:
    """Joint states of one topic in arrival order, checked, plus the step ids seen beside them.

    The first accepted message fixes the joint names; later ones may list the same joints in
    another order (they are reordered) but no other joints.
    """

    def __init__(self) -> None:
        self.joint_names: tuple[str, ...] | None = None
        self._samples: list[_Sample] = []
        self._episode_of_stamp: dict[int, int] = {}
        self.rejected: Counter[str] = Counter()

    def __len__(self) -> int:
        return len(self._samples)

    def add_joint_state(
        self,
        stamp_ns: int,
        names: Sequence[str],
        positions: Sequence[float],
        velocities: Sequence[float] = (),
        efforts: Sequence[float] = (),
        frame_id: str = "",
    ) -> None:
        """Accept one joint state, or raise BagError saying why it was refused (nothing kept)."""
        names = tuple(names)
        if self.joint_names is None:
            if not names or len(set(names)) != len(names):
                raise BagError(f"joint names must be non-empty and unique; got {list(names)}")
        elif set(names) != set(self.joint_names) or len(names) != len(self.joint_names):
            raise BagError(f"joints {list(names)} differ from the recording's {list(self.joint_names)}")
        reference = self.joint_names or names
        order = [names.index(n) for n in reference]
        rows: list[NDArray[np.float64] | None] = []
        for what, values, optional in (
            ("position", positions, False),
            ("velocity", velocities, True),
            ("effort", efforts, True),
        ):
            row = np.asarray(values, dtype=np.float64).reshape(-1)
            if row.size == 0 and optional:
                rows.append(None)
                continue
            if row.size != len(names):
                raise BagError(f"{row.size} {what} values for {len(names)} joints")
            if not np.isfinite(row).all():
                raise BagError(f"non-finite {what}: {row.tolist()}")
            rows.append(row[order])
        if self._samples and stamp_ns < self._samples[-1].stamp_ns:
            raise BagError(
                f"stamp {stamp_ns} ns is earlier than the previous {self._samples[-1].stamp_ns} ns"
            )
        match = _TAG.match(frame_id)
        pos, vel, eff = rows
        assert pos is not None
        self.joint_names = reference
        self._samples.append(_Sample(int(stamp_ns), pos, vel, eff, int(match.group(1)) if match else None))

    def add_step(self, stamp_ns: int, episode_id: int) -> None:
        """Note the episode of the step stamped ``stamp_ns`` (a StepResult's stamp and episode_id)."""
        self._episode_of_stamp[int(stamp_ns)] = int(episode_id)

    def episode_slices(self) -> tuple[str, list[tuple[int, int]]]:
        """(source, [(first, length), ...]): source is ``step_result``, ``frame_id`` or ``single``."""
        n = len(self._samples)
        keys: list[int | None] = [self._episode_of_stamp.get(s.stamp_ns) for s in self._samples]
        source = "step_result"
        if all(k is None for k in keys):
            keys, source = [s.tag for s in self._samples], "frame_id"
            if any(k is None for k in keys):
                return "single", [(0, n)] if n else []
        # A sample whose key is unknown belongs to the episode of the sample before it.
        filled: list[int | None] = []
        for k in keys:
            filled.append(k if k is not None else (filled[-1] if filled else None))
        slices, start = [], 0
        for i in range(1, n + 1):
            if i == n or filled[i] != filled[start]:
                slices.append((start, i - start))
                start = i
        return source, slices

    def write(
        self, out: Path, topic: str, storage: Storage = "mcap", info: RecordingInfo | None = None
    ) -> Path:
        """Write everything collected as one demonstration bag at ``out``; returns ``out``."""
        if not self._samples or self.joint_names is None:
            raise BagError("nothing was recorded: no valid joint state arrived")
        source, slices = self.episode_slices()
        custom = {"c4il.episode_boundaries_from": source}
        with DemonstrationWriter(
            out, self.joint_names, topic=topic, storage=storage, info=info, custom_data=custom
        ) as w:
            for first, length in slices:
                w.start_episode()
                for s in self._samples[first : first + length]:
                    w.add_sample(s.stamp_ns, s.positions, s.velocities, s.efforts)
                w.end_episode()
        return out
