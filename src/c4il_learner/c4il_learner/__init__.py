"""PPO learner node, experiments and the c4il command line of C4IL.

Rooms, from the bottom up; each imports only those before it (tests/test_package_layout.py):
``errors``; ``cli`` (the `c4il` dispatcher: it names each command by module and imports it only
when it runs, so it imports nothing, and a Ray worker may call it); ``training/`` (PPO in one
process); ``ros/`` (the learner's side of the node graph); ``experiments/`` (many runs, their
results and figures); ``graph/`` (starting the node graph); ``deployment/`` (a trained policy on a
robot); ``commands/`` (the `c4il` commands). c4il_learner may import c4il_matcher and c4il_sim.
"""
