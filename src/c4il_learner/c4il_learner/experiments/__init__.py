"""Experiments: many (reward mode, seed) runs (``runner``, on Ray with ``ray_backend``), the named
experiments (``kinds``), what their runs hold (``results``), the report and its plots
(``report``, ``plots``), the yardstick of a transfer between bodies (``target_speed``), the gait
figure (``gait``) and the thesis' correspondence figures (``figures``).

May import: errors, cli, training, ros; c4il_matcher, c4il_sim.
"""
