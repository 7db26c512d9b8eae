"""Demonstrations as rosbag2 bags: write them, and read ours or any bag `ros2 bag record` wrote.

ROS-free (the pure-Python `rosbags` library only), so that the learner can load a demonstration
in-process and tests need no ROS graph.

Layout of a bag written here (the *demonstration format*):

- one topic of `sensor_msgs/msg/JointState` (default ``/expert/joint_states``), one message per
  environment sample: the sample after ``reset`` and the one after every step, so an episode of
  ``T`` steps has ``T + 1`` samples. Standard types only, so `ros2 bag play` works on any machine.
- the bag timestamp of a message equals its ``header.stamp``.
- episode boundaries, twice:
    1. in the bag's custom metadata (rosbag2 metadata version 9, ``custom_data``), key
       ``c4il.episodes``: a JSON list of ``{"index", "first", "length", "seed", "return",
       "terminated", "truncated"}``; plus the recording's provenance (``c4il.env_id``,
       ``c4il.seed``, ``c4il.policy``, ``c4il.policy_sha256``, ``c4il.dt``, ...).
    2. in every message's ``header.frame_id``: ``episode_<k>`` (k = 1, 2, ...). JointState's
       frame id names no TF frame (joint states live in joint space), so it is free to carry the
       episode, and unlike custom metadata it survives `ros2 bag play` -> `ros2 bag record`, a
       single-topic recording, or a `recorder_node` recording of the bag player's output.
  The reader uses (1) when it is present and consistent, else (2) (a new episode wherever k
  changes; ``episode_<k>/sample_<i>`` is accepted too), else it treats the whole topic as one
  episode.
- written to ``<out>.partial/<name>/`` (with a marker file ``RECORDING_IN_PROGRESS`` in
  ``<out>.partial/``) and renamed to ``<out>`` only after rosbags has closed the bag (the sqlite3
  writer commits and the MCAP writer writes its footer only at close): a recording that is
  killed leaves a ``.partial`` folder that the reader recognises and refuses, never a bag at
  ``<out>``.

This module is the public facade that the other packages import from (a thin one, on purpose: the
format's records are `c4il_sim.demonstrations.demonstration`, the rosbag2-faithful storage
`c4il_sim.demonstrations.rosbag2_storage`, writing `c4il_sim.demonstrations.writer` and reading
`c4il_sim.demonstrations.reader`); it documents the layout and gathers the public names
(``import X as X``: the explicit re-export of typed packages).
"""

from __future__ import annotations

from c4il_sim.demonstrations.demonstration import DEFAULT_TOPIC as DEFAULT_TOPIC
from c4il_sim.demonstrations.demonstration import FORMAT_VERSION as FORMAT_VERSION
from c4il_sim.demonstrations.demonstration import JOINT_STATE_TYPE as JOINT_STATE_TYPE
from c4il_sim.demonstrations.demonstration import PARTIAL_MARKER as PARTIAL_MARKER
from c4il_sim.demonstrations.demonstration import PARTIAL_SUFFIX as PARTIAL_SUFFIX
from c4il_sim.demonstrations.demonstration import BagError as BagError
from c4il_sim.demonstrations.demonstration import Demonstration as Demonstration
from c4il_sim.demonstrations.demonstration import Episode as Episode
from c4il_sim.demonstrations.demonstration import EpisodeSource as EpisodeSource
from c4il_sim.demonstrations.demonstration import RecordingInfo as RecordingInfo
from c4il_sim.demonstrations.reader import read_demonstration as read_demonstration
from c4il_sim.demonstrations.rosbag2_storage import OFFERED_QOS as OFFERED_QOS
from c4il_sim.demonstrations.rosbag2_storage import ROS_DISTRO as ROS_DISTRO
from c4il_sim.demonstrations.rosbag2_storage import STORAGES as STORAGES
from c4il_sim.demonstrations.rosbag2_storage import Storage as Storage
from c4il_sim.demonstrations.writer import DemonstrationWriter as DemonstrationWriter
from c4il_sim.demonstrations.writer import partial_path as partial_path
