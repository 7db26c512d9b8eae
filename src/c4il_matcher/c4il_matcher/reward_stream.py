"""The per-sample logic of ``matcher_node``, ROS-free: joint states in, correspondence rewards out.

A :class:`RewardStream` takes the three inputs of the matcher as plain values (a stamp in
nanoseconds, joint names, positions, a frame id, step ids) and returns the rewards that became
complete. The node only converts messages; everything that can go wrong with a sample is decided
here and counted, so it is unit-tested without rclpy.

- :class:`JointSelector` takes a robot's joints by name out of a joint-state sample: any order,
  extra joints ignored, a missing joint or a non-finite position of a needed joint makes the sample
  skipped (:class:`SampleError` with a ``reason``); velocities and efforts are never read, so NaN
  there is harmless.
- Expert alignment (METHOD.md section 5), one class each:

  * :class:`TimeAlignment` (``time``): the expert sample whose stamp is identical to the learner
    state's. ``bag_player`` in lock-step stamps expert sample t of an episode with the stamp of the
    learner's step t, so the index mapping (step t -> sample t) lives in the player and the matcher
    pairs by stamp; samples wait in a bounded buffer until their learner state comes.
  * :class:`NearestAlignment` (``nearest``): the expert sample closest to the learner state in
    correspondence distance, among the last ``capacity`` samples received (time-free; one batched
    distance per learner state).
  * :class:`LatestAlignment` (``latest``): the most recent expert sample (a live expert, a robot).

- Pairing: with ``use_steps`` the learner's JointState and its StepResult (identical stamps) are
  joined so that the reward carries the step's ``episode_id`` / ``step_id``; a reward is emitted as
  soon as every piece for its stamp is there. Pieces that wait are bounded: at most
  ``max_pending`` stamps, none older than ``stale_after_ns`` behind the newest learner stamp; what
  falls out is dropped and counted by what it was missing (a piece that comes already stale too).
  A second piece of one role for a stamp that waits is skipped (``duplicate_stamp``): the first is
  kept. A learner piece for a stamp already rewarded is a re-sent step (the learner did not get its
  reward, e.g. from a matcher that was restarted): it is counted ``repeated`` and the piece that
  completes a pair (the step; the state without steps) gets the same reward again
  (``reward.republished``), so a lost reward cannot stall a lock-step learner.

Counters (``counts[role]``, roles ``expert``, ``learner``, ``learner_step``, ``reward``) hold
``received``, ``skipped`` and ``skipped.<reason>``, ``repeated``, ``published``, ``republished`` and
``dropped.<reason>``; expert samples the ``time`` buffer lets go unmatched are ``dropped.unmatched``
(stale) or ``dropped.overflow`` (the buffer was full).
"""

from __future__ import annotations

import math
from array import array
from collections import Counter, OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.errors import MatcherError, ParameterError
from c4il_matcher.expert_alignment import ExpertTrajectories
from c4il_matcher.reward import CorrespondenceModel
from c4il_sim.conventions import parse_episode_tag

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
#: A learner step's (episode_id, step_id, episode_index); zeros for a robot without steps.
Ids = tuple[int, int, int]

ALIGNMENTS = ("time", "nearest", "latest")
ROLES = ("expert", "learner", "learner_step", "reward")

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


class SampleError(MatcherError, ValueError):
    """A joint-state sample cannot be used; ``reason`` is one of the skip reasons above."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class Scorer(Protocol):
    """What the stream needs of a correspondence model (c4il_matcher.reward.CorrespondenceModel).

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


class ModelScorer:
    """:class:`Scorer` over a :class:`~c4il_matcher.reward.CorrespondenceModel`.

    The reward is ``exp(-d / tau)`` of the distance the stream already has, the same expression as
    ``CorrespondenceModel.reward``, so the forward kinematics runs once per reward.
    """

    def __init__(self, model: CorrespondenceModel) -> None:
        self.model = model
        self.tau = float(model.params.tau)

    def distance(self, q_l: FloatArray, q_e: FloatArray) -> float:
        return self.model.distance(q_l, q_e)

    def distances(self, q_l: FloatArray, q_e: FloatArray) -> FloatArray:
        return self.model.distance_batch(q_l, q_e)

    def reward_of(self, distance: float) -> float:
        return math.exp(-distance / self.tau)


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


@dataclass(frozen=True)
class RewardOut:
    """A reward ready to publish (the fields of c4il_msgs/CorrespondenceReward)."""

    stamp_ns: int
    episode_id: int
    step_id: int
    reward: float
    distance: float
    expert_episode: int
    expert_sample: int


class JointSelector:
    """Takes a robot's joints, by name, out of joint-state samples.

    :param joint_names: the robot's joint names in graph order (n,).
    :param topic: the topic the samples come from (named in error messages).
    """

    def __init__(self, joint_names: Sequence[str], topic: str) -> None:
        self.joint_names = list(joint_names)
        self.topic = topic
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
                MISSING_POSITION,
                f"JointState on {self.topic} has {pos.shape[0]} position(s) for {len(key)} name(s); "
                f"need the positions of {self.joint_names}",
            )
        q = pos.take(index)
        # One reduction: a NaN or an infinity makes the sum non-finite (the exact check below
        # runs only then, so an overflowing sum of huge finite values is not mistaken for one).
        if not math.isfinite(q.sum()) and not np.isfinite(q).all():
            bad = [n for n, v in zip(self.joint_names, q.tolist(), strict=True) if not math.isfinite(v)]
            raise SampleError(
                NON_FINITE_POSITION, f"non-finite position of joint(s) {bad} in JointState on {self.topic}"
            )
        return q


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
    `c4il_matcher.expert_alignment`, the alignment ``c4il train`` uses in process.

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


@dataclass(frozen=True)
class StreamConfig:
    """How a :class:`RewardStream` pairs its inputs.

    :param alignment: one of :data:`ALIGNMENTS`.
    :param use_steps: pair each learner JointState with the learner StepResult of the same stamp
        (False for a robot that publishes joint states only: ids 0).
    :param max_pending: learner stamps waiting for a missing piece, at most (also the size of the
        ``time`` expert buffer).
    :param stale_after_ns: a waiting piece stamped this far behind the newest learner stamp is
        dropped.
    :param nearest_capacity: expert samples kept for ``nearest``.
    :param expert_topic: named in error messages.
    :param learner_topic: named in error messages.
    """

    alignment: str = "time"
    use_steps: bool = True
    max_pending: int = 1000
    stale_after_ns: int = 10_000_000_000
    nearest_capacity: int = 10_000
    expert_topic: str = "/expert/joint_states"
    learner_topic: str = "/learner/joint_states"

    def validate(self) -> None:
        """:raises ParameterError: an unknown alignment or a non-positive bound."""
        if self.alignment not in ALIGNMENTS:
            raise ParameterError(f"alignment must be one of {', '.join(ALIGNMENTS)}; got {self.alignment!r}")
        for name in ("max_pending", "stale_after_ns", "nearest_capacity"):
            if getattr(self, name) < 1:
                raise ParameterError(f"{name} must be >= 1, got {getattr(self, name)}")


class _Pending:
    __slots__ = ("ids", "q")

    def __init__(self) -> None:
        self.q: FloatArray | None = None
        self.ids: Ids | None = None


class RewardStream:
    """Joins learner states, learner steps and expert samples into rewards.

    :param learner_joints: the learner graph's joint names (n_l,).
    :param expert_joints: the expert graph's joint names (n_e,).
    :param scorer: the correspondence model (replace it with :meth:`set_scorer` after a re-solve).
    :param config: pairing and alignment settings.
    :param demonstration: take the expert samples from this demonstration (in ``expert_joints``
        order) instead of from expert messages (`DemonstrationAlignment`).
    """

    def __init__(
        self,
        learner_joints: Sequence[str],
        expert_joints: Sequence[str],
        scorer: Scorer,
        config: StreamConfig | None = None,
        demonstration: ExpertTrajectories | None = None,
    ) -> None:
        self.config = config = config or StreamConfig()
        config.validate()
        self.scorer = scorer
        self.learner = JointSelector(learner_joints, config.learner_topic)
        self.expert = JointSelector(expert_joints, config.expert_topic)
        self.alignment: Alignment
        if demonstration is not None:
            if tuple(demonstration.joint_names) != tuple(expert_joints):
                raise ParameterError(
                    f"the demonstration's joints {list(demonstration.joint_names)} are not the expert "
                    f"robot's {list(expert_joints)}"
                )
            if config.alignment == "time" and not config.use_steps:
                raise ParameterError(
                    "time alignment against a demonstration needs the learner's step results "
                    "(learner_step_topic) to know each state's episode and step"
                )
            self.alignment = DemonstrationAlignment(demonstration, config.alignment)
        elif config.alignment == "time":
            self.alignment = TimeAlignment(config.max_pending)
        elif config.alignment == "nearest":
            self.alignment = NearestAlignment(config.nearest_capacity, len(self.expert.joint_names))
        else:
            self.alignment = LatestAlignment()
        self.counts: dict[str, Counter[str]] = {role: Counter() for role in ROLES}
        # Stamps matter only where pieces are joined by stamp; a robot with latest/nearest may
        # send stamp 0 forever and must still get a reward for every sample.
        self._by_stamp = config.use_steps or config.alignment == "time"
        self._pending: OrderedDict[int, _Pending] = OrderedDict()
        # Stamps rewarded lately, with their reward (None: it was not finite), to answer repeats.
        self._done: OrderedDict[int, RewardOut | None] = OrderedDict()
        self._newest_ns = -(2**63)
        self._expert_arrivals = 0
        self._expert_episode: int | None = None
        self._expert_index = -1

    # -- inputs ------------------------------------------------------------------------------

    def set_scorer(self, scorer: Scorer) -> None:
        """Use a new correspondence model from the next reward on (after a re-solve)."""
        self.scorer = scorer

    def _skip(self, role: str, err: SampleError) -> SampleError:
        self.counts[role]["skipped"] += 1
        self.counts[role]["skipped." + err.reason] += 1
        return err

    def on_expert(
        self, stamp_ns: int, names: Sequence[str], positions: Sequence[float], frame_id: str = ""
    ) -> list[RewardOut]:
        """An expert JointState; returns the rewards it completes (in stamp order).

        :raises SampleError: the sample is skipped (already counted).
        """
        self.counts["expert"]["received"] += 1
        try:
            q = self.expert.select(names, positions)
        except SampleError as err:
            raise self._skip("expert", err) from None
        stamp_ns = int(stamp_ns)
        if isinstance(self.alignment, TimeAlignment) and stamp_ns in self.alignment:
            # Keep the first, as for the learner's pieces: the buffer holds one sample per stamp.
            raise self._skip(
                "expert",
                SampleError(
                    DUPLICATE_STAMP, f"a second expert message stamped {stamp_ns} ns while one waits"
                ),
            )
        tag = parse_episode_tag(frame_id)
        episode = tag[0] if tag is not None else 0
        if tag is not None and tag[1] is not None:
            index = tag[1]
        elif episode == self._expert_episode:
            index = self._expert_index + 1
        else:
            index = 0
        self._expert_episode, self._expert_index = episode, index
        sample = ExpertSample(stamp_ns, q.copy(), episode, index, self._expert_arrivals)
        self._expert_arrivals += 1
        self.counts["expert"]["used"] += 1
        n = self.alignment.add(sample)
        if n:
            self.counts["expert"]["dropped"] += n
            self.counts["expert"]["dropped.overflow"] += n
        if not self._pending:
            return []
        if isinstance(self.alignment, TimeAlignment):
            entry = self._pending.get(sample.stamp_ns)
            out = [] if entry is None else self._try_complete(sample.stamp_ns, entry)
        else:
            # Learner states that came before the first expert sample get it now.
            out = []
            for stamp, entry in list(self._pending.items()):
                out.extend(self._try_complete(stamp, entry))
        return out

    def on_learner_state(
        self, stamp_ns: int, names: Sequence[str], positions: Sequence[float]
    ) -> list[RewardOut]:
        """A learner JointState; returns the rewards it completes.

        :raises SampleError: the sample is skipped (already counted).
        """
        counts = self.counts["learner"]
        counts["received"] += 1
        try:
            q = self.learner.select(names, positions)
        except SampleError as err:
            raise self._skip("learner", err) from None
        stamp_ns = int(stamp_ns)
        if not self._by_stamp:
            entry = _Pending()
            entry.q = q
            entry.ids = (0, 0, 0)
            out = self._try_complete(stamp_ns, entry)
            if not out and len(self.alignment) == 0:
                self._drop(entry)
            return out
        again = self._repeat(stamp_ns, "learner", completes=not self.config.use_steps)
        if again is not None:
            return again
        entry = self._entry(stamp_ns, "learner", "q")
        entry.q = q.copy()
        if not self.config.use_steps:
            entry.ids = (0, 0, 0)  # time alignment without steps: the stamp alone pairs it
        return self._settle(stamp_ns, entry)

    def on_learner_step(
        self, stamp_ns: int, episode_id: int, step_id: int, episode_index: int = 0
    ) -> list[RewardOut]:
        """A learner StepResult (its ids and episode index); returns the rewards it completes."""
        self.counts["learner_step"]["received"] += 1
        if not self.config.use_steps:
            return []
        stamp_ns = int(stamp_ns)
        again = self._repeat(stamp_ns, "learner_step", completes=True)
        if again is not None:
            return again
        entry = self._entry(stamp_ns, "learner_step", "ids")
        entry.ids = (int(episode_id), int(step_id), int(episode_index))
        return self._settle(stamp_ns, entry)

    # -- pairing -----------------------------------------------------------------------------

    def _repeat(self, stamp_ns: int, role: str, completes: bool) -> list[RewardOut] | None:
        """None if ``stamp_ns`` was not rewarded yet; else this piece is a repeat (a re-sent step),
        answered with the stamp's reward again when the piece is the one that completes a pair."""
        if stamp_ns not in self._done:
            return None
        self.counts[role]["repeated"] += 1
        reward = self._done[stamp_ns]
        if not completes or reward is None:
            return []
        self.counts["reward"]["republished"] += 1
        return [reward]

    def _entry(self, stamp_ns: int, role: str, piece: str) -> _Pending:
        """The entry that waits at ``stamp_ns``, for the caller to store its ``piece`` (an attribute
        of _Pending) in; one not in ``_pending`` when the stamp is already stale (see _settle).

        :raises SampleError: ``duplicate_stamp``: the stamp waits and already has this piece.
        """
        entry = self._pending.get(stamp_ns)
        # Keep the first piece: it may already be half of a pair.
        if entry is not None and getattr(entry, piece) is not None:
            raise self._skip(
                role, SampleError(DUPLICATE_STAMP, f"a second {role} message stamped {stamp_ns} ns")
            )
        if entry is None:
            entry = _Pending()
            if stamp_ns < self._newest_ns - self.config.stale_after_ns:
                return entry  # not kept: dropped by _settle once it holds its piece
            self._pending[stamp_ns] = entry
            if stamp_ns > self._newest_ns:
                self._newest_ns = stamp_ns
            self._prune()
        return entry

    def _settle(self, stamp_ns: int, entry: _Pending) -> list[RewardOut]:
        if self._pending.get(stamp_ns) is not entry:
            # Came already stale: counted by what it lacks, as if it had waited and been pruned.
            self._drop(entry)
            return []
        return self._try_complete(stamp_ns, entry)

    def _drop(self, entry: _Pending) -> None:
        if entry.q is None:
            what = "no_state"
        elif self.config.use_steps and entry.ids is None:
            what = "no_step"
        else:
            what = "no_expert"
        self.counts["reward"]["dropped"] += 1
        self.counts["reward"]["dropped." + what] += 1

    def _prune(self) -> None:
        pending = self._pending
        while len(pending) > self.config.max_pending:
            _, entry = pending.popitem(last=False)
            self._drop(entry)
        horizon = self._newest_ns - self.config.stale_after_ns
        for stamp in [s for s in pending if s < horizon]:
            self._drop(pending.pop(stamp))
        n = self.alignment.prune(horizon)
        if n:
            self.counts["expert"]["dropped"] += n
            self.counts["expert"]["dropped.unmatched"] += n

    def _try_complete(self, stamp_ns: int, entry: _Pending) -> list[RewardOut]:
        if entry.q is None or entry.ids is None:
            return []
        sample = self.alignment.match(stamp_ns, entry.q, entry.ids, self.scorer)
        if sample is None:
            return []
        if self._by_stamp:
            self._pending.pop(stamp_ns, None)
            self._done[stamp_ns] = None  # the reward, below, once it is known to be finite
            if len(self._done) > self.config.max_pending:
                self._done.popitem(last=False)
        distance = float(self.scorer.distance(entry.q, sample.q))
        reward = float(self.scorer.reward_of(distance)) if math.isfinite(distance) else math.nan
        if not (math.isfinite(distance) and math.isfinite(reward)):
            self._skip(
                "learner",
                SampleError(
                    NON_FINITE_REWARD, f"non-finite distance {distance} for the state stamped {stamp_ns}"
                ),
            )
            return []
        self.counts["reward"]["published"] += 1
        expert_index = sample.arrival if isinstance(self.alignment, LatestAlignment) else sample.index
        out = RewardOut(
            stamp_ns=stamp_ns,
            episode_id=entry.ids[0],
            step_id=entry.ids[1],
            reward=reward,
            distance=distance,
            expert_episode=sample.episode,
            expert_sample=expert_index,
        )
        if self._by_stamp:
            self._done[stamp_ns] = out
        return [out]

    # -- state -------------------------------------------------------------------------------

    @property
    def n_pending(self) -> int:
        """Learner stamps waiting for a piece."""
        return len(self._pending)

    @property
    def n_expert_buffered(self) -> int:
        """Expert samples held by the alignment."""
        return len(self.alignment)
