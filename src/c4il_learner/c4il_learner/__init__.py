"""PPO learner node, experiments and the c4il command line of C4IL."""
