"""Training in one process: every setting of a run (``config``, defined once in ``settings``), the
rewards (``rewards``; GWIL's in ``gw_reward`` and ``gw_relabel``), the in-process environment
(``sim_env``), PPO (``core``, with ``callbacks``, ``evaluation`` and the ``run_folder``) and the
named PPO sets (``ppo_sets``).

May import: errors, cli; c4il_matcher, c4il_sim.
"""
