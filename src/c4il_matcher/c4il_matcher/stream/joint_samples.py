"""Joint-state samples: a robot's joints taken out of them by name, and why a sample is skipped.

:class:`JointSelector` takes a robot's joints by name out of a joint-state sample: any order,
extra joints ignored, a missing joint or a non-finite position of a needed joint makes the sample
skipped (:class:`SampleError` with a ``reason``); velocities and efforts are never read, so NaN
there is harmless. The reasons are the keys of the stream's ``skipped.<reason>`` counters
(:mod:`c4il_matcher.stream.reward_stream`).
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.errors import MatcherError

# Reasons a sample is skipped (the keys of ``skipped.<reason>``).
MISSING_JOINT = "missing_joint"
MISSING_POSITION = "missing_position"
NON_FINITE_POSITION = "non_finite_position"
DUPLICATE_JOINT = "duplicate_joint"
DUPLICATE_STAMP = "duplicate_stamp"
NON_FINITE_REWARD = "non_finite_reward"

# Name lists seen per topic are few (usually one); the cache only guards against a publisher that
# changes its list with every message.
_SELECTOR_CACHE = 64

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class SampleError(MatcherError, ValueError):
    """A joint-state sample cannot be used; ``reason`` is one of the skip reasons above."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class JointSelector:
    """Takes a robot's joints, by name, out of joint-state samples.

    :param joint_names: the robot's joint names in graph order (n,).
    :param topic: the topic the samples come from (named in error messages).
    """

    def __init__(self, joint_names: Sequence[str], topic: str, field: str = "position") -> None:
        self.joint_names = list(joint_names)
        self.topic = topic
        #: The JointState field read (``position`` or ``velocity``): named in reasons and messages.
        self.field = field
        # names -> (index of each joint in the sample, positions needed) or the error they give
        self._cache: dict[tuple[str, ...], tuple[IntArray, int] | SampleError] = {}

    def _index(self, names: tuple[str, ...]) -> tuple[IntArray, int] | SampleError:
        position = {}
        for i, name in enumerate(names):
            if name in position:
                # Two values for one joint: which one is meant cannot be decided.
                return SampleError(
                    DUPLICATE_JOINT, f"joint {name!r} appears twice in JointState on {self.topic}"
                )
            position[name] = i
        missing = [n for n in self.joint_names if n not in position]
        if missing:
            return SampleError(
                MISSING_JOINT,
                f"joint(s) {missing} missing from JointState on {self.topic}; got {list(names)}, "
                f"need {self.joint_names}",
            )
        index = np.array([position[n] for n in self.joint_names], dtype=np.intp)
        return index, int(index.max()) + 1 if index.size else 0

    def select(self, names: Sequence[str], positions: Sequence[float]) -> FloatArray:
        """The positions of the robot's joints, shape (n,), in graph order.

        :param names: the sample's joint names (any order, extra names allowed).
        :param positions: the sample's positions, aligned with ``names``.
        :raises SampleError: a needed joint is missing, has no position or a non-finite one.
        """
        key = tuple(names)
        entry = self._cache.get(key)
        if entry is None:
            if len(self._cache) >= _SELECTOR_CACHE:
                self._cache.clear()
            entry = self._cache[key] = self._index(key)
        if isinstance(entry, SampleError):
            raise entry
        index, needed = entry
        # rclpy gives an array('d'): frombuffer reads it without a copy.
        if isinstance(positions, array) and positions.typecode == "d":
            pos = np.frombuffer(positions, dtype=np.float64)
        else:
            pos = np.asarray(positions, dtype=np.float64).reshape(-1)
        if pos.shape[0] < needed:
            raise SampleError(
                f"missing_{self.field}",
                f"JointState on {self.topic} has {pos.shape[0]} {self.field}(s) for {len(key)} "
                f"name(s); need the {self.field}s of {self.joint_names}",
            )
        q = pos.take(index)
        # One reduction: a NaN or an infinity makes the sum non-finite (the exact check below
        # runs only then, so an overflowing sum of huge finite values is not mistaken for one).
        if not math.isfinite(q.sum()) and not np.isfinite(q).all():
            bad = [n for n, v in zip(self.joint_names, q.tolist(), strict=True) if not math.isfinite(v)]
            raise SampleError(
                f"non_finite_{self.field}",
                f"non-finite {self.field} of joint(s) {bad} in JointState on {self.topic}",
            )
        return q
