"""Which expert sample a learner state is compared with: the one implementation both paths use.

ROS-free. `c4il train` (in process, `c4il_learner.training.rewards.CorrespondenceRewardWrapper`) and the
node graph (``matcher_node`` reading the demonstration itself, or ``bag_player`` in lock-step)
pair learner steps with expert samples through this module, so that the same actions give the
same r_corr on both paths:

- ``time``: learner step t of the learner's episode k gets sample t of expert episode k mod E,
  clamped to that episode's last sample (an expert episode that ended early holds its last
  state). k is the simulator's ``episode_index``: 0 at a reset with a seed, one more at every
  reset without (`next_episode_index`), so a seeded reset restarts the expert cycle and
  ``reset(seed=s)`` followed by the same actions gives the same rewards (Gymnasium's determinism
  contract); SB3 seeds only the first reset, so training still cycles through the demonstration.
- ``nearest``: the expert sample with the smallest correspondence distance to the learner state,
  among the demonstration's distinct states at ``NEAREST_RESOLUTION`` (the shipped
  demonstration's 5,005 samples reduce to 78; a joint offset below the resolution changes d_C by
  less than about 1e-3 times the robot's reach). Ties go to the first candidate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Final, Self

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.errors import MatcherError
from c4il_sim.conventions import next_episode_index
from c4il_sim.demonstrations.playback import lockstep_sample

__all__ = ["NEAREST_RESOLUTION", "ExpertDataError", "ExpertTrajectories", "next_episode_index"]

FloatArray = NDArray[np.float64]

#: Grid size (radians or metres) of the candidates of ``nearest``.
NEAREST_RESOLUTION: Final = 1e-3


class ExpertDataError(MatcherError):
    """An expert demonstration cannot be used (missing, empty, non-finite, wrong joints)."""


@dataclass(frozen=True)
class ExpertTrajectories:
    """Expert joint positions per episode, in a fixed joint order.

    :param joint_names: the n joint names, the column order of every episode.
    :param episodes: one (T_i + 1, n) array per episode: the sample after the reset (index 0) and
        the one after every step (index t after the t-th step), as the recorder writes them.
    :param numbers: each episode's number in its bag (1-based; default 1, 2, ...), reported with
        every reward as the expert episode it used.
    """

    #: What a bad demonstration raises: a subclass (c4il_learner's) sets its own package's error.
    error_type: ClassVar[type[Exception]] = ExpertDataError

    joint_names: tuple[str, ...]
    episodes: tuple[FloatArray, ...]
    numbers: tuple[int, ...] = ()
    _lengths: tuple[int, ...] = field(default=(), init=False, repr=False, compare=False)
    _nearest: dict[float, tuple[FloatArray, NDArray[np.intp]]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if not self.episodes:
            raise self.error_type("the expert demonstration has no episodes")
        n = len(self.joint_names)
        for i, e in enumerate(self.episodes):
            if e.ndim != 2 or e.shape[1] != n or e.shape[0] == 0:
                raise self.error_type(f"expert episode {i} has shape {e.shape}; expected (T>0, {n})")
            if not np.isfinite(e).all():
                raise self.error_type(f"expert episode {i} holds non-finite joint positions")
        object.__setattr__(self, "_lengths", tuple(len(e) for e in self.episodes))
        if not self.numbers:
            object.__setattr__(self, "numbers", tuple(range(1, len(self.episodes) + 1)))
        elif len(self.numbers) != len(self.episodes):
            raise self.error_type(f"{len(self.numbers)} episode numbers for {len(self.episodes)} episodes")

    @classmethod
    def from_demonstration(cls, demo: Any, joint_names: Sequence[str]) -> Self:
        """Take the columns ``joint_names`` (the expert robot's joints, in its order) of a
        `c4il_sim.demonstrations.bags.Demonstration`.

        :raises ExpertDataError: a joint of the expert robot is missing from the demonstration.
        """
        have = list(demo.joint_names)
        missing = [n for n in joint_names if n not in have]
        if missing:
            raise cls.error_type(
                f"joints {missing} of the expert robot are missing from the demonstration "
                f"{getattr(demo, 'path', '')}; it has {have}"
            )
        cols = [have.index(n) for n in joint_names]
        episodes = tuple(
            np.ascontiguousarray(np.asarray(e.positions, dtype=np.float64)[:, cols]) for e in demo.episodes
        )
        numbers = tuple(int(e.index) for e in demo.episodes)
        return cls(joint_names=tuple(joint_names), episodes=episodes, numbers=numbers)

    @classmethod
    def load(
        cls,
        bag: str,
        joint_names: Sequence[str],
        topic: str | None = None,
        bag_joint_names: Sequence[str] | None = None,
    ) -> Self:
        """Read a demonstration bag (`c4il_sim.demonstrations.bags.read_demonstration`) and keep
        ``joint_names``.

        :param topic: the bag's JointState topic (None: the only one, or the recorded one).
        :param bag_joint_names: the joints of the bag's messages, for messages without names.
        """
        from c4il_sim.demonstrations.bags import read_demonstration
        from c4il_sim.errors import SimError

        try:
            demo = read_demonstration(bag, topic=topic, joint_names=bag_joint_names)
        except SimError as exc:
            raise cls.error_type(f"cannot read the expert demonstration {bag}: {exc}") from exc
        return cls.from_demonstration(demo, joint_names)

    @property
    def n_samples(self) -> int:
        return sum(len(e) for e in self.episodes)

    def time_index(self, episode_index: int, step: int) -> tuple[int, int]:
        """(expert episode position, sample) for learner step ``step`` of the learner's episode
        ``episode_index`` (0-based; see the module doc)."""
        return lockstep_sample(self._lengths, int(episode_index), max(int(step), 0))

    def all_samples(self, resolution: float = 0.0) -> tuple[FloatArray, NDArray[np.intp]]:
        """Every sample stacked, (N, n), and for each its (episode, sample) index, (N, 2).

        :param resolution: > 0 keeps one sample (the first) per cell of a grid of this size in
            joint space (radians / metres), so that near-duplicate states of a demonstration that
            hovers around one pose are compared once.
        """
        stacked = np.concatenate(self.episodes, axis=0)
        index = np.concatenate(
            [np.stack([np.full(len(e), i), np.arange(len(e))], axis=1) for i, e in enumerate(self.episodes)]
        ).astype(np.intp)
        if resolution > 0:
            _, first = np.unique(np.round(stacked / resolution), axis=0, return_index=True)
            keep = np.sort(first)
            stacked, index = stacked[keep], index[keep]
        return stacked, index

    def nearest_index(
        self,
        q_learner: FloatArray,
        distances: Callable[[FloatArray, FloatArray], FloatArray],
        resolution: float = NEAREST_RESOLUTION,
    ) -> tuple[int, int]:
        """(expert episode position, sample) closest to ``q_learner``.

        :param distances: d_C of (B, n_l) learner and (B, n_e) expert configurations -> (B,)
            (`c4il_matcher.reward.model.CorrespondenceModel.distance_batch`).
        """
        if resolution not in self._nearest:
            self._nearest[resolution] = self.all_samples(resolution)
        candidates, index = self._nearest[resolution]
        d = np.asarray(distances(np.broadcast_to(q_learner, (len(candidates), len(q_learner))), candidates))
        best = int(np.argmin(d))
        return int(index[best, 0]), int(index[best, 1])

    def sample(self, episode: int, index: int) -> FloatArray:
        """The expert configuration at (episode position, sample index), (n,)."""
        return self.episodes[episode][index]
