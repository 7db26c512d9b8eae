"""Which expert sample to replay when: the ROS-free core of ``bag_player``.

Two ways to replay a `Demonstration`:

- lock-step: the learner's step ``t`` of its episode with index ``k`` (c4il_msgs/StepResult's
  ``episode_index``: 0 after a seeded reset, +1 after every other; steps from 0 after a reset)
  gets expert sample ``min(t, len - 1)`` of expert episode ``k mod n_episodes``: `lockstep_sample`,
  the time alignment of both training paths (c4il_matcher.reward.expert_alignment uses it too);
- real time: the samples at their recorded spacing (scaled by a rate), episode after episode,
  looping: `RealtimeSchedule`. The spacing is that of the times the recorder received the samples
  (the bag's own timestamps, as `ros2 bag play` paces), or of their header stamps.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from c4il_sim.demonstrations.demonstration import BagError, Demonstration

# Spacing used between episodes (and for one-sample episodes) when the bag gives none to measure.
_FALLBACK_DT_NS = 20_000_000

#: What real-time playback paces by: the bag's receive times, or the messages' header stamps.
Pace = Literal["recorded", "header"]
PACES: tuple[Pace, ...] = ("recorded", "header")


def lockstep_sample(lengths: Sequence[int], episode_index: int, step_id: int) -> tuple[int, int]:
    """(expert episode position, sample index) for the learner's ``step_id`` of ``episode_index``.

    :param lengths: number of samples of each expert episode (all >= 1).
    :param episode_index: the learner's episode index (0-based, cycles through the expert's).
    :param step_id: the learner's step in its episode (0 after a reset). Past the end of the expert
        episode the last expert sample is held.
    """
    if not lengths or min(lengths) < 1:
        raise BagError(f"a demonstration needs non-empty episodes; got lengths {list(lengths)}")
    if step_id < 0:
        raise BagError(f"step_id must be non-negative, got {step_id}")
    if episode_index < 0:
        raise BagError(f"episode_index must be non-negative, got {episode_index}")
    position = int(episode_index) % len(lengths)
    return position, min(int(step_id), lengths[position] - 1)


def sample_times_ns(demo: Demonstration, pace: Pace = "recorded") -> list[NDArray[np.int64]]:
    """Per episode, the time of each sample that playback paces by (see `Pace`).

    Where the chosen times are unknown or do not advance (all-zero header stamps, as many drivers
    publish), the other ones are used.
    """
    if pace not in PACES:
        raise BagError(f"pace must be one of {list(PACES)}, got {pace!r}")

    def advancing(times: NDArray[np.int64] | None) -> bool:
        return times is not None and (len(times) < 2 or bool(np.any(times != times[0])))

    out = []
    for e in demo.episodes:
        first, second = (e.log_times_ns, e.stamps_ns) if pace == "recorded" else (e.stamps_ns, e.log_times_ns)
        times = first if advancing(first) else second if advancing(second) else e.stamps_ns
        out.append(np.asarray(times, dtype=np.int64))
    return out


def typical_dt_ns(times: Sequence[NDArray[np.int64]]) -> int:
    """The median spacing of consecutive samples inside episodes, in ns (fallback 20 ms)."""
    diffs = [np.diff(t) for t in times if len(t) > 1]
    joined = np.concatenate(diffs) if diffs else np.zeros(0, dtype=np.int64)
    joined = joined[joined > 0]
    return int(np.median(joined)) if joined.size else _FALLBACK_DT_NS


class RealtimeSchedule:
    """Samples of a demonstration at their recorded times, scaled by ``rate``, optionally looping.

    Inside an episode the samples keep their recorded spacing (differences of their receive
    times or header stamps, so gaps and jitter are kept; time going backwards counts as none);
    consecutive episodes are one typical step apart. Call `due` with the time since playback
    began; it returns every sample whose time has come since the last call.

    :param demo: the demonstration.
    :param rate: playback speed (1.0: as recorded; 2.0: twice as fast); > 0.
    :param loop: start again at the first episode after the last one.
    :param pace: the times to keep the spacing of (`Pace`).
    :param max_burst: at most this many samples per `due` call, so that a stalled caller catches up
        gradually instead of flooding the topic.
    """

    def __init__(
        self,
        demo: Demonstration,
        rate: float = 1.0,
        loop: bool = True,
        max_burst: int = 100,
        pace: Pace = "recorded",
    ) -> None:
        if not (rate > 0.0 and np.isfinite(rate)):
            raise BagError(f"playback rate must be a positive number, got {rate}")
        self.rate = float(rate)
        self.loop = loop
        self.max_burst = max_burst
        times = sample_times_ns(demo, pace)
        self.dt_ns = typical_dt_ns(times)
        # Offsets from each episode's first sample, never decreasing (a stamp that jumps back is
        # played at once, not held until the clock comes round again).
        self._offsets = [np.maximum.accumulate(t - t[0]) for t in times]
        self._starts: list[int] = []
        t = 0
        for offsets in self._offsets:
            self._starts.append(t)
            t += int(max(offsets[-1], 0)) + self.dt_ns
        self._cycle_ns = t
        self._cycle = 0
        self._episode = 0
        self._index = 0
        self.finished = False

    @property
    def period_s(self) -> float:
        """A sensible timer period for calling `due`: one typical step at this rate, 1-100 ms."""
        return float(np.clip(self.dt_ns / self.rate / 1e9, 0.001, 0.1))

    def _next_time_ns(self) -> int:
        offsets = self._offsets[self._episode]
        return self._cycle * self._cycle_ns + self._starts[self._episode] + int(offsets[self._index])

    def due(self, elapsed_ns: int) -> list[tuple[int, int]]:
        """(episode position, sample index) of each sample due by ``elapsed_ns`` of wall time."""
        bag_time = elapsed_ns * self.rate
        out: list[tuple[int, int]] = []
        while not self.finished and len(out) < self.max_burst and self._next_time_ns() <= bag_time:
            out.append((self._episode, self._index))
            self._index += 1
            if self._index >= len(self._offsets[self._episode]):
                self._index = 0
                self._episode += 1
                if self._episode >= len(self._offsets):
                    self._episode = 0
                    self._cycle += 1
                    self.finished = not self.loop
        return out
