"""A trained policy on a robot: exported to ONNX (``policy_export``, `c4il export-policy`), run on
joint states by name (``deployed_policy``, ROS-free) and driving ros2_control (``policy_node``).

May import: errors, cli, training, ros, experiments, graph; c4il_matcher, c4il_sim.
"""
