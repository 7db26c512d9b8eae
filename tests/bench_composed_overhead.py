"""Benchmark: what rclpy adds per environment step, without PPO.

Not a test (no timed assertions): run it by hand and read the figures::

    .venv/bin/python tests/bench_composed_overhead.py --n-envs 1 --steps 3000 [--executor single]

The same random actions are stepped through `c4il train`'s in-process environment (the reward
computed in the same process) and through a composed graph in this process (a lock-step sim_node
and a matcher_node reading the demonstration per simulator, stepped by `RosVecEnv` as
learner_node steps them). Both print env steps/s and CPU per step; their difference is the cost
of the topics.
"""

from __future__ import annotations

import argparse
import os
import random
import time
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from c4il_learner.ros.ros_env import RosVecEnv
from c4il_learner.ros.sim_link import LinkConfig
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import RewardMix
from c4il_learner.training.sim_env import make_env_factory
from c4il_matcher.node.matcher_node import MatcherNode
from c4il_sim.nodes.runtime import EXECUTORS, make_executor, release
from c4il_sim.nodes.sim_node import SimNode

BAG = str(Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert")
IDP = "InvertedDoublePendulum-v5"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--n-envs", type=int, default=1)
    parser.add_argument("--steps", type=int, default=3000, help="vector steps")
    parser.add_argument("--executor", choices=EXECUTORS, default="events")
    parser.add_argument("--no-auto-reset", action="store_true")
    args = parser.parse_args()
    n, auto = args.n_envs, not args.no_auto_reset
    actions = np.random.default_rng(0).uniform(-1, 1, size=(args.steps, n, 1))

    local = make_env_factory(TrainConfig(reward_mode="combined", expert_bag=BAG, n_envs=n))()
    local.seed(0)
    local.reset()
    wall, cpu = time.perf_counter(), time.process_time()
    for a in actions:
        local.step(a)
    local_wall, local_cpu = time.perf_counter() - wall, time.process_time() - cpu

    rclpy.init()
    executor = make_executor(kind=args.executor)
    links = []
    for i in range(n):
        ns, reward = f"/bench{i}", f"/bench{i}/reward"
        sim = [
            Parameter("env_id", value=IDP),
            Parameter("mode", value="lockstep"),
            Parameter("auto_reset", value=auto),
        ]
        wiring = {
            "expert_bag": BAG,
            "learner_topic": f"{ns}/joint_states",
            "learner_step_topic": f"{ns}/step_result",
            "reward_topic": reward,
            "matching_topic": f"{ns}/matching",
        }
        executor.add_node(SimNode("sim_node", namespace=ns, parameter_overrides=sim))
        matcher = [Parameter(k, value=v) for k, v in wiring.items()]
        executor.add_node(MatcherNode("matcher_node", namespace=ns, parameter_overrides=matcher))
        links.append(LinkConfig(namespace=ns, reward_topic=reward, auto_reset=auto))
    graph = RosVecEnv(Node("bench_learner"), IDP, RewardMix("combined"), links, seed=0, executor=executor)
    graph.reset()
    wall, cpu = time.perf_counter(), time.process_time()
    for a in actions:
        graph.step(a)
    graph_wall, graph_cpu = time.perf_counter() - wall, time.process_time() - cpu

    steps = args.steps * n
    print(f"n = {n}, executor {args.executor}, auto reset {'on' if auto else 'off'}, {steps} env steps")
    for name, w, c in (("in process:", local_wall, local_cpu), ("composed graph:", graph_wall, graph_cpu)):
        print(f"  {name:<16} {steps / w:7.0f} env steps/s  {c / steps * 1e6:6.0f} us CPU per step")
    print(f"  the topics cost  {(graph_cpu - local_cpu) / steps * 1e6:6.0f} us CPU per step")
    release(executor)  # before the nodes go: an EventsExecutor left to the collector aborts
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
