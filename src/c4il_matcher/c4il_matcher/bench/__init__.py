"""Benchmarks: the correspondence core's timings (``timings``, `c4il bench`), matcher_node over DDS
(``over_dds``, `c4il bench-node`) and the correspondence's accuracy on real robots
(``correspondence``, `c4il bench-correspondence`, with its pair sets and scoring in ``truth`` and
its report in ``report``).

May import: errors, body, matching, reward, stream, node; c4il_sim, c4il_msgs.
"""
