"""`c4il bench-graph`: PPO training steps per second through the node graph against `c4il train`
in one process, same environment, reward and settings, measured in one run.

Both sides run `train()` with the same `TrainConfig` (evaluation off, so only training is timed):
in process with the MuJoCo environment and the correspondence reward computed in this process;
through the graph with bag_player, sim_node, matcher_node and learner_node as processes, every step
crossing DDS. The figure of each is the run's own ``train_steps_per_s`` (wall time of training).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from c4il_learner.demo import LEARNER_ENV, _shipped_bag, demo_commands, follow, start_graph
from c4il_learner.graph_launch import GraphError, isolated_ros_env, launched
from c4il_learner.training import TrainConfig, train


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--timesteps", type=int, default=8192, help="training steps of each side")
    parser.add_argument("--reward", default="combined", choices=["env", "correspondence", "combined"])
    parser.add_argument("--bag", help="expert demonstration (default: the shipped one)")
    parser.add_argument("--n-envs", type=int, default=1, help="simulators stepped together (both sides)")
    parser.add_argument("--out", type=Path, help="keep both runs here (default: a temporary folder)")


def in_process(out: Path, bag: Path, reward: str, timesteps: int, n_envs: int) -> float:
    from c4il_learner.sim_env import make_env_factory

    config = TrainConfig(
        env_id=LEARNER_ENV,
        reward_mode=reward,
        expert_bag=str(bag),
        total_timesteps=timesteps,
        n_envs=n_envs,
        out_dir=str(out),
        eval_every=10 * timesteps,
        eval_episodes=0,
        checkpoint_every=10 * timesteps,
        progress_every=0,
    )
    result = train(config, make_env_factory(config), log=None)
    return result.train_steps_per_s


def through_graph(out: Path, bag: Path, reward: str, timesteps: int, n_envs: int) -> float:
    budget = {"timesteps": timesteps, "eval_every": 10 * timesteps, "eval_episodes": 0}
    with launched(out / "logs", isolated_ros_env()) as graph:
        nodes = start_graph(
            graph, demo_commands(bag=bag, out=out, reward=reward, seed=0, budget=budget, n_envs=n_envs)
        )
        status = follow(graph, nodes["learner_node"], poll=0.2)
        if status != 0:
            raise GraphError(f"learner_node exited with {status}:\n{nodes['learner_node'].log_tail()}")
    summary = json.loads((out / "learner" / "summary.json").read_text())
    return float(summary["train_steps_per_s"])


def run(args: argparse.Namespace) -> int:
    bag = Path(args.bag) if args.bag else _shipped_bag()
    with tempfile.TemporaryDirectory(prefix="c4il-bench-graph-") as tmp:
        root = (args.out or Path(tmp)).resolve()
        started = time.monotonic()
        local = in_process(root / "in_process", bag, args.reward, args.timesteps, args.n_envs)
        print(f"in process (c4il train):   {local:8.0f} training steps/s", flush=True)
        graph = through_graph(root / "graph", bag, args.reward, args.timesteps, args.n_envs)
        print(f"through the node graph:    {graph:8.0f} training steps/s", flush=True)
        print(
            f"ratio graph / in process:  {graph / local:8.2f}   (target >= 0.6; {LEARNER_ENV}, reward "
            f"{args.reward}, {args.n_envs} simulator(s), {args.timesteps} steps each, "
            f"{time.monotonic() - started:.0f} s in all)"
        )
    return 0
