"""matcher_node's two robots: each loaded at start (a built-in name, a URDF or MJCF file) or taken
from a ``robot_description`` topic, as often as one comes there (a new one replaces the old one and
re-solves, through the node's ``install``).

While a description is missing the node waits as long as it takes, saying so every 10 s; with
``description_timeout`` > 0 it gives up after that many seconds: :attr:`MatcherRobots.failure`
(the node's ``failure``, which main() raises) then holds the error naming the topics.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable

from rclpy.node import Node
from rclpy.task import Future
from rclpy.timer import Timer
from std_msgs.msg import String

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.robots import load_robot, load_robot_from_urdf_string
from c4il_matcher.errors import MatcherError
from c4il_matcher.node.config import FROM_TOPIC, SIDES, MatcherNodeConfig, MatcherStartError
from c4il_sim.nodes.runtime import LATCHED_QOS


class MatcherRobots:
    """The learner's and the expert's graph of one matcher node.

    :param node: the node (subscriptions, timers, logger).
    :param config: its configuration (``learner_robot``, ``expert_robot``, the description topics,
        ``description_timeout``).
    :param errors: the node's error counters (``<side>_description`` counts rejected descriptions).
    :param graph_rule: the node rule in force (a graph is described with its nodes under it).
    :param install: solve with both graphs and (re)create the reward stream; raises MatcherError.
    :raises MatcherStartError: a robot given by name or file cannot be loaded.
    """

    def __init__(
        self,
        node: Node,
        config: MatcherNodeConfig,
        errors: Counter[str],
        graph_rule: Callable[[], str],
        install: Callable[[], None],
    ) -> None:
        self._node = node
        self._config = config
        self._errors = errors
        self._graph_rule = graph_rule
        self._install = install
        self.graphs: dict[str, EmbodimentGraph | None] = dict.fromkeys(SIDES)
        self._description_error = ""  # why the last robot_description was rejected
        #: Done with a MatcherStartError when the node must stop (no robot description in time).
        self.failure: Future = Future()
        self._wait_timer: Timer | None = None
        for side in SIDES:
            spec = config.learner_robot if side == "learner" else config.expert_robot
            if spec not in FROM_TOPIC:
                self.graphs[side] = self._load(side, spec)
            else:
                topic = self.description_topic(side)
                # Latched, as robot_state_publisher publishes it: fixed.
                node.create_subscription(
                    String, topic, lambda msg, side=side: self._on_description(side, msg), LATCHED_QOS
                )
                node.get_logger().info(f"{side} robot: waiting for its URDF on {topic}")

    def wait(self) -> None:
        """Start the clock of the wait for the missing descriptions (if any)."""
        self._started = time.monotonic()
        self._deadline = self._started + self._config.description_timeout
        self._next_wait_log = self._started + 10.0
        if not all(self.graphs.values()):
            self._wait_timer = self._node.create_timer(0.1, self._check_deadline)

    def description_topic(self, side: str) -> str:
        cfg = self._config
        return cfg.learner_description_topic if side == "learner" else cfg.expert_description_topic

    def missing(self) -> list[str]:
        """The description topics still awaited."""
        return [self.description_topic(s) for s in SIDES if self.graphs[s] is None]

    def _load(self, side: str, spec: str) -> EmbodimentGraph:
        try:
            graph = load_robot(spec)
        except MatcherError as exc:
            raise MatcherStartError(f"cannot load the {side} robot {spec!r}: {exc}") from None
        self._node.get_logger().info(f"{side} robot {spec!r}: {self.describe(graph)}")
        return graph

    def describe(self, graph: EmbodimentGraph) -> str:
        """Joints, and the nodes of the graph rule in force (with what that rule dropped)."""
        nodes = graph.with_rule(self._graph_rule())
        dropped = f", {len(nodes.dropped)} frames dropped" if nodes.dropped else ""
        return f"joints {graph.joint_names}, nodes ({nodes.rule} rule) {nodes.node_names}{dropped}"

    def _on_description(self, side: str, msg: String) -> None:
        topic = self.description_topic(side)
        log = self._node.get_logger()
        try:
            graph = load_robot_from_urdf_string(msg.data, source=topic)
        except MatcherError as exc:
            self._errors[f"{side}_description"] += 1
            self._description_error = f"the last URDF on {topic} was rejected: {exc}"
            log.error(f"cannot use the {side} URDF from {topic}: {exc}")
            return
        old = self.graphs[side]
        self.graphs[side] = graph
        log.info(
            f"{side} robot from {topic}: {self.describe(graph)}"
            + (" (replaces the previous description)" if old is not None else "")
        )
        if all(self.graphs.values()):
            try:
                self._install()
            except MatcherError as exc:
                self.graphs[side] = old
                self._errors[f"{side}_description"] += 1
                log.error(f"cannot match with the {side} URDF from {topic}: {exc}")
                return
            self._stop_waiting()

    def _stop_waiting(self) -> None:
        if self._wait_timer is not None:
            self._node.destroy_timer(self._wait_timer)
            self._wait_timer = None

    def _check_deadline(self) -> None:
        if all(self.graphs.values()):  # installed (a failed install puts the old graph back)
            return
        now = time.monotonic()
        if self._config.description_timeout <= 0 or now < self._deadline:
            if now >= self._next_wait_log:  # a node that waits says what for
                self._next_wait_log = now + 10.0
                if now > self._started + 1.0:
                    self._node.get_logger().info(
                        f"still waiting for a robot_description on {', '.join(self.missing())}"
                        + (f" ({self._description_error})" if self._description_error else "")
                    )
            return
        missing = self.missing()
        detail = self._description_error
        self._stop_waiting()
        # Not raised here: an executor may swallow a callback's exception. main() spins until
        # this future is done and raises it.
        self.failure.set_result(
            MatcherStartError(
                f"no usable robot_description on {', '.join(missing)} "
                f"within {self._config.description_timeout:g} s "
                f"(a std_msgs/String with URDF text, reliable + transient local, as robot_state_publisher "
                f"publishes it); set learner_robot / expert_robot to a built-in name or a file instead"
                + (f"; {detail}" if detail else "")
            )
        )
