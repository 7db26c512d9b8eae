"""Rewards for a simulator of n environments: one `RewardStream` per environment (ROS-free).

A StepResultBatch row holds a learner state and its step together, so nothing waits to be paired;
each environment's rows go through a stream of their own, the stream a simulator of one gets. An
environment's reward is therefore the one it would get alone, exactly: the same code, the same
arithmetic, the same alignment state (its episodes, its expert samples).

A row's stamp inside its stream is the batch's stamp, plus one for an environment's second row of
the batch (the step 0 an auto reset follows its last step with): the simulator's stamps grow by
far more than a nanosecond between batches, so the stamps of a stream stay distinct and in order.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

from c4il_matcher.joint_samples import SampleError
from c4il_matcher.motion_expert import MotionScorer
from c4il_matcher.reward_stream import ROLES, RewardOut, RewardStream, Scorer
from c4il_sim.env_batch import StepRow

__all__ = ["BatchRewardStream", "RowReward"]


@dataclass(frozen=True, slots=True)
class RowReward:
    """The reward of one row: its environment and what a simulator of one would get."""

    env_index: int
    out: RewardOut


class BatchRewardStream:
    """A `RewardStream` per environment, made by ``make_stream`` when its first row comes."""

    def __init__(self, make_stream: Callable[[], RewardStream]) -> None:
        self._make_stream = make_stream
        self.streams: dict[int, RewardStream] = {}
        self.batches: Counter[str] = Counter()

    def stream(self, env_index: int) -> RewardStream:
        """Environment ``env_index``'s stream (made on first use)."""
        stream = self.streams.get(env_index)
        if stream is None:
            stream = self.streams[env_index] = self._make_stream()
        return stream

    def on_rows(
        self, stamp_ns: int, joint_names: Sequence[str], rows: Sequence[StepRow]
    ) -> tuple[list[RowReward], list[SampleError]]:
        """The rewards of a batch's rows, in row order, and the rows skipped (already counted)."""
        self.batches["received"] += 1
        rewards: list[RowReward] = []
        skipped: list[SampleError] = []
        seen: Counter[int] = Counter()
        for row in rows:
            stream = self.stream(row.env_index)
            stamp = int(stamp_ns) + seen[row.env_index]
            seen[row.env_index] += 1
            try:
                # The row's arrays are float64 already: the selectors read them as a JointState's.
                position, velocity = cast(Sequence[float], row.position), cast(Sequence[float], row.velocity)
                outs = stream.on_learner_state(stamp, joint_names, position, velocity)
                outs += stream.on_learner_step(stamp, row.episode_id, row.step_id, row.episode_index)
            except SampleError as err:
                skipped.append(err)
                continue
            rewards.extend(RowReward(row.env_index, out) for out in outs)
        return rewards, skipped

    def on_expert(
        self, stamp_ns: int, names: Sequence[str], positions: Sequence[float], frame_id: str = ""
    ) -> list[RowReward]:
        """An expert sample, for every environment's stream; the rewards it completes."""
        rewards: list[RowReward] = []
        for env_index, stream in self.streams.items():
            rewards.extend(
                RowReward(env_index, out) for out in stream.on_expert(stamp_ns, names, positions, frame_id)
            )
        return rewards

    def set_scorer(self, scorer: Scorer) -> None:
        for stream in self.streams.values():
            stream.set_scorer(scorer)

    def set_motion(self, motion: MotionScorer) -> None:
        for stream in self.streams.values():
            stream.set_motion(motion)

    @property
    def counts(self) -> dict[str, Counter[str]]:
        """The streams' counters summed, the expert's once (every stream gets every expert sample)."""
        total: dict[str, Counter[str]] = {role: Counter() for role in ROLES}
        for k, stream in enumerate(self.streams.values()):
            for role, counter in stream.counts.items():
                if role == "expert" and k > 0:
                    continue
                total[role].update(counter)
        total["learner_batch"] = Counter(self.batches)
        return total

    @property
    def n_pending(self) -> int:
        return sum(s.n_pending for s in self.streams.values())

    @property
    def n_expert_buffered(self) -> int:
        return max((s.n_expert_buffered for s in self.streams.values()), default=0)
