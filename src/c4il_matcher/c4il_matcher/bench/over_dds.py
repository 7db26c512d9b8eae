"""Benchmark of ``matcher_node`` over DDS: rewards per second and JointState -> reward latency.

    python -m c4il_matcher.bench.over_dds [--mode live|steps] [--messages 5000] [--latency 2000] [--json]

Starts a ``matcher_node`` process (the pendulum pair: double pendulum learner, single pendulum
expert) on topics of its own, and drives it from this process:

- ``live``: latest alignment, no step results: one learner JointState per reward (a robot).
- ``steps``: time alignment with step results: per reward a learner JointState, its StepResult and
  the expert JointState with the same stamp (what sim_node and bag_player send in lock-step).

Three figures, in one run:

1. the in-process yardstick: microseconds per reward of
   :class:`~c4il_matcher.stream.reward_stream.RewardStream` on the same inputs, without ROS;
2. throughput: rewards/s the node sustains with a fast publisher that keeps at most ``--window``
   samples in flight (reliable QoS loses nothing, so "sustained" means every sample answered);
3. latency: one sample at a time, wall time from publishing the learner JointState to receiving
   its reward (both rclpy sides included): median, 99th percentile and maximum.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["configure", "main", "run"]

LEARNER = ["slider", "hinge", "hinge2"]
EXPERT = ["slider", "hinge"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark (also usable as a ``c4il`` subcommand)."""
    parser.add_argument("--mode", choices=("live", "steps"), default="live", help="what drives the matcher")
    parser.add_argument("--messages", type=int, default=5000, help="rewards in the throughput phase")
    parser.add_argument("--window", type=int, default=50, help="samples in flight in the throughput phase")
    parser.add_argument("--latency", type=int, default=2000, help="samples in the latency phase")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _in_process(mode: str, n: int, rng: np.random.Generator) -> float:
    """Microseconds per reward of the ROS-free core on the same kind of inputs."""
    from c4il_matcher.body.robots import load_robot
    from c4il_matcher.matching.params import MatchParams
    from c4il_matcher.reward.model import CorrespondenceModel
    from c4il_matcher.stream.reward_stream import ModelScorer, RewardStream, StreamConfig

    model = CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), MatchParams()
    )
    config = (
        StreamConfig(alignment="latest", use_steps=False)
        if mode == "live"
        else StreamConfig(alignment="time")
    )
    stream = RewardStream(LEARNER, EXPERT, ModelScorer(model), config)
    ql = rng.uniform(-0.5, 0.5, size=(n, 3))
    qe = rng.uniform(-0.5, 0.5, size=(n, 2))
    stream.on_expert(0, EXPERT, qe[0].tolist())
    t0 = time.perf_counter()
    produced = 0
    for i in range(n):
        if mode == "live":
            produced += len(stream.on_learner_state(i, LEARNER, ql[i].tolist()))
        else:
            stamp = i + 1
            stream.on_learner_state(stamp, LEARNER, ql[i].tolist())
            stream.on_learner_step(stamp, 1, i)
            produced += len(stream.on_expert(stamp, EXPERT, qe[i].tolist(), "episode_1"))
    elapsed = time.perf_counter() - t0
    assert produced == n, f"in-process stream produced {produced} of {n} rewards"
    return elapsed / n * 1e6


def _matcher_executable() -> str:
    beside = Path(sys.executable).parent / "matcher_node"
    if beside.exists():
        return str(beside)
    found = shutil.which("matcher_node")
    if found is None:
        raise SystemExit("matcher_node not found beside this interpreter nor on PATH")
    return found


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; prints the figures. Returns 0, or 1 when the matcher fails."""
    import rclpy
    import rclpy.context
    import rclpy.executors
    from builtin_interfaces.msg import Time
    from c4il_msgs.msg import CorrespondenceReward, StepResult
    from sensor_msgs.msg import JointState

    from c4il_matcher.node.qos import RELIABLE_QOS

    rng = np.random.default_rng(0)
    in_process_us = _in_process(args.mode, 20_000, rng)

    prefix = f"/c4il_bench_{os.getpid()}"
    topics = {
        "learner_topic": f"{prefix}/learner/joint_states",
        "expert_topic": f"{prefix}/expert/joint_states",
        "learner_step_topic": f"{prefix}/learner/step_result" if args.mode == "steps" else "",
        "reward_topic": f"{prefix}/reward",
        "matching_topic": f"{prefix}/matching",
    }
    params = {**topics, "alignment": "latest" if args.mode == "live" else "time", "log_period": 3600.0}
    argv = [_matcher_executable(), "--ros-args", "-r", "__node:=bench_matcher"]
    for key, value in params.items():
        argv += ["-p", f"{key}:={value if value else chr(39) * 2}"]
    log = open(os.devnull, "wb")  # noqa: SIM115 - lives as long as the process
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_matcher_driver", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received: dict[int, float] = {}

    def on_reward(msg: CorrespondenceReward) -> None:
        received[int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)] = (
            time.perf_counter()
        )

    node.create_subscription(CorrespondenceReward, topics["reward_topic"], on_reward, RELIABLE_QOS)
    learner_pub = node.create_publisher(JointState, topics["learner_topic"], RELIABLE_QOS)
    expert_pub = node.create_publisher(JointState, topics["expert_topic"], RELIABLE_QOS)
    step_pub = node.create_publisher(
        StepResult, topics["learner_step_topic"] or f"{prefix}/unused", RELIABLE_QOS
    )
    learner_msg, expert_msg, step_msg = JointState(), JointState(), StepResult()
    learner_msg.name, expert_msg.name = LEARNER, EXPERT
    expert_msg.header.frame_id = "episode_1"
    stamp = 0
    sent: dict[int, float] = {}

    def send() -> int:
        """One reward's worth of messages; returns its stamp."""
        nonlocal stamp
        stamp += 1
        t = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        learner_msg.header.stamp = t
        learner_msg.position = rng.uniform(-0.5, 0.5, size=3).tolist()
        if args.mode == "steps":
            step_msg.header.stamp = t
            step_msg.episode_id, step_msg.step_id = 1, stamp
            expert_msg.header.stamp = t
            expert_msg.position = rng.uniform(-0.5, 0.5, size=2).tolist()
            sent[stamp] = time.perf_counter()
            learner_pub.publish(learner_msg)
            step_pub.publish(step_msg)
            expert_pub.publish(expert_msg)
        else:
            sent[stamp] = time.perf_counter()
            learner_pub.publish(learner_msg)
        return stamp

    def spin_until(predicate: Any, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if proc.poll() is not None:
                raise RuntimeError(f"matcher_node exited with {proc.returncode} while waiting for {what}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"timed out after {timeout} s waiting for {what}")
            executor.spin_once(timeout_sec=0.001)

    try:
        # Discovery and warm-up: until samples come back as rewards.
        spin_until(lambda: learner_pub.get_subscription_count() > 0, 30.0, "the matcher's subscription")
        spin_until(lambda: expert_pub.get_subscription_count() > 0, 30.0, "the matcher's subscription")
        # Samples sent before the two sides have matched each other are lost; send until they
        # come back, then let the stragglers in.
        deadline = time.monotonic() + 30.0
        while len(received) < 100:
            if args.mode == "live":
                expert_msg.position = [0.0, 0.0]
                expert_pub.publish(expert_msg)
            send()
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError("no rewards from matcher_node within 30 s")
        settle = time.monotonic() + 1.0
        spin_until(lambda: len(received) >= len(sent) or time.monotonic() > settle, 5.0, "warm-up")
        received.clear()
        sent.clear()

        # Throughput: keep `window` samples in flight.
        t0 = time.perf_counter()
        while len(received) < args.messages:
            while len(sent) - len(received) < args.window and len(sent) < args.messages:
                send()
            executor.spin_once(timeout_sec=0.0)
            if proc.poll() is not None:
                raise RuntimeError(f"matcher_node exited with {proc.returncode}")
        elapsed = time.perf_counter() - t0
        throughput = args.messages / elapsed

        # Latency: one at a time.
        received.clear()
        sent.clear()
        latencies = []
        for _ in range(args.latency):
            s = send()
            spin_until(lambda s=s: s in received, 10.0, f"the reward stamped {s}")
            latencies.append(received[s] - sent[s])
        lat = np.array(latencies) * 1e6
    except RuntimeError as exc:
        print(f"bench_node: {exc}", file=sys.stderr)
        return 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()

    result = {
        "mode": args.mode,
        "in_process_us_per_reward": round(in_process_us, 2),
        "rewards_per_s": round(throughput, 1),
        "throughput_messages": args.messages,
        "window": args.window,
        "latency_us_median": round(float(np.median(lat)), 1),
        "latency_us_p99": round(float(np.percentile(lat, 99)), 1),
        "latency_us_max": round(float(lat.max()), 1),
        "latency_samples": args.latency,
        "cpus": os.cpu_count(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"matcher_node over DDS, pendulum pair, mode {args.mode} ({os.cpu_count()} CPUs)")
        print(f"  in-process RewardStream:  {in_process_us:8.2f} us per reward")
        print(f"  throughput:               {throughput:8.0f} rewards/s", end="")
        print(f" ({args.messages} samples, window {args.window})")
        print(
            f"  latency JointState->reward: median {result['latency_us_median']:.0f} us, "
            f"p99 {result['latency_us_p99']:.0f} us, max {result['latency_us_max']:.0f} us "
            f"({args.latency} samples)"
        )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m c4il_matcher.bench.over_dds``."""
    parser = argparse.ArgumentParser(
        prog="python -m c4il_matcher.bench.over_dds", description=__doc__.split("\n")[0]
    )
    configure(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
