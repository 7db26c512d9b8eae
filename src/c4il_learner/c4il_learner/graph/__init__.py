"""Starting the node graph: its command lines (``commands``), processes started and stopped as a
launch file would (``launch``) and one training run through it (``runner``).

May import: errors, cli, training, ros, experiments; c4il_matcher, c4il_sim.
"""
