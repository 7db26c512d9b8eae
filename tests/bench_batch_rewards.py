"""Benchmark: the matcher's work on a batch of n rows, scored in one call, against the same rows fed
to streams of one piece by piece (a JointState and a StepResult each, scored one at a time), and
the distances alone (`distance_rows` against `distance` row by row). Not a test: run it by hand::

    .venv/bin/python tests/bench_batch_rewards.py --envs 1,8,16 --rounds 300

The rows are real: a `SimBatch` of InvertedDoublePendulum-v5 stepped with small random actions,
recorded first, then scored by each side with the shipped demonstration (time alignment, preset
thesis, as matcher_node does). Figures are microseconds per row (the distance columns too), best
of three passes, and the
ratio of the one-at-a-time figure to the batch's, measured in the same run. Both sides give the
same rewards; the script checks that before it times anything.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from c4il_matcher.stream.batch_rewards import BatchRewardStream
from c4il_sim.env.batch import ActionRow, SimBatch, StepRow
from test_matcher_batch import ENV, _stream_of_one


def _recorded(n: int, rounds: int) -> list[list[StepRow]]:
    batch = SimBatch(ENV, n, 0, auto_reset=True)
    try:
        rows, rng, out = batch.reset_all(), np.random.default_rng(0), []
        for _ in range(rounds):
            out.append(rows)
            latest = {r.env_index: r for r in rows}
            actions = [
                ActionRow(i, r.episode_id, r.step_id, rng.uniform(-0.1, 0.1, 1)) for i, r in latest.items()
            ]
            rows, _ = batch.step(actions)
        return out
    finally:
        batch.close()


def _batched(batches: list[list[StepRow]], names: list[str]) -> Callable[[], list[float]]:
    streams = BatchRewardStream(_stream_of_one)
    streams.on_rows(0, names, batches[0])  # the streams exist before timing (they read the bag)
    offset = {"t": 0}

    def run() -> list[float]:
        offset["t"] += 10 * len(batches)
        got = []
        for t, rows in enumerate(batches):
            rewards, _ = streams.on_rows(1_000_000 * (offset["t"] + t), names, rows)
            got += [r.out.reward for r in rewards]
        return got

    return run


def _one_by_one(batches: list[list[StepRow]], names: list[str]) -> Callable[[], list[float]]:
    streams = {i: _stream_of_one() for i in range(len(batches[0]))}
    offset = {"t": 0}

    def run() -> list[float]:
        offset["t"] += 10 * len(batches)
        got = []
        for t, rows in enumerate(batches):
            stamp = 1_000_000 * (offset["t"] + t)
            seen: dict[int, int] = {}
            for row in rows:
                k = seen[row.env_index] = seen.get(row.env_index, -1) + 1
                one = streams[row.env_index]
                one.on_learner_state(stamp + k, names, row.position.tolist(), row.velocity.tolist())
                got += [
                    o.reward
                    for o in one.on_learner_step(stamp + k, row.episode_id, row.step_id, row.episode_index)
                ]
        return got

    return run


def _best_us_per_row(run: Callable[[], object], rows: int, passes: int = 3) -> float:
    best = float("inf")
    for _ in range(passes):
        started = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - started)
    return best / rows * 1e6


def _distances_us_per_row(n: int) -> tuple[float, float]:
    """`distance` row by row, and `distance_rows`, on n random configuration pairs."""
    model = _stream_of_one().scorer.model  # type: ignore[attr-defined]
    rng = np.random.default_rng(1)
    ql = rng.uniform(-1, 1, (n, model.learner.chain.n_joints))
    qe = rng.uniform(-1, 1, (n, model.expert.chain.n_joints))
    reps = max(2000 // n, 1)

    def one_by_one() -> None:
        for _ in range(reps):
            for a, b in zip(ql, qe, strict=True):
                model.distance(a, b)

    def rows() -> None:
        for _ in range(reps):
            model.distance_rows(ql, qe)

    return _best_us_per_row(one_by_one, n * reps), _best_us_per_row(rows, n * reps)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", default="1,8,16", help="batch sizes, e.g. 1,8,16")
    parser.add_argument("--rounds", type=int, default=300, help="vector steps per pass")
    args = parser.parse_args()
    print("| n | one at a time (us/row) | batch (us/row) | ratio | distance | distance_rows | ratio |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for n in (int(x) for x in args.envs.split(",")):
        batches = _recorded(n, args.rounds)
        names = list(_stream_of_one().learner.joint_names)
        rows = sum(len(b) for b in batches)
        batched, alone = _batched(batches, names), _one_by_one(batches, names)
        if batched() != alone():
            raise SystemExit(f"n = {n}: the batch's rewards differ from one at a time")
        t_alone, t_batch = _best_us_per_row(alone, rows), _best_us_per_row(batched, rows)
        d_one, d_rows = _distances_us_per_row(n)
        print(
            f"| {n} | {t_alone:.1f} | {t_batch:.1f} | {t_alone / t_batch:.2f} | {d_one:.1f} | {d_rows:.1f} "
            f"| {d_one / d_rows:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
