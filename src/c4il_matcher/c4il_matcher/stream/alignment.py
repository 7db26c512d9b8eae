"""The reward stream's alignments: which of the expert samples received so far each learner state is
compared with (METHOD.md section 5).

One class per alignment; each holds the expert samples it may still use:

- :class:`TimeAlignment` (``time``): the expert sample whose stamp is identical to the learner
  state's. ``bag_player`` in lock-step stamps expert sample t of an episode with the stamp of the
  learner's step t, so the index mapping (step t -> sample t) lives in the player and the matcher
  pairs by stamp; samples wait in a bounded buffer until their learner state comes.
- :class:`NearestAlignment` (``nearest``): the expert sample closest to the learner state in
  correspondence distance, among the last ``capacity`` samples received (time-free; one batched
  distance per learner state).
- :class:`LatestAlignment` (``latest``): the most recent expert sample (a live expert, a robot).

:class:`DemonstrationAlignment` takes the samples from a whole demonstration the matcher holds
instead (`c4il_matcher.reward.expert_alignment`).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.errors import MatcherError, ParameterError
from c4il_matcher.reward.expert_alignment import ExpertTrajectories

FloatArray = NDArray[np.float64]
#: A learner step's (episode_id, step_id, episode_index); zeros for a robot without steps.
Ids = tuple[int, int, int]


class Scorer(Protocol):
    """What the stream needs of a correspondence model (c4il_matcher.reward.model.CorrespondenceModel).

    Configurations are in each graph's joint order: ``q_l`` (n_l,), ``q_e`` (n_e,), ``Q_e`` (N, n_e).
    """

    def distance(self, q_l: FloatArray, q_e: FloatArray) -> float:
        """d_C between one learner and one expert configuration."""
        ...

    def distances(self, q_l: FloatArray, q_e: FloatArray) -> FloatArray:
        """d_C of one learner configuration against N expert ones, shape (N,)."""
        ...

    def reward_of(self, distance: float) -> float:
        """r = exp(-d_C / tau)."""
        ...


@dataclass(frozen=True)
class ExpertSample:
    """One expert joint-state sample, in the expert graph's joint order.

    :param stamp_ns: header stamp in nanoseconds.
    :param q: positions, shape (n_e,).
    :param episode: expert episode (from a ``episode_<k>`` frame id; 0 when not tagged).
    :param index: sample index inside that episode (from the tag when it says, else counted).
    :param arrival: 0-based count of expert samples received before this one.
    """

    stamp_ns: int
    q: FloatArray
    episode: int
    index: int
    arrival: int


class TimeAlignment:
    """The expert sample with the learner state's stamp; samples wait (bounded) for their learner.

    :param capacity: at most this many unmatched expert samples are kept (oldest dropped first).
    """

    name = "time"

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._by_stamp: OrderedDict[int, ExpertSample] = OrderedDict()
        self.dropped = 0

    def add(self, sample: ExpertSample) -> int:
        """Buffer ``sample``; returns how many samples the full buffer let go (oldest first)."""
        self._by_stamp[sample.stamp_ns] = sample
        n = 0
        while len(self._by_stamp) > self.capacity:
            self._by_stamp.popitem(last=False)
            n += 1
        self.dropped += n
        return n

    def __contains__(self, stamp_ns: int) -> bool:
        return stamp_ns in self._by_stamp

    def match(self, stamp_ns: int, q_l: FloatArray, ids: Ids, scorer: Scorer) -> ExpertSample | None:
        return self._by_stamp.pop(stamp_ns, None)

    def prune(self, before_ns: int) -> int:
        """Drop samples stamped before ``before_ns``; returns how many."""
        n = 0
        while self._by_stamp:
            stamp = next(iter(self._by_stamp))
            if stamp >= before_ns:
                break
            del self._by_stamp[stamp]
            n += 1
        self.dropped += n
        return n

    def __len__(self) -> int:
        return len(self._by_stamp)


class NearestAlignment:
    """The closest expert sample (correspondence distance) among the last ``capacity`` received.

    :param capacity: size of the ring buffer of expert samples.
    :param n_joints: the expert's number of joints (columns of the buffer).
    """

    name = "nearest"

    def __init__(self, capacity: int, n_joints: int) -> None:
        self.capacity = capacity
        self._q = np.zeros((capacity, n_joints))
        self._samples: list[ExpertSample | None] = [None] * capacity
        self._next = 0
        self._size = 0
        self.dropped = 0

    def add(self, sample: ExpertSample) -> int:
        # An overwritten sample was a candidate, not a piece waiting for its learner: no drop.
        self._q[self._next] = sample.q
        self._samples[self._next] = sample
        self._next = (self._next + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        return 0

    def match(self, stamp_ns: int, q_l: FloatArray, ids: Ids, scorer: Scorer) -> ExpertSample | None:
        if self._size == 0:
            return None
        # The buffer's first _size rows are filled (ring order does not matter for a minimum).
        d = scorer.distances(q_l, self._q[: self._size])
        best = int(np.argmin(d))
        return self._samples[best]

    def prune(self, before_ns: int) -> int:
        return 0

    def __len__(self) -> int:
        return self._size


class LatestAlignment:
    """The most recent expert sample."""

    name = "latest"

    def __init__(self) -> None:
        self._last: ExpertSample | None = None
        self.dropped = 0

    def add(self, sample: ExpertSample) -> int:
        self._last = sample
        return 0

    def match(self, stamp_ns: int, q_l: FloatArray, ids: Ids, scorer: Scorer) -> ExpertSample | None:
        return self._last

    def prune(self, before_ns: int) -> int:
        return 0

    def __len__(self) -> int:
        return 0 if self._last is None else 1


class DemonstrationAlignment:
    """Expert samples taken from a whole demonstration the matcher holds (no expert topic):
    `c4il_matcher.reward.expert_alignment`, the alignment ``c4il train`` uses in process.

    ``time`` needs the learner's step ids (the sample follows the StepResult's ``episode_index``
    and ``step_id``); ``nearest`` searches the demonstration's distinct states.

    :param expert: the demonstration, in the expert graph's joint order.
    :param alignment: ``time`` or ``nearest``.
    """

    def __init__(self, expert: ExpertTrajectories, alignment: str) -> None:
        if alignment not in ("time", "nearest"):
            raise ParameterError(
                f"alignment {alignment!r} cannot take samples from a demonstration; use time or nearest"
            )
        self.name = alignment
        self.expert = expert
        self.dropped = 0

    def add(self, sample: ExpertSample) -> int:
        raise MatcherError("expert samples come from the demonstration, not from a topic")

    def match(self, stamp_ns: int, q_l: FloatArray, ids: Ids, scorer: Scorer) -> ExpertSample | None:
        if self.name == "time":
            e, t = self.expert.time_index(ids[2], ids[1])
        else:
            e, t = self.expert.nearest_index(q_l, scorer.distances)
        return ExpertSample(stamp_ns, self.expert.sample(e, t), self.expert.numbers[e], t, 0)

    def prune(self, before_ns: int) -> int:
        return 0

    def __len__(self) -> int:
        return self.expert.n_samples


Alignment = TimeAlignment | NearestAlignment | LatestAlignment | DemonstrationAlignment
