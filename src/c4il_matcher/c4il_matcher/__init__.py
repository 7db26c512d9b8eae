"""Embodiment graphs, structured-graph correspondence and the correspondence reward node of C4IL.

The rooms follow the method, from the bottom up; each imports only those before it
(tests/test_package_layout.py): ``errors``; ``body/`` (robot description -> kinematic tree ->
embodiment graph); ``matching/`` (affinity, solvers, the correspondence); ``reward/`` (the
distance between matched poses, and the motion reward); ``stream/`` (joint states in, rewards
out); ``node/`` (matcher_node); ``bench/`` (timings and accuracy); ``plot`` (drawing a
correspondence) and ``cli_match`` (`c4il match`). c4il_matcher may import c4il_sim, never back.
"""
