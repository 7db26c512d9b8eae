"""A robot's body: its description (URDF, MJCF) read into a kinematic tree (``descriptions``),
forward kinematics (``kinematics``), the SE(3) metric (``se3``), the embodiment graph and its base
(``graph``, and ``graph_arrays``, what the solvers see of it), the body's own frame
(``body_frame``), the shipped robots (``robots``, descriptions in ``c4il_matcher/robots/``) and the
same robot described differently (``robot_variants``).

May import: errors.
"""
