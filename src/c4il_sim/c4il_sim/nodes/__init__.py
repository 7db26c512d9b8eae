"""The rclpy nodes of c4il_sim, thin over the rooms below: ``sim_node`` (its parameters in
``sim_config``, its batch messages in ``batch_messages``), ``bag_player_node`` and
``recorder_node``; and ``runtime``, what every C4IL node shares with rclpy (QoS, executors,
signals, retunable endpoints).

May import: errors, conventions, env, demonstrations; c4il_msgs.
"""
