"""Demonstrations, ROS-free: what one is (``demonstration``), read from and written to rosbag2 bags
(``reader``, ``writer``, ``rosbag2_storage``; ``bags`` for both) and LeRobot datasets
(``lerobot_dataset``), which sample to replay when (``playback``) and a live stream recorded
(``recorder``).

May import: errors, conventions, env.
"""
