"""matcher_node's markers: both skeletons at the newest configurations and the pairs, on a timer.

The node's sample callbacks only keep the newest message of each side (the ``newest`` dict it
shares with :class:`MatcherMarkers`); the timer reads them, so the reward path pays one assignment
per sample. An array goes out when a new learner or expert sample came, and after a re-solve (then
it starts with a DELETEALL); its layout is :mod:`c4il_matcher.node.correspondence_markers`.
Whatever goes wrong is counted (the node's ``errors["markers"]``), never raised.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from c4il_matcher.node.config import SIDES, MatcherNodeConfig
from c4il_matcher.node.correspondence_markers import correspondence_markers
from c4il_matcher.node.qos import MARKERS_QOS
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.stream.alignment import DemonstrationAlignment
from c4il_matcher.stream.joint_samples import FloatArray, SampleError
from c4il_matcher.stream.reward_stream import RewardOut, RewardStream
from c4il_sim.nodes.runtime import retunable_publisher

#: A failing marker publish is logged the first time and then every this many times.
MARKERS_LOG_EVERY = 100


class MatcherMarkers:
    """The marker publisher of one matcher node and what its last array was drawn from.

    :param node: the node (publisher, clock, logger).
    :param config: its configuration (``markers_topic``, ``markers_frame``, ``markers_offset``).
    :param newest: the newest JointState of each side, kept by the node's sample callbacks.
    :param errors: the node's error counters (``markers`` counts failed arrays).
    :param from_demonstration: the expert's samples come from the node's demonstration.
    """

    def __init__(
        self,
        node: Node,
        config: MatcherNodeConfig,
        newest: dict[str, JointState | None],
        errors: Counter[str],
        from_demonstration: bool,
    ) -> None:
        self._node = node
        self._frame_id = config.markers_frame
        self._offset = (0.0, config.markers_offset, 0.0)  # the expert's skeleton beside the learner's
        self._newest = newest
        self._errors = errors
        self._from_demonstration = from_demonstration
        # What the last array was drawn from (the expert's, with a demonstration: a RewardOut).
        self._drawn: dict[str, JointState | RewardOut | None] = dict.fromkeys(SIDES)
        self._drawn_q: dict[str, FloatArray | None] = dict.fromkeys(SIDES)
        self._reset = True  # a DELETEALL first: the first array and the first after a re-solve
        self._pub = retunable_publisher(
            node,
            MarkerArray,
            config.markers_topic,
            MARKERS_QOS,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False),
        )

    def reset(self) -> None:
        """New pairs (maybe new robots): redraw from scratch, reading the newest samples again."""
        self._reset = True
        self._drawn = dict.fromkeys(SIDES)
        self._drawn_q = dict.fromkeys(SIDES)

    def publish(
        self, model: CorrespondenceModel | None, stream: RewardStream | None, last: RewardOut | None
    ) -> None:
        """The timer callback: publish an array if there is something new to draw."""
        try:
            self._draw(model, stream, last)
        except Exception as exc:
            self._errors["markers"] += 1
            n = self._errors["markers"]
            if n == 1 or n % MARKERS_LOG_EVERY == 0:
                self._node.get_logger().error(
                    f"markers not published ({n} times so far): {type(exc).__name__}: {exc}"
                )

    def _configuration(self, side: str, stream: RewardStream, last: RewardOut | None) -> bool:
        """Read the newest sample of ``side`` into ``_drawn_q`` if it is new; whether it was."""
        # With a demonstration, the expert is the sample of the newest reward, from the bag.
        from_bag = side == "expert" and self._from_demonstration
        newest = last if from_bag else self._newest[side]
        if newest is None or newest is self._drawn[side]:
            return False
        self._drawn[side] = newest
        if isinstance(newest, RewardOut):
            alignment = stream.alignment
            assert isinstance(alignment, DemonstrationAlignment)
            expert = alignment.expert
            q = expert.sample(expert.numbers.index(newest.expert_episode), newest.expert_sample)
        else:
            selector = stream.learner if side == "learner" else stream.expert
            try:
                q = selector.select(newest.name, newest.position)
            except SampleError:
                return False  # skipped (and counted) by the reward path; the last good one stays
        self._drawn_q[side] = np.array(q, dtype=np.float64)
        return True

    def _draw(
        self, model: CorrespondenceModel | None, stream: RewardStream | None, last: RewardOut | None
    ) -> None:
        if model is None or stream is None:
            return
        new = [self._configuration(side, stream, last) for side in SIDES]
        q_l, q_e = self._drawn_q["learner"], self._drawn_q["expert"]
        if q_l is None or q_e is None or not (any(new) or self._reset):
            return
        corr = model.correspondence
        # Scores are the solver's relaxed assignment at each pair, scaled so that the largest is 1:
        # already in [0, 1] (correspondence_markers.py clamps anyway).
        markers = correspondence_markers(
            model.learner.poses(q_l)[:, :3, 3],
            model.learner.edges,
            model.expert.poses(q_e)[:, :3, 3],
            model.expert.edges,
            np.array(corr.pairs, dtype=np.intp).reshape(-1, 2),
            np.array(corr.pair_scores, dtype=np.float64),
            frame_id=self._frame_id,
            stamp=self._node.get_clock().now().to_msg(),
            offset=self._offset,
            learner_names=model.learner.node_names,
            expert_names=model.expert.node_names,
            delete_all=self._reset,
        )
        self._pub.publish(markers)
        self._reset = False
