"""`learner_node`: stable-baselines3 PPO whose environment is the ROS graph.

    ros2 run c4il_learner learner_node --ros-args -p reward_mode:=combined -p total_timesteps:=200000

Every `TrainConfig` field is a ROS parameter of the same name (its `setting` gives the parameter's
description and range), plus where the simulators and matchers are: ``namespaces`` (one lock-step sim_node
each) and ``reward_topics`` (the matcher's reward topic for each), ``sim_auto_reset`` (the
simulators run with ``auto_reset:=true``), ``envs_per_sim`` (each simulator's ``num_envs``: more
than 1, or ``sim_batch``, speaks batches, `c4il_learner.ros.sim_batch_link`; the reward topics are then
the matchers' ``reward_batch_topic``), ``step_timeout``, ``service_timeout`` and
``outage_timeout`` (how long to ride out a node that stopped answering:
`c4il_learner.ros.ros_env`). Training is
`train()` of `c4il_learner.training.core`, the same as `c4il train`, with `RosVecEnv` as its
environment; so are its outputs (checkpoints it resumes from, TensorBoard and CSV logs,
evaluations, the final policy), plus ``step_latency.json`` (median and p99 of the step latency).
Evaluation runs the plain environment in this process: the yardstick is the environment's own
return, whatever the training reward. `train_on_graph` is also what ``composed_graph`` runs.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.executors import Executor
from rclpy.node import Node

from c4il_learner.errors import LearnerError
from c4il_learner.ros.ros_env import RosVecEnv
from c4il_learner.ros.sim_link import LinkConfig
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.core import train
from c4il_learner.training.rewards import RewardMix
from c4il_learner.training.settings import Setting, check_ranges, default_of, settings_of
from c4il_sim.nodes.runtime import descriptor, run_node

#: Written into the run folder after training: the step latency through the graph.
STEP_LATENCY_FILE = "step_latency.json"

# TrainConfig fields that the ROS path does not use: the matcher computes the correspondence.
# (The demonstration's fields are parameters all the same: GWIL's reward, in the gw modes, is
# computed here, from the learner's observations and the demonstration read by this node.)
MATCHER_SIDE = (
    "expert_robot",
    "learner_robot",
    "alignment",
    "alignment_window",
    "expert_start",
    "preset",
    "tau",
    "match_overrides",
    "n_envs",
)


def describe(setting: Setting, kind: type) -> ParameterDescriptor:
    """The read-only ROS parameter descriptor of a setting: its description and range."""
    if not setting.bounded or kind not in (int, float):
        return descriptor(setting.doc)
    low, high = setting.closed_range(integer=kind is int)
    if kind is int:
        return descriptor(setting.doc, ints=(int(low), int(high)))
    return descriptor(setting.doc, floats=(low, high))


# The learner node's parameters of where its simulators are -> the `LinkConfig` field each sets;
# ``namespaces`` and ``reward_topics`` list one value per simulator.
LINK_PARAMETERS = {
    "namespaces": "namespace",
    "reward_topics": "reward_topic",
    "sim_auto_reset": "auto_reset",
    "envs_per_sim": "num_envs",
    "sim_batch": "batch",
    "step_timeout": "step_timeout",
    "service_timeout": "service_timeout",
    "outage_timeout": "outage_timeout",
}
PER_LINK = ("namespaces", "reward_topics")


class LearnerNode(Node):
    """Holds the parameters; the training loop spins this node while it waits for steps."""

    def __init__(self) -> None:
        super().__init__("learner_node")
        try:
            self._declare()
        except ParameterException as exc:  # a value of the wrong type (rclpy checks types at declare)
            self.destroy_node()
            raise LearnerError(f"bad parameter: {exc}") from None

    def _declare(self) -> None:
        for f, setting in settings_of(TrainConfig):
            if f.name in MATCHER_SIDE:
                continue
            default = default_of(f)
            if default is None:
                default = [""] if f.name == "expert_joint_names" else ""  # '' reads as None
            if isinstance(default, tuple):
                default = list(default)
            self.declare_parameter(f.name, default, describe(setting, type(default)))
        links = {f.name: (f, s) for f, s in settings_of(LinkConfig)}
        for name, field in LINK_PARAMETERS.items():
            f, setting = links[field]
            default = [default_of(f)] if name in PER_LINK else default_of(f)
            self.declare_parameter(name, default, describe(setting, type(default_of(f))))

    def value(self, name: str) -> Any:
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            raise LearnerError(
                f"parameter {name} is not set (an empty list reads as unset: give at least one value)"
            ) from None

    def train_config(self) -> TrainConfig:
        values = {
            f.name: self.value(f.name) for f in dataclasses.fields(TrainConfig) if f.name not in MATCHER_SIDE
        }
        values["n_envs"] = sum(link.num_envs if link.batched else 1 for link in self.links())
        for name in ("expert_bag", "expert_topic"):
            values[name] = values[name] or None
        names = [n for n in values["expert_joint_names"] if n]
        values["expert_joint_names"] = names or None
        if values["reward_mode"] in ("correspondence", "combined"):
            # Recorded in config.json: where the correspondence came from on this path.
            values["expert_bag"] = "ros:" + ",".join(self.value("reward_topics"))
        return TrainConfig.from_dict(values)

    def links(self) -> list[LinkConfig]:
        namespaces = list(self.value("namespaces"))
        topics = list(self.value("reward_topics"))
        if len(topics) != len(namespaces):
            raise LearnerError(
                f"reward_topics must name one topic per namespace; got {len(topics)} topics for "
                f"{len(namespaces)} namespaces {namespaces}"
            )
        default_topic = LinkConfig().reward_topic
        links = []
        for ns, topic in zip(namespaces, topics, strict=True):
            link = LinkConfig(
                namespace=ns,
                reward_topic=topic,
                auto_reset=bool(self.value("sim_auto_reset")),
                num_envs=int(self.value("envs_per_sim")),
                batch=bool(self.value("sim_batch")),
                step_timeout=float(self.value("step_timeout")),
                service_timeout=float(self.value("service_timeout")),
                outage_timeout=float(self.value("outage_timeout")),
            )
            if link.batched and topic != default_topic:
                # A simulator of batches is scored on its matcher's reward_batch_topic: a topic
                # given names that one; the default reward topic stands for its default.
                link = dataclasses.replace(link, reward_batch_topic=topic)
            links.append(link)
        for link in links:
            check_ranges(link)
        return links


def train_on_graph(node: LearnerNode, executor: Executor | None = None) -> int:
    """Train with ``node``'s parameters on the simulators it names; the exit status (1: failed).

    :param executor: spun while waiting for steps (composed mode: the one that also runs this
        process' simulators and matchers); default a new one for the node.
    """
    log = node.get_logger()
    try:
        config = node.train_config()
        reward = RewardMix(config.reward_mode, config.w_env, config.w_corr)
        config.validate()  # e.g. a gw mode without expert_bag: the node does not start
        links = node.links()
    except LearnerError as error:
        log.fatal(f"cannot start: {error}")
        return 2
    log.info(
        f"training {config.env_id} with reward {config.reward_mode} on {[c.namespace for c in links]} "
        f"for {config.total_timesteps} steps into {config.out_dir}"
    )

    made: list[RosVecEnv] = []

    def make_env() -> RosVecEnv:
        made.append(
            RosVecEnv(
                node,
                config.env_id,
                reward,
                links,
                seed=config.seed,
                executor=executor,
                contact_forces=config.contact_forces,
            )
        )
        return made[-1]

    try:
        result = train(config, make_env, log=lambda line: log.info(line))
    except LearnerError as error:
        log.error(str(error))
        return 1
    if made:
        # How long the graph took per step (c4il bench-graph reports it).
        latency = made[-1].latency_summary()
        (Path(config.out_dir) / STEP_LATENCY_FILE).write_text(json.dumps(latency, indent=2) + "\n")
    log.info(f"finished: {result.num_timesteps} steps; results in {config.out_dir}")
    return 0


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``learner_node``: 0 when training finished, 130 when interrupted, 2 on bad
    parameters, 1 when training failed."""
    return run_node(
        "learner_node",
        LearnerNode,
        args,
        start_errors=(LearnerError,),
        work=lambda node, executor: train_on_graph(node, executor),
    )


if __name__ == "__main__":
    sys.exit(main())
