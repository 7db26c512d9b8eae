"""matcher_node's QoS profiles.

The joint-state subscriptions and the reward and markers publishers are retunable the ROS way
(c4il_sim's ``retunable_publisher`` / ``retunable_subscription``: history, depth and reliability as
read-only parameters ``qos_overrides.<topic>.<publisher|subscription>.<policy>`` on top of these
defaults; a value rclpy refuses fails the start, naming the topic). Protocol topics keep a fixed
profile (the lock-step StepResult subscription, the latched topics).
"""

from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from c4il_sim.nodes.runtime import STEP_QOS

#: Lock-step traffic: nothing may be lost (c4il_sim's profile, which every node uses).
RELIABLE_QOS = STEP_QOS
# A visualisation stream: only the newest array matters.
MARKERS_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
