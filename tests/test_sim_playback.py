"""The bag player's ROS-free core (c4il_sim.demonstrations.playback): lock-step sample choice, real-time
schedule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from c4il_sim.demonstrations.bags import BagError, Demonstration, Episode
from c4il_sim.demonstrations.playback import RealtimeSchedule, lockstep_sample, sample_times_ns, typical_dt_ns


def _demo(stamps: list[list[int]], received: list[list[int]] | None = None) -> Demonstration:
    episodes = tuple(
        Episode(
            index=i + 1,
            positions=np.zeros((len(s), 1)),
            velocities=None,
            efforts=None,
            stamps_ns=np.asarray(s, dtype=np.int64),
            log_times_ns=None if received is None else np.asarray(received[i], dtype=np.int64),
        )
        for i, s in enumerate(stamps)
    )
    return Demonstration(path=Path("x"), topic="/js", joint_names=("j",), episodes=episodes)


def test_lockstep_sample() -> None:
    lengths = [3, 5]
    assert lockstep_sample(lengths, 0, 0) == (0, 0)
    assert lockstep_sample(lengths, 0, 2) == (0, 2)
    assert lockstep_sample(lengths, 0, 99) == (0, 2)  # past the end: hold the last sample
    assert lockstep_sample(lengths, 1, 4) == (1, 4)
    assert lockstep_sample(lengths, 2, 1) == (0, 1)  # episodes cycle
    assert lockstep_sample(lengths, 2**64 - 1, 7) == (1, 4)
    with pytest.raises(BagError):
        lockstep_sample([], 0, 0)
    with pytest.raises(BagError):
        lockstep_sample(lengths, 0, -1)
    with pytest.raises(BagError):
        lockstep_sample(lengths, -1, 0)


def test_realtime_schedule_keeps_recorded_spacing_and_loops() -> None:
    ms = 1_000_000
    # Episode 1: samples at 0, 10, 30 ms (a jitter kept as recorded); episode 2: 0, 10 ms.
    demo = _demo([[100 * ms, 110 * ms, 130 * ms], [500 * ms, 510 * ms]])
    assert typical_dt_ns(sample_times_ns(demo)) == 10 * ms
    s = RealtimeSchedule(demo, rate=1.0, loop=True)
    assert s.due(0) == [(0, 0)]
    assert s.due(9 * ms) == []
    assert s.due(10 * ms) == [(0, 1)]
    assert s.due(29 * ms) == []
    assert s.due(30 * ms) == [(0, 2)]
    # Next episode one typical step (10 ms) after the last sample: at 40 and 50 ms.
    assert s.due(45 * ms) == [(1, 0)]
    assert s.due(50 * ms) == [(1, 1)]
    # Cycle is 60 ms long: the loop starts again at 60 ms.
    assert s.due(59 * ms) == []
    assert s.due(75 * ms) == [(0, 0), (0, 1)]
    assert not s.finished


def test_realtime_schedule_rate_and_end() -> None:
    ms = 1_000_000
    demo = _demo([[0, 10 * ms, 20 * ms]])
    s = RealtimeSchedule(demo, rate=2.0, loop=False)
    assert s.due(5 * ms) == [(0, 0), (0, 1)]  # twice as fast: 10 ms of bag time in 5 ms
    assert s.due(10 * ms) == [(0, 2)]
    assert s.finished
    assert s.due(10_000 * ms) == []
    with pytest.raises(BagError, match="positive"):
        RealtimeSchedule(demo, rate=0.0)


def test_realtime_schedule_bursts_are_bounded() -> None:
    demo = _demo([list(range(0, 1000 * 1_000_000, 1_000_000))])
    s = RealtimeSchedule(demo, rate=1.0, loop=False, max_burst=100)
    assert len(s.due(10**12)) == 100
    assert s.due(10**12)[0] == (0, 100)


def test_realtime_paces_by_receive_times_unless_told_header_stamps() -> None:
    """Real bags often carry all-zero header stamps: `ros2 bag play` paces by receive times."""
    ms = 1_000_000
    demo = _demo([[0, 0, 0]], received=[[5_000 * ms, 6_000 * ms, 8_000 * ms]])
    s = RealtimeSchedule(demo, rate=1.0, loop=False)
    assert s.due(0) == [(0, 0)]
    assert s.due(999 * ms) == []
    assert s.due(1_000 * ms) == [(0, 1)]
    assert s.due(2_999 * ms) == []
    assert s.due(3_000 * ms) == [(0, 2)] and s.finished
    # By header stamps that do not advance, the receive times are used anyway (never a burst).
    header = RealtimeSchedule(demo, rate=1.0, loop=False, pace="header")
    assert header.due(0) == [(0, 0)] and header.due(999 * ms) == []
    # Header stamps that advance are kept as they are; one going backwards plays at once.
    stamped = _demo([[0, 20 * ms, 10 * ms, 30 * ms]], received=[[0, 1, 2, 3]])
    h = RealtimeSchedule(stamped, rate=1.0, loop=False, pace="header")
    assert h.due(19 * ms) == [(0, 0)]
    assert h.due(20 * ms) == [(0, 1), (0, 2)]
    assert h.due(30 * ms) == [(0, 3)]
    with pytest.raises(BagError, match="pace must be one of"):
        RealtimeSchedule(demo, pace="wall")  # type: ignore[arg-type]
