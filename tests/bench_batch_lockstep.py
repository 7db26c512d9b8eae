"""Benchmark: environment steps per second through sim_node + matcher_node, one environment per
message (today's StepResult, JointState, CorrespondenceReward) against n per message
(``num_envs:=n``: StepResultBatch and CorrespondenceRewardBatch). Not a test: run it by hand::

    .venv/bin/python tests/bench_batch_lockstep.py --envs 1,4,8,16 --seconds 10 --threads 1,2

A client here plays the learner without a policy: it sends every environment's action, waits for
the step's results and rewards (all of them), and sends the next; episodes start again by
themselves (auto_reset). Figures: environment steps per second, and the latency of a vector step
(actions out to the last reward in), p50 and p99. The ratio is each batch size's steps/s over the
one-per-message graph's, measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
from c4il_msgs.msg import (
    Action,
    ActionBatch,
    CorrespondenceReward,
    CorrespondenceRewardBatch,
    StepResult,
    StepResultBatch,
)

from c4il_sim.env.batch import ActionRow
from c4il_sim.nodes.batch_messages import action_batch, step_rows
from c4il_sim.nodes.sim_node import STEP_QOS
from ros_procs import RosClient, ros_client, start_node

BAG = Path(__file__).resolve().parent.parent / "bags" / "inverted_pendulum_expert"
ENV = "InvertedDoublePendulum-v5"
MATCHER = {"expert_bag": str(BAG), "preset": "thesis", "status_period": 1.0, "log_period": 60.0}


def _wait(client: RosClient, done: Any, what: str, timeout: float = 20.0) -> None:
    client.spin_until(done, timeout, what)


def _timed(seconds: float, one_step: Callable[[], int]) -> tuple[float, np.ndarray]:
    """Run ``one_step`` (it returns the environment steps it took) for ``seconds``: environment
    steps per second, and each call's latency in seconds."""
    latencies = []
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        t0 = time.perf_counter()
        steps += one_step()
        latencies.append(time.perf_counter() - t0)
    return steps / (time.perf_counter() - start), np.asarray(latencies)


def bench_single(seconds: float) -> tuple[float, np.ndarray]:
    """One environment, one message per topic per step (the graph as it trains today)."""
    sim = {"env_id": ENV, "auto_reset": True, "seed": 0}
    with (
        start_node("sim_node", ns="/learner", params=sim),
        start_node("matcher_node", params=MATCHER),
        ros_client("bench_single") as c,
    ):
        results: dict[tuple[int, int], StepResult] = {}
        rewards: set[tuple[int, int]] = set()

        def on_result(m: StepResult) -> None:
            results[(m.episode_id, m.step_id)] = m

        def on_reward(m: CorrespondenceReward) -> None:
            rewards.add((m.episode_id, m.step_id))

        c.node.create_subscription(StepResult, "/learner/step_result", on_result, STEP_QOS)
        rsub = c.node.create_subscription(CorrespondenceReward, "/correspondence/reward", on_reward, STEP_QOS)
        pub = c.node.create_publisher(Action, "/learner/action", STEP_QOS)
        c.wait_matched(pub, "sim_node's action")
        c.wait_matched(rsub, "matcher_node's reward")
        rng = np.random.default_rng(0)
        # The first step answered by both proves the graph connected (the warm-up is not timed).
        ids = _first_answered_single(c, pub, results, rewards, rng)

        def one_step() -> int:
            nonlocal ids
            pub.publish(Action(episode_id=ids[0], step_id=ids[1], data=[float(rng.uniform(-1, 1))]))
            key = (ids[0], ids[1] + 1)
            _wait(c, lambda: key in results and key in rewards, "a step")
            result = results.pop(key)
            ids = key
            if result.terminated or result.truncated:  # the next episode's step 0 follows
                later = (key[0] + 1, 0)
                _wait(c, lambda: later in results, "the next episode")
                ids = later
            results.pop((ids[0], ids[1] - 1), None)
            return 1

        return _timed(seconds, one_step)


def _first_answered_single(c: RosClient, pub: Any, results: dict, rewards: set, rng: Any) -> tuple[int, int]:
    from c4il_msgs.srv import Reset

    reset = c.node.create_client(Reset, "/learner/reset")
    deadline = time.monotonic() + 60
    while True:
        episode = c.call(reset, Reset.Request(seed=-1)).episode_id
        pub.publish(Action(episode_id=episode, step_id=0, data=[0.0]))
        until = time.monotonic() + 1.0
        while time.monotonic() < until and not ((episode, 1) in results and (episode, 1) in rewards):
            c.executor.spin_once(timeout_sec=0.01)
        if (episode, 1) in results and (episode, 1) in rewards:
            result = results[(episode, 1)]
            if not (result.terminated or result.truncated):
                return (episode, 1)
        assert time.monotonic() < deadline, "the graph never answered a step"


def bench_batch(n: int, seconds: float, threads: int = 1) -> tuple[float, np.ndarray]:
    """n environments in one sim_node (stepped on ``threads``), one message per topic per vector step."""
    sim = {"env_id": ENV, "auto_reset": True, "seed": 0, "num_envs": n, "batch": True, "threads": threads}
    matcher = {**MATCHER, "learner_batch_topic": "/learner/step_batch"}
    with (
        start_node("sim_node", ns="/learner", params=sim),
        start_node("matcher_node", params=matcher),
        ros_client("bench_batch") as c,
    ):
        batches: dict[int, StepResultBatch] = {}
        rewarded: set[int] = set()

        def stamp(msg: Any) -> int:
            return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

        c.node.create_subscription(StepResultBatch, "/learner/step_batch",
                                   lambda m: batches.__setitem__(stamp(m), m), STEP_QOS)  # fmt: skip
        rsub = c.node.create_subscription(CorrespondenceRewardBatch, "/correspondence/reward_batch",
                                          lambda m: rewarded.add(stamp(m)), STEP_QOS)  # fmt: skip
        pub = c.node.create_publisher(ActionBatch, "/learner/action_batch", STEP_QOS)
        c.wait_matched(pub, "sim_node's action batch")
        c.wait_matched(rsub, "matcher_node's reward batch")
        rng = np.random.default_rng(0)
        latest = _first_answered_batch(c, pub, batches, rewarded, n)

        def one_step() -> int:
            rows = [
                ActionRow(i, r.episode_id, r.step_id, rng.uniform(-1, 1, 1))
                for i, r in sorted(latest.items())
            ]
            batches.clear()
            pub.publish(action_batch(ActionBatch(), rows, 1))
            _wait(c, lambda: any(s in rewarded for s in batches), "a vector step")
            (key,) = [s for s in batches if s in rewarded]
            latest.update({r.env_index: r for r in step_rows(batches[key])})
            rewarded.clear()
            return n

        return _timed(seconds, one_step)


def _first_answered_batch(c: RosClient, pub: Any, batches: dict, rewarded: set, n: int) -> dict[int, Any]:
    from c4il_msgs.srv import Reset

    reset = c.node.create_client(Reset, "/learner/reset")
    deadline = time.monotonic() + 60
    while True:
        batches.clear()
        rows = [c.call(reset, Reset.Request(env_index=i, seed=-1)) for i in range(n)]
        until = time.monotonic() + 1.0
        while time.monotonic() < until and len([s for s in batches if s in rewarded]) < n:
            c.executor.spin_once(timeout_sec=0.01)
        if len([s for s in batches if s in rewarded]) >= n:
            latest = {r.env_index: r for s in sorted(batches) for r in step_rows(batches[s])}
            if len(latest) == n and len(rows) == n:
                rewarded.clear()
                return latest
        assert time.monotonic() < deadline, "the graph never answered the resets"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", default="1,4,8,16", help="batch sizes, comma-separated")
    parser.add_argument("--seconds", type=float, default=10.0, help="timed seconds per graph")
    parser.add_argument(
        "--threads", default="1", help="sim_node threads to measure each batch size on, e.g. 1,2"
    )
    args = parser.parse_args()
    sizes = [int(x) for x in args.envs.split(",")]
    base, lat = bench_single(args.seconds)
    print(f"{'graph':<34} {'env steps/s':>12} {'ratio':>7} {'p50 ms':>8} {'p99 ms':>8}")
    print(f"{'one env per message':<34} {base:12.0f} {1.0:7.2f} {np.median(lat) * 1e3:8.2f} "
          f"{np.quantile(lat, 0.99) * 1e3:8.2f}")  # fmt: skip
    for n in sizes:
        for threads in (int(x) for x in args.threads.split(",")):
            if threads > 1 and n == 1:
                continue
            rate, lat = bench_batch(n, args.seconds, threads)
            label = f"num_envs {n}, one batch" + (f", {threads} threads" if threads > 1 else "")
            print(f"{label:<34} {rate:12.0f} {rate / base:7.2f} {np.median(lat) * 1e3:8.2f} "
                  f"{np.quantile(lat, 0.99) * 1e3:8.2f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
