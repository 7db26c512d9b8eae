"""The reward of a learner's configuration against an expert's: the common frame (``common_frame``),
d_C and r = exp(-d) (``model``, ``CorrespondenceModel``) with its per-step hot path (``fast_path``),
the motion reward in Froude units (``motion``), the expert's motion on the learner's clock
(``motion_expert``) and which demonstration sample each learner step meets (``expert_alignment``).

May import: errors, body, matching; c4il_sim.
"""
