"""matcher_node's QoS profiles, and the endpoints a user may retune the ROS way.

The joint-state subscriptions and the reward and markers publishers are made with rclpy's
``QoSOverridingOptions.with_default_policies()``: history, depth and reliability become read-only
parameters ``qos_overrides.<topic>.<publisher|subscription>.<policy>`` on top of the endpoint's
default profile; a value rclpy refuses is a :class:`MatcherStartError` naming the topic. Protocol
topics keep a fixed profile (the lock-step StepResult subscription, the latched topics).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.subscription import Subscription

from c4il_matcher.matcher_config import MatcherStartError
from c4il_sim.node_runtime import STEP_QOS

#: Lock-step traffic: nothing may be lost (c4il_sim's profile, which every node uses).
RELIABLE_QOS = STEP_QOS
# A visualisation stream: only the newest array matters.
MARKERS_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


@contextmanager
def _overrides_checked(node: Node, kind: str, topic: str) -> Iterator[None]:
    # rclpy raises a ParameterException for a value of the wrong type and a RuntimeError for an
    # unknown policy name or a profile the middleware refuses.
    try:
        yield
    except (ParameterException, RuntimeError) as exc:
        if not node.context.ok():
            raise  # a signal shut the context down during start-up: not a bad override
        raise MatcherStartError(
            f"cannot create the {kind} of {topic} (check its qos_overrides parameters): {exc}"
        ) from None


def overridable_publisher(node: Node, msg_type: Any, topic: str, qos: QoSProfile, **kwargs: Any) -> Publisher:
    """``node.create_publisher(msg_type, topic, qos, **kwargs)`` with ROS QoS overrides on top of ``qos``.

    :raises MatcherStartError: an override rclpy refuses.
    """
    # rclpy writes the overrides into the profile it is given: a copy, so that the shared one stays.
    with _overrides_checked(node, "publisher", topic):
        return node.create_publisher(
            msg_type,
            topic,
            copy.copy(qos),
            qos_overriding_options=QoSOverridingOptions.with_default_policies(),
            **kwargs,
        )


def overridable_subscription(
    node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: QoSProfile, **kwargs: Any
) -> Subscription:
    """``node.create_subscription`` with ROS QoS overrides on top of ``qos``, as
    :func:`overridable_publisher`."""
    with _overrides_checked(node, "subscription", topic):
        return node.create_subscription(
            msg_type,
            topic,
            callback,
            copy.copy(qos),
            qos_overriding_options=QoSOverridingOptions.with_default_policies(),
            **kwargs,
        )
