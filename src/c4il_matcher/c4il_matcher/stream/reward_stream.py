"""The per-sample logic of ``matcher_node``, ROS-free: joint states in, correspondence rewards out.

A :class:`RewardStream` takes the three inputs of the matcher as plain values (a stamp in
nanoseconds, joint names, positions, a frame id, step ids) and returns the rewards that became
complete. The node only converts messages; everything that can go wrong with a sample is decided
here and counted, so it is unit-tested without rclpy.

- :mod:`c4il_matcher.stream.joint_samples` takes a robot's joints out of each joint-state sample
  (a bad sample is skipped, with a reason).
- :mod:`c4il_matcher.stream.alignment` holds the expert samples and picks the one each learner
  state is compared with (``time``, ``nearest``, ``latest``, or a demonstration).
- The motion reward (a preset whose weights go beyond the pose, `MatchParams.uses_motion`) reads
  the learner's positions and velocities and is scored by a
  `c4il_matcher.reward.motion_expert.MotionScorer`, the one ``c4il train`` uses in process: the scorer
  holds the demonstration and follows the learner's steps (``time``, ``window`` or ``nearest``).
  Its ``distance`` is ``-ln r``.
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
from collections import Counter, OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.errors import ParameterError
from c4il_matcher.reward.expert_alignment import ExpertTrajectories
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.reward.motion_expert import MOTION_ALIGNMENTS, MotionScorer
from c4il_matcher.stream.alignment import (
    Alignment,
    DemonstrationAlignment,
    ExpertSample,
    Ids,
    LatestAlignment,
    NearestAlignment,
    Scorer,
    TimeAlignment,
)
from c4il_matcher.stream.joint_samples import (
    DUPLICATE_STAMP,
    NON_FINITE_REWARD,
    JointSelector,
    SampleError,
)
from c4il_sim.conventions import parse_episode_tag

FloatArray = NDArray[np.float64]

ALIGNMENTS = ("time", "nearest", "latest", "window")
ROLES = ("expert", "learner", "learner_step", "reward")


class ModelScorer:
    """:class:`Scorer` over a :class:`~c4il_matcher.reward.model.CorrespondenceModel`.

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

    def distance_rows(self, q_l: FloatArray, q_e: FloatArray) -> FloatArray:
        """``distance`` of each row, in one call (to the last bit the same floats)."""
        return self.model.distance_rows(q_l, q_e)

    def reward_of(self, distance: float) -> float:
        return math.exp(-distance / self.tau)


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


@dataclass(frozen=True)
class StreamConfig:
    """How a :class:`RewardStream` pairs its inputs.

    :param alignment: one of :data:`ALIGNMENTS` (``window``: the motion reward's only).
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
    __slots__ = ("ids", "q", "v")

    def __init__(self) -> None:
        self.q: FloatArray | None = None
        self.v: FloatArray | None = None
        self.ids: Ids | None = None


class MotionAlignment:
    """The motion reward's expert samples: the :class:`MotionScorer`'s demonstration (no topic)."""

    def __init__(self, motion: MotionScorer) -> None:
        self.name = motion.alignment
        self.motion = motion
        self.dropped = 0

    def add(self, sample: ExpertSample) -> int:
        raise ParameterError("the motion reward's expert samples come from its demonstration, not a topic")

    def prune(self, before_ns: int) -> int:
        return 0

    def __len__(self) -> int:
        return sum(len(f) for f in self.motion.expert.features)


@dataclass(frozen=True, slots=True)
class Deferred:
    """A pose reward ready but not scored yet (see `RewardStream.defer_scores`)."""

    stream: RewardStream
    stamp_ns: int
    entry: _Pending
    sample: ExpertSample


class RewardStream:
    """Joins learner states, learner steps and expert samples into rewards.

    :param learner_joints: the learner graph's joint names (n_l,).
    :param expert_joints: the expert graph's joint names (n_e,).
    :param scorer: the correspondence model (replace it with :meth:`set_scorer` after a re-solve).
    :param config: pairing and alignment settings.
    :param demonstration: take the expert samples from this demonstration (in ``expert_joints``
        order) instead of from expert messages (`DemonstrationAlignment`).
    :param motion: score with the motion reward instead (its scorer holds the demonstration): the
        learner's joints are then the scorer's state names (limbs and base), and its JointStates
        must carry velocities.
    """

    def __init__(
        self,
        learner_joints: Sequence[str],
        expert_joints: Sequence[str],
        scorer: Scorer,
        config: StreamConfig | None = None,
        demonstration: ExpertTrajectories | None = None,
        motion: MotionScorer | None = None,
    ) -> None:
        self.config = config = config or StreamConfig()
        config.validate()
        self.scorer = scorer
        self.motion = motion
        if motion is not None:
            learner_joints = motion.state_names
        self.learner = JointSelector(learner_joints, config.learner_topic)
        self.learner_velocity = JointSelector(learner_joints, config.learner_topic, "velocity")
        self.expert = JointSelector(expert_joints, config.expert_topic)
        self.alignment: Alignment | MotionAlignment
        if motion is not None:
            if not config.use_steps:
                raise ParameterError(
                    "the motion reward follows the learner's episodes and steps: it needs the learner's "
                    "step results (learner_step_topic)"
                )
            if config.alignment != motion.alignment or config.alignment not in MOTION_ALIGNMENTS:
                raise ParameterError(
                    f"alignment {config.alignment!r} for the motion reward: use one of "
                    f"{', '.join(MOTION_ALIGNMENTS)} (the scorer's is {motion.alignment!r})"
                )
            self.alignment = MotionAlignment(motion)
        elif config.alignment == "window":
            raise ParameterError(
                "window alignment is the motion reward's (a preset with motion weights, e.g. motion); "
                "the pose reward takes time, nearest or latest"
            )
        elif demonstration is not None:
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
        self._deferred: list[Deferred] | None = None

    # -- inputs ------------------------------------------------------------------------------

    def set_scorer(self, scorer: Scorer) -> None:
        """Use a new correspondence model from the next reward on (after a re-solve)."""
        self.scorer = scorer

    def set_motion(self, motion: MotionScorer) -> None:
        """Use a new motion scorer from the next reward on (a re-solve of a motion-reward stream)."""
        if self.motion is None:
            raise ParameterError("this stream scores the pose reward; a motion scorer needs a new stream")
        self.motion = motion
        self.alignment = MotionAlignment(motion)
        if list(motion.state_names) != self.learner.joint_names:
            topic = self.config.learner_topic
            self.learner = JointSelector(motion.state_names, topic)
            self.learner_velocity = JointSelector(motion.state_names, topic, "velocity")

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
        self,
        stamp_ns: int,
        names: Sequence[str],
        positions: Sequence[float],
        velocities: Sequence[float] = (),
    ) -> list[RewardOut]:
        """A learner JointState; returns the rewards it completes. ``velocities`` are read by the
        motion reward only.

        :raises SampleError: the sample is skipped (already counted).
        """
        counts = self.counts["learner"]
        counts["received"] += 1
        v = None
        try:
            q = self.learner.select(names, positions)
            if self.motion is not None:
                v = self.learner_velocity.select(names, velocities).copy()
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
        entry.v = v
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
        sample: ExpertSample | None
        if isinstance(self.alignment, MotionAlignment):
            assert self.motion is not None
            reward, e, t = self.motion.score(entry.ids[2], entry.ids[1], entry.q, entry.v)
            # r may underflow to 0 for a state far from every candidate: the distance stays finite.
            distance = -math.log(max(reward, 1e-300)) if math.isfinite(reward) else math.nan
            sample = ExpertSample(stamp_ns, entry.q, e, t, 0)
        else:
            sample = self.alignment.match(stamp_ns, entry.q, entry.ids, self.scorer)
            if sample is None:
                return []
            if self._deferred is not None:
                self._claim(stamp_ns)
                self._deferred.append(Deferred(self, stamp_ns, entry, sample))
                return []
            distance = float(self.scorer.distance(entry.q, sample.q))
            reward = float(self.scorer.reward_of(distance)) if math.isfinite(distance) else math.nan
        self._claim(stamp_ns)
        return self._publish(stamp_ns, entry, sample, distance, reward)

    def _claim(self, stamp_ns: int) -> None:
        """``stamp_ns`` is rewarded now: no longer waiting, and a repeat of it is answered."""
        if self._by_stamp:
            self._pending.pop(stamp_ns, None)
            self._done[stamp_ns] = None  # the reward, by _publish, once it is known to be finite
            if len(self._done) > self.config.max_pending:
                self._done.popitem(last=False)

    def _publish(
        self, stamp_ns: int, entry: _Pending, sample: ExpertSample, distance: float, reward: float
    ) -> list[RewardOut]:
        assert entry.ids is not None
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
        if self._by_stamp and stamp_ns in self._done:
            self._done[stamp_ns] = out
        return [out]

    # -- scores of many rows in one call (`c4il_matcher.stream.batch_rewards`) ----------------------

    def defer_scores(self) -> list[Deferred]:
        """From now on a pose reward that is ready is not scored but held: returns the list it
        goes to, for the caller to score all at once (`finish`) and then call `score_now`."""
        self._deferred = []
        return self._deferred

    def score_now(self) -> None:
        """Score each reward as it is ready again (the default)."""
        self._deferred = None

    def finish(self, item: Deferred, distance: float) -> list[RewardOut]:
        """The reward of a held ``item`` whose distance is ``distance`` (what ``scorer.distance``
        gives for it): counted and returned as if it had been scored when it was ready."""
        reward = float(self.scorer.reward_of(distance)) if math.isfinite(distance) else math.nan
        return self._publish(item.stamp_ns, item.entry, item.sample, distance, reward)

    # -- state -------------------------------------------------------------------------------

    @property
    def n_pending(self) -> int:
        """Learner stamps waiting for a piece."""
        return len(self._pending)

    @property
    def n_expert_buffered(self) -> int:
        """Expert samples held by the alignment."""
        return len(self.alignment)
