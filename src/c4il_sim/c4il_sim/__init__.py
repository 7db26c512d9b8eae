"""MuJoCo simulator node, demonstration recorder and bag player of C4IL.

Rooms, from the bottom up; each imports only those before it (tests/test_package_layout.py):
``errors`` and ``conventions`` (what every part shares), ``env/`` (the simulated robot),
``demonstrations/`` (bags and datasets), ``nodes/`` (the rclpy nodes), and the commands
``record`` (`c4il record`), ``dataset_cli`` (`c4il export-dataset`) and ``train_expert``
(`python -m c4il_sim.train_expert`). c4il_sim imports no other C4IL package but c4il_msgs.
"""
