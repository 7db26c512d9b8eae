"""The correspondence between two embodiment graphs: the affinities and factorised products
(``affinity``), the solvers, Hungarian and the bidirectional rule (``solvers``), the tie rule
(``ties``), one correspondence solved from two graphs (``correspond``), and the parameters of
the correspondence and the reward (``params``) with their named presets (``presets``).

May import: errors, body.
"""
