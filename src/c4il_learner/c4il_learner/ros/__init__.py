"""The learner's side of the node graph: the lock-step link to a simulator (``sim_link``; of n
environments, ``sim_batch_link``), the graph as a Gymnasium env and SB3 VecEnv (``ros_env``),
``learner_node``, and the whole graph in one process (``composed``, `composed_graph`).

May import: errors, cli, training; c4il_matcher, c4il_sim, c4il_msgs.
"""
