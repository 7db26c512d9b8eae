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

import numpy as np

from c4il_matcher.reward.motion_expert import MotionScorer
from c4il_matcher.stream.joint_samples import SampleError
from c4il_matcher.stream.reward_stream import ROLES, Deferred, RewardOut, RewardStream, Scorer
from c4il_sim.env.batch import StepRow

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
        """The rewards of a batch's rows, in row order, and the rows skipped (already counted).

        Each row goes through its environment's stream as a JointState and a StepResult would;
        the pose distances the rows make ready are then computed in one call
        (`ModelScorer.distance_rows`, the same floats as one at a time).
        """
        self.batches["received"] += 1
        per_row: list[tuple[int, list[RewardOut], list[Deferred]]] = []
        skipped: list[SampleError] = []
        seen: Counter[int] = Counter()
        held: dict[int, list[Deferred]] = {}
        # Scores are held for one call only where it can pay: rows of more than one environment.
        together = len(rows) > 1 and any(row.env_index != rows[0].env_index for row in rows)
        try:
            for row in rows:
                stream = self.stream(row.env_index)
                if row.env_index not in held:
                    held[row.env_index] = stream.defer_scores() if together else []
                queue = held[row.env_index]
                before = len(queue)
                stamp = int(stamp_ns) + seen[row.env_index]
                seen[row.env_index] += 1
                try:
                    # The row's arrays are float64 already: the selectors read them as a JointState's.
                    position = cast(Sequence[float], row.position)
                    velocity = cast(Sequence[float], row.velocity)
                    outs = stream.on_learner_state(stamp, joint_names, position, velocity)
                    outs += stream.on_learner_step(stamp, row.episode_id, row.step_id, row.episode_index)
                except SampleError as err:
                    skipped.append(err)
                    continue
                per_row.append((row.env_index, outs, queue[before:]))
        finally:
            if together:
                for env_index in held:
                    self.streams[env_index].score_now()
        distances = iter(_distances([item for _, _, items in per_row for item in items]))
        rewards: list[RowReward] = []
        for env_index, outs, items in per_row:
            for item in items:
                outs = outs + item.stream.finish(item, next(distances))
            rewards.extend(RowReward(env_index, out) for out in outs)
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


def _distances(items: Sequence[Deferred]) -> list[float]:
    """Each held reward's distance, in order: one `distance_rows` call per scorer (all streams
    share one but for the moments a re-solve swaps it), one at a time for a scorer without it."""
    by_scorer: dict[int, list[int]] = {}
    for k, item in enumerate(items):
        by_scorer.setdefault(id(item.stream.scorer), []).append(k)
    found = [0.0] * len(items)
    for group in by_scorer.values():
        scorer = items[group[0]].stream.scorer
        rows = getattr(scorer, "distance_rows", None)
        if rows is None or len(group) == 1:  # one row: the call that scores it alone is cheaper
            for k in group:
                found[k] = float(scorer.distance(cast(np.ndarray, items[k].entry.q), items[k].sample.q))
            continue
        ql = np.array([items[k].entry.q for k in group])
        qe = np.array([items[k].sample.q for k in group])
        for k, d in zip(group, rows(ql, qe).tolist(), strict=True):
            found[k] = float(d)
    return found
