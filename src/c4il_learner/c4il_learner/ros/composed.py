"""``composed_graph``: the whole training graph in one process, as a ROS 2 component container runs it.

    ros2 run c4il_learner composed_graph --ros-args --params-file graph.yaml

One process holds a ``learner_node``, and for each of its ``namespaces`` a ``sim_node`` and a
``matcher_node`` in that namespace; all of them on one executor, which the learner spins while it
waits for a step. They still talk over topics (DDS delivers inside the process without the network
hops), so every topic can be watched and recorded as with separate processes; what goes away is
the wake-up of four processes on every step.

Parameters come the usual ROS way: a ``--params-file`` with a section per node (``/learner_node``,
``/learner/sim_node``, ``/learner/matcher_node``, or ``/**`` for all), and ``-p`` for all nodes.
The container sets what ties a namespace's nodes together: each sim_node runs in lock-step (with
``auto_reset`` as the learner's ``sim_auto_reset`` says), and each matcher reads the learner
topics of its namespace and publishes the learner's reward topic for it. Everything else (robots,
``expert_bag``, the sim's ``env_id`` and ``seed``) is the file's.

Exit status as ``learner_node``'s: 0 when training finished, 2 when a node cannot start, 1 when
training failed, 130 when interrupted.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter

from c4il_learner.errors import LearnerError
from c4il_learner.ros.learner_node import LearnerNode, train_on_graph
from c4il_matcher.errors import MatcherError
from c4il_matcher.node.matcher_node import MatcherNode
from c4il_sim.errors import SimError
from c4il_sim.nodes.runtime import StartError, release, run_node
from c4il_sim.nodes.sim_node import SimNode


def peers(learner: LearnerNode) -> list[Node]:
    """A lock-step sim_node and its matcher_node for each of the learner's simulator links.

    :raises SimError, MatcherError, LearnerError, StartError: a node cannot start.
    """
    nodes: list[Node] = []
    try:
        for link in learner.links():
            ns = link.namespace
            lockstep = [
                Parameter("mode", value="lockstep"),
                Parameter("auto_reset", value=link.auto_reset),
                Parameter("num_envs", value=link.num_envs),
                Parameter("batch", value=link.batch),
            ]
            nodes.append(SimNode("sim_node", namespace=ns, parameter_overrides=lockstep))
            wiring = {
                "learner_topic": link.topic("joint_states"),
                "learner_step_topic": link.topic("step_result"),
                "reward_topic": link.reward_topic,
                "matching_topic": link.reward_topic.rsplit("/", 1)[0] + "/matching",
            }
            if link.batched:  # the batch holds the states and steps; rewards go out as batches
                wiring |= {"learner_batch_topic": link.topic("step_batch"),
                           "reward_batch_topic": link.reward_batch_topic}  # fmt: skip
            overrides = [Parameter(name, value=value) for name, value in wiring.items()]
            nodes.append(MatcherNode("matcher_node", namespace=ns, parameter_overrides=overrides))
    except BaseException:
        close(nodes)
        raise
    return nodes


def close(nodes: Sequence[Node]) -> None:
    """Close (sim_node, matcher_node: log their counters) or destroy each node, last first."""
    for node in reversed(nodes):
        node.close() if hasattr(node, "close") else node.destroy_node()


def _train_composed(learner: Node, executor: Executor) -> int:
    assert isinstance(learner, LearnerNode)
    try:
        others = peers(learner)
    except (SimError, MatcherError, LearnerError, StartError) as exc:
        learner.get_logger().fatal(f"cannot start: {exc}")
        return 2
    try:
        for node in others:
            executor.add_node(node)
        return train_on_graph(learner, executor)
    finally:
        release(executor, others)
        close(others)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``composed_graph`` (exit status: see the module doc)."""
    return run_node("composed_graph", LearnerNode, args, start_errors=(LearnerError,), work=_train_composed)


if __name__ == "__main__":
    sys.exit(main())
