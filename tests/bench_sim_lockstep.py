"""Benchmark: lock-step round trips action -> StepResult through a sim_node process over DDS.

Not a test (no timed assertions): run it by hand and read the figures::

    .venv/bin/python tests/bench_sim_lockstep.py --env InvertedDoublePendulum-v5 --steps 2000

It starts ``sim_node`` (lockstep) in its own namespace and domain, then, like the learner will,
publishes one action, waits for its StepResult (and the JointState with the same stamp), and
answers it; episodes that end are reset through the service. For comparison it also times the
same loop on an in-process SimCore.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
from c4il_msgs.msg import Action, StepResult
from c4il_msgs.srv import Reset
from sensor_msgs.msg import JointState

from c4il_sim.env.core import SimCore
from c4il_sim.nodes.sim_node import STEP_QOS
from ros_procs import ros_client, start_node


def bench_dds(env_id: str, steps: int) -> tuple[float, np.ndarray]:
    """Round trips per second and the per-step latencies in seconds."""
    with start_node("sim_node", ns="/bench", params={"env_id": env_id}) as proc, ros_client("bench") as c:
        results: list[StepResult] = []
        joints: list[JointState] = []
        c.node.create_subscription(StepResult, "/bench/step_result", results.append, STEP_QOS)
        c.node.create_subscription(JointState, "/bench/joint_states", joints.append, STEP_QOS)
        pub = c.node.create_publisher(Action, "/bench/action", STEP_QOS)
        reset = c.node.create_client(Reset, "/bench/reset")
        c.wait_matched(pub, "sim_node's action subscription", proc=proc)
        action_dim = 6 if env_id == "HalfCheetah-v5" else 8 if env_id == "Ant-v5" else 1
        rng = np.random.default_rng(0)
        msg = Action()
        latencies = np.empty(steps)
        done = True
        last: StepResult | None = None
        t_start = time.perf_counter()
        for i in range(steps):
            if done:
                episode: int = c.call(reset, Reset.Request(seed=-1), proc=proc).episode_id
                c.spin_until(lambda: bool(results) and results[-1].episode_id == episode, 10, "step 0")  # noqa: B023
                last = results[-1]
            assert last is not None
            t0 = time.perf_counter()
            msg.episode_id, msg.step_id = last.episode_id, last.step_id
            msg.data = rng.uniform(-0.2, 0.2, action_dim).tolist()
            n = len(results)
            pub.publish(msg)
            while len(results) == n:
                c.executor.spin_once(timeout_sec=1.0)
            latencies[i] = time.perf_counter() - t0
            last = results[-1]
            done = last.terminated or last.truncated
        rate = steps / (time.perf_counter() - t_start)
        # Drain the JointStates still in flight, then check the one-to-one pairing by stamp.
        c.spin_until(lambda: len(joints) >= len(results), 10, "the last joint states")
        assert {(j.header.stamp.sec, j.header.stamp.nanosec) for j in joints} >= {
            (s.header.stamp.sec, s.header.stamp.nanosec) for s in results
        }
    return rate, latencies


def bench_in_process(env_id: str, steps: int) -> float:
    with SimCore(env_id, seed=0) as core:
        core.reset()
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        for _ in range(steps):
            out = core.step(rng.uniform(-0.2, 0.2, core.action_dim))
            core.joint_positions()
            core.joint_velocities()
            if out.done:
                core.reset()
        return steps / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="InvertedDoublePendulum-v5")
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    rate, lat = bench_dds(args.env, args.steps)
    median, p99 = np.median(lat) * 1e3, np.percentile(lat, 99) * 1e3
    print(f"{args.env}: lock-step over DDS {rate:,.0f} round trips/s; latency median {median:.2f} ms, "
          f"p99 {p99:.2f} ms ({args.steps} steps)")  # fmt: skip
    print(f"{args.env}: in-process SimCore {bench_in_process(args.env, args.steps):,.0f} steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
