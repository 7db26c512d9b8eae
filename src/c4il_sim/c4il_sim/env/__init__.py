"""The simulated robot, ROS-free: one MuJoCo Gymnasium environment with its episode bookkeeping
(``core``), n of them stepped in lock-step (``batch``), the environments supported (``ids``), what
each observes (``observation_layout``) and a saved policy as a plain callable (``policy``).

May import: errors, conventions.
"""
