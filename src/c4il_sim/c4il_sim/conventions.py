"""Conventions every C4IL node and both training paths share, in one place. ROS-free.

- Episode tags: a JointState's ``header.frame_id`` is ``episode_<k>`` (a simulator's or a
  recorder's episode, 1-based) or ``episode_<k>/sample_<i>`` (what bag_player replays: the expert
  episode and the sample's index in it). A plain ``ros2 bag record`` of such a topic keeps the
  episode boundaries.
- Episode index: the learner's episode count that expert alignment cycles by
  (`next_episode_index`): 0 at a reset with a seed, one more at every reset without.
- Stamps: ``builtin_interfaces/Time`` <-> integer nanoseconds (exact; never through a float).
"""

from __future__ import annotations

import re
from typing import Any, Final

# Others write the sample part with ':' or '.' too.
_EPISODE_TAG: Final = re.compile(r"^episode_(\d+)(?:[/:.]sample_(\d+))?$")

NS_PER_S: Final = 1_000_000_000


def episode_tag(episode: int, sample: int | None = None) -> str:
    """The ``header.frame_id`` of a sample of ``episode`` (and its ``sample`` index, when given)."""
    return f"episode_{episode}" if sample is None else f"episode_{episode}/sample_{sample}"


def parse_episode_tag(frame_id: str) -> tuple[int, int | None] | None:
    """(episode, sample index or None) of an episode tag; None for any other frame id."""
    m = _EPISODE_TAG.match(frame_id)
    if m is None:
        return None
    return int(m.group(1)), (int(m.group(2)) if m.group(2) is not None else None)


def stamp_ns(stamp: Any) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time`` (any object with ``sec`` and ``nanosec``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_of(ns: int) -> Any:
    """The ``builtin_interfaces/Time`` of ``ns`` nanoseconds."""
    from builtin_interfaces.msg import Time

    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def next_episode_index(previous: int, seeded: bool) -> int:
    """The episode index of a new episode: 0 after a seeded reset, else one more than before."""
    return 0 if seeded else previous + 1
