"""An expert demonstration as motion features on the learner's clock, and which of them a learner
step is scored against: the one implementation both training paths use for the motion reward.

ROS-free. The motion reward (`c4il_matcher.reward.motion`) compares features of two states. Two bodies of
different size move alike when their times scale by sqrt(reach) (Froude), and two simulators step
at their own rates (HalfCheetah 20 Hz, Walker2d 125 Hz). So the expert's features are resampled,
once, onto the learner's clock: learner step t of an episode is expert time
``t * learner_dt * time_scale`` (`MotionModel.time_scale`), features linearly interpolated between
the two recorded samples around it. Sample index k below counts learner steps.

Alignments of a learner step t in its episode k (expert episode k mod E, as ``time`` does for the
pose reward):

- ``time``: resampled sample t (the last held once the expert episode ends): the learner must keep
  the expert's stride phase at every step.
- ``window``: the best-scoring resampled sample within ``window`` expert seconds of t. The learner
  must follow the expert's progress through its episode (start from rest, then run) but may be up
  to the window out of phase: with a window of half a stride it need not match the stride phase.
  The window moves with t, so standing still is not matched with the expert's rest samples after
  the start.
- ``nearest``: the best-scoring sample of the whole demonstration (one candidate per recorded
  sample). Needs no phase at all, but a learner standing still then matches the samples of the
  expert standing at its episode's start.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.reward.motion import MotionDataError, MotionModel, state_columns

FloatArray = NDArray[np.float64]

#: Alignments of the motion reward (module doc).
MOTION_ALIGNMENTS: Final = ("time", "window", "nearest")
#: Default half-width of the ``window`` alignment, in expert seconds: about half a stride of the
#: shipped HalfCheetah expert (its stride takes about 0.35 s).
DEFAULT_WINDOW_SECONDS: Final = 0.2


def demonstration_dt(demo: Any) -> float:
    """The expert's time step in seconds: the bag's recorded ``dt``, else the median spacing of
    its header stamps.

    :raises MotionDataError: neither is known (stamps that do not advance).
    """
    info = getattr(demo, "info", None)
    dt = getattr(info, "dt", None)
    if dt is not None and math.isfinite(dt) and dt > 0:
        return float(dt)
    gaps = np.concatenate([np.diff(np.asarray(e.stamps_ns, dtype=np.int64)) for e in demo.episodes])
    gaps = gaps[gaps > 0]
    if not len(gaps):
        raise MotionDataError(
            f"the demonstration {getattr(demo, 'path', '')} records no time step (no dt in its metadata, "
            "and its stamps do not advance): the motion reward needs the expert's timing"
        )
    return float(np.median(gaps)) * 1e-9


def resample_times(n_samples: int, ratio: float) -> FloatArray:
    """Fractional sample positions 0, ratio, 2 ratio, ... within an episode of ``n_samples``."""
    count = math.floor((n_samples - 1) / ratio + 1e-9) + 1
    return np.arange(count, dtype=np.float64) * ratio


def interpolate_rows(rows: FloatArray, at: FloatArray) -> FloatArray:
    """Rows (T, F) linearly interpolated at fractional positions ``at`` (K,) in [0, T - 1]."""
    lo = np.minimum(np.floor(at).astype(np.intp), len(rows) - 1)
    hi = np.minimum(lo + 1, len(rows) - 1)
    w = (at - lo)[:, None]
    return (1.0 - w) * rows[lo] + w * rows[hi]


@dataclass(frozen=True)
class ExpertMotion:
    """The expert's motion features per episode, resampled onto the learner's clock.

    :param features: one (K_i, F) array per episode (`MotionModel.expert_features` rows).
    :param numbers: each episode's number in its bag (1-based), reported as the expert episode used.
    :param ratio: recorded expert samples per learner step.
    :param expert_dt: the expert's time step (seconds).
    :param learner_dt: the learner's time step (seconds).
    """

    features: tuple[FloatArray, ...]
    numbers: tuple[int, ...]
    ratio: float
    expert_dt: float
    learner_dt: float
    _stacked: tuple[FloatArray, NDArray[np.intp]] | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_demonstration(cls, demo: Any, model: MotionModel, learner_dt: float) -> ExpertMotion:
        """Features of a `c4il_sim.demonstrations.bags.Demonstration` for ``model``'s expert.

        :raises MotionDataError: the demonstration lacks a joint the terms need (the base's, a
            limb's) or the velocities, or records no timing.
        """
        where = f"the expert demonstration {getattr(demo, 'path', '')}"
        terms = [t for t, w in model.params.term_weights.items() if w > 0]
        cols = state_columns(demo.joint_names, model.expert.state_names, where, terms)
        if not (math.isfinite(learner_dt) and learner_dt > 0):
            raise MotionDataError(
                f"the learner's time step must be a positive number of seconds, got {learner_dt}"
            )
        expert_dt = demonstration_dt(demo)
        ratio = learner_dt * model.time_scale() / expert_dt
        features, numbers = [], []
        for episode in demo.episodes:
            q = np.asarray(episode.positions, dtype=np.float64)[:, cols]
            v = None
            if model.needs_velocities:
                if episode.velocities is None:
                    raise MotionDataError(
                        f"{where} carries no joint velocities (episode {episode.index}); the motion "
                        f"terms {[t for t in terms if t in ('base_velocity', 'node_velocity')]} need "
                        "them. Record it again with c4il record, or set those terms' weights to 0"
                    )
                v = np.asarray(episode.velocities, dtype=np.float64)[:, cols]
            rows = model.expert_features(q, v)
            features.append(np.ascontiguousarray(interpolate_rows(rows, resample_times(len(rows), ratio))))
            numbers.append(int(episode.index))
        return cls(tuple(features), tuple(numbers), float(ratio), float(expert_dt), float(learner_dt))

    @property
    def lengths(self) -> tuple[int, ...]:
        return tuple(len(f) for f in self.features)

    def window_steps(self, seconds: float) -> int:
        """Expert seconds in resampled samples (learner steps): the window's half-width, the start."""
        return max(0, round(seconds / (self.ratio * self.expert_dt)))

    def candidates(
        self, alignment: str, episode_index: int, step: int, window: int
    ) -> tuple[FloatArray, NDArray[np.intp]]:
        """The expert feature rows a learner step may be scored against, and their (episode
        position, sample) indices, (N, F) and (N, 2)."""
        if alignment not in MOTION_ALIGNMENTS:
            raise MotionDataError(f"alignment {alignment!r} is not one of {list(MOTION_ALIGNMENTS)}")
        if alignment == "nearest":
            if self._stacked is None:
                # Candidates one recorded sample apart: a finer clock adds rows, not motion.
                stride = max(1, round(1.0 / self.ratio))
                ks = [np.arange(0, len(f), stride) for f in self.features]
                index = np.concatenate(
                    [np.stack([np.full(len(k), i), k], axis=1) for i, k in enumerate(ks)]
                ).astype(np.intp)
                rows = np.concatenate([f[k] for f, k in zip(self.features, ks, strict=True)])
                object.__setattr__(self, "_stacked", (rows, index))
            assert self._stacked is not None
            return self._stacked
        e = int(episode_index) % len(self.features)
        last = len(self.features[e]) - 1
        t = min(max(int(step), 0), last)
        lo, hi = (t, t) if alignment == "time" else (max(0, t - window), min(last, t + window))
        steps = np.arange(lo, hi + 1, dtype=np.intp)
        return self.features[e][steps], np.stack([np.full(len(steps), e), steps], axis=1)


@dataclass
class MotionScorer:
    """The motion reward of one learner step: the alignment's best candidate, scored by the model.

    Stateless between calls: the result depends only on (episode index, step, state), so the node
    graph's matcher and the in-process wrapper give the same reward for the same steps.
    """

    model: MotionModel
    expert: ExpertMotion
    alignment: str = "window"
    window_seconds: float = DEFAULT_WINDOW_SECONDS
    start_seconds: float = 0.0
    """Where in each expert episode (expert seconds) the learner's first step is aligned: a
    demonstration that starts from rest and speeds up asks a learner's short early episodes to
    stand still; aligned past the start-up, every step asks for the steady gait."""

    def __post_init__(self) -> None:
        if self.alignment not in MOTION_ALIGNMENTS:
            raise MotionDataError(f"alignment {self.alignment!r} is not one of {list(MOTION_ALIGNMENTS)}")
        if not (math.isfinite(self.window_seconds) and self.window_seconds >= 0):
            raise MotionDataError(f"the alignment window must be >= 0 seconds, got {self.window_seconds}")
        if not (math.isfinite(self.start_seconds) and self.start_seconds >= 0):
            raise MotionDataError(f"expert_start must be >= 0 expert seconds, got {self.start_seconds}")
        if self.start_seconds > 0 and self.alignment == "nearest":
            raise MotionDataError(
                "expert_start sets where the time and window alignments start in each expert episode; "
                "the nearest alignment searches every sample. Set expert_start to 0 or pick another alignment"
            )
        self.window = self.expert.window_steps(self.window_seconds)
        self.start = self.expert.window_steps(self.start_seconds)
        shortest = min(self.expert.lengths)
        if self.start >= shortest:
            seconds = (shortest - 1) * self.expert.ratio * self.expert.expert_dt
            raise MotionDataError(
                f"expert_start {self.start_seconds} s is past the end of the shortest expert episode "
                f"({seconds:.2f} expert seconds); expected a start inside every episode"
            )

    @property
    def state_names(self) -> tuple[str, ...]:
        """The learner joint-state names a step needs, in order (limbs, then the base's)."""
        return self.model.learner.state_names

    def _best(
        self, episode_index: int, step: int, q: FloatArray, v: FloatArray | None
    ) -> tuple[FloatArray, FloatArray, NDArray[np.intp], float, int]:
        """Learner features, the candidate expert rows and their indices, and the best r and row."""
        fl = self.model.learner_features(q, v)
        rows, index = self.expert.candidates(self.alignment, episode_index, step + self.start, self.window)
        r = self.model.rewards(fl, rows)
        best = int(np.argmax(r))
        return fl, rows, index, float(r[best]), best

    def score(
        self, episode_index: int, step: int, q: FloatArray, v: FloatArray | None
    ) -> tuple[float, int, int]:
        """(r, expert episode position (0-based), resampled sample) of learner state (q, v) at
        ``step`` of its episode ``episode_index``."""
        _, _, index, r, best = self._best(episode_index, step, q, v)
        return r, int(index[best, 0]), int(index[best, 1])

    def term_scores(self, episode_index: int, step: int, q: FloatArray, v: FloatArray | None) -> FloatArray:
        """exp(-e_k / tau_k) of each term (:data:`~c4il_matcher.reward.motion.MOTION_TERMS` order) against
        the expert sample :meth:`score` picks: which terms hold r down (``c4il score-reward``)."""
        fl, rows, _, _, best = self._best(episode_index, step, q, v)
        return self.model.term_rewards(fl, rows[best : best + 1])[0]


def learner_state_columns(names: Sequence[str], scorer: MotionScorer, where: str) -> NDArray[np.intp]:
    """Columns of the scorer's learner state in a joint-state name list; a clear error if absent."""
    terms = [t for t, w in scorer.model.params.term_weights.items() if w > 0]
    return state_columns(names, scorer.state_names, where, terms)


__all__ = [
    "DEFAULT_WINDOW_SECONDS",
    "MOTION_ALIGNMENTS",
    "ExpertMotion",
    "MotionScorer",
    "demonstration_dt",
    "learner_state_columns",
]
