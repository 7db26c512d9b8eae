"""The `c4il` commands of this package, one module each: ``train``, ``experiment``, ``demo``,
``soak``, ``bench_graph`` and ``score_reward``. `c4il_learner.cli` finds them by name.

May import: errors, cli, training, ros, experiments, graph, deployment; c4il_matcher, c4il_sim.
"""
