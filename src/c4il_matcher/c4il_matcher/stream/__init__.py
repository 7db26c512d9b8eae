"""Streams of joint states in, rewards out, ROS-free: the matcher's per-sample logic
(``reward_stream``), a stream per environment of a simulator's batches (``batch_rewards``), joints
taken out of samples by name (``joint_samples``) and the stream's alignments (``alignment``).

May import: errors, body, matching, reward; c4il_sim.
"""
