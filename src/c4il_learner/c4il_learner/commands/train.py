"""`c4il train`: PPO on the double pendulum in one process, without ROS transport.

    c4il train --env InvertedDoublePendulum-v5 --reward combined \
        --expert-bag bags/inverted_pendulum_expert --timesteps 300000 --seed 0 --out runs/combined_s0

The same training core as the ROS learner (`c4il_learner.training.core.train`), on in-process
environments (`c4il_learner.training.sim_env`): benchmarks, quick experiments and the experiment command's
runs. Running it again with the same ``--out`` resumes an interrupted run from its last checkpoint
(or reports a finished one). Settings come from the defaults of `TrainConfig`, then ``--config``
(a JSON file of `TrainConfig` fields), then the flags given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from c4il_learner.errors import LearnerError
from c4il_learner.training.config import TrainConfig, read_config_file
from c4il_learner.training.ppo_sets import PPO_SETS, ppo_set_values
from c4il_learner.training.settings import add_flags, flag_values


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the options of `c4il train` to ``parser``."""
    parser.add_argument("--config", type=Path, default=None, help="JSON file of TrainConfig fields")
    parser.add_argument(
        "--ppo-set",
        choices=PPO_SETS,
        default=None,
        help="PPO settings: thesis (the defaults below) or zoo (the RL Zoo's tuned set for --env; "
        "see c4il_learner.training.ppo_sets); flags given beside it win",
    )
    add_flags(parser, TrainConfig)
    parser.add_argument(
        "--expert-dataset",
        default=None,
        metavar="DIR",
        help="a LeRobot dataset (v3.0) as the expert demonstration, in place of --expert-bag: joint names "
        "from its observation.state feature, the robot from --expert-robot",
    )
    parser.add_argument(
        "--graph",
        choices=["separate", "composed"],
        default=None,
        help="train through the ROS node graph instead of in process: a process per node (separate) "
        "or every node in one process (composed); the expert bag is read by the matcher",
    )
    parser.add_argument(
        "--envs-per-sim",
        type=int,
        default=1,
        metavar="M",
        help="with --graph: environments per sim_node (its num_envs; --n-envs of them in all), one "
        "message per vector step for each simulator (default 1: a simulator per environment)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The `TrainConfig` the arguments describe.

    :raises LearnerError: unreadable ``--config`` or invalid values.
    """
    values: dict[str, Any] = read_config_file(args.config) if args.config is not None else {}
    flags = flag_values(args, TrainConfig)
    if getattr(args, "ppo_set", None):
        env_id = flags.get("env_id", values.get("env_id", TrainConfig().env_id))
        values.update(ppo_set_values(args.ppo_set, env_id))
    values.update(flags)
    dataset = getattr(args, "expert_dataset", None)
    if dataset is not None:
        from c4il_sim.demonstrations.lerobot_dataset import is_lerobot_dataset

        if "expert_bag" in flags:
            raise LearnerError("give --expert-bag or --expert-dataset, not both")
        if not is_lerobot_dataset(dataset):
            raise LearnerError(f"--expert-dataset {dataset}: not a LeRobot dataset (no meta/info.json)")
        values["expert_bag"] = str(dataset)
    config = TrainConfig.from_dict(values)
    config.validate()
    return config


def run(args: argparse.Namespace) -> int:
    """Train; returns 0 on success, 2 for bad settings or data, 1 when training failed."""
    try:
        config = config_from_args(args)
    except LearnerError as exc:
        print(f"c4il train: error: {exc}", file=sys.stderr)
        return 2
    # Imported after the arguments are checked: SB3 and torch take seconds to import.
    from c4il_learner.training.core import train
    from c4il_learner.training.sim_env import make_env_factory, make_eval_env_factory

    def log(line: str) -> None:
        print(line, flush=True)

    if not args.quiet:
        log(
            f"[train] {config.env_id}, reward {config.reward_mode}"
            + (f" (w_env {config.w_env}, w_corr {config.w_corr})" if config.reward_mode == "combined" else "")
            + f", {config.total_timesteps} steps, seed {config.seed}, out {config.out_dir}"
        )
    if args.graph:
        return _train_on_graph(config, args.graph, None if args.quiet else log, args.envs_per_sim)
    if args.envs_per_sim != 1:
        print(
            "c4il train: error: --envs-per-sim is for --graph (in process, --n-envs is all)", file=sys.stderr
        )
        return 2
    try:
        train(
            config,
            make_env_factory(config),
            make_eval_env=make_eval_env_factory(config),
            log=None if args.quiet else log,
        )
    except LearnerError as exc:
        print(f"c4il train: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _train_on_graph(config: Any, mode: str, log: Any, envs_per_sim: int = 1) -> int:
    """The same training through the node graph (`c4il_learner.graph.runner`); its exit status."""
    from c4il_learner.experiments.runner import RunSpec
    from c4il_learner.graph.runner import GraphRunner

    out = Path(config.out_dir).resolve()
    spec = RunSpec(mode=config.reward_mode, seed=config.seed, out_dir=out, config=config.to_dict())
    try:
        status = GraphRunner(mode, echo=log, envs_per_sim=envs_per_sim)(spec)
    except LearnerError as exc:
        print(f"c4il train: error: {exc}", file=sys.stderr)
        return 2
    if status != 0:
        print(f"c4il train: the graph's training exited with {status}; see {spec.log_path}", file=sys.stderr)
    return status
