# The correspondence between the learner's and the expert's embodiment graphs, published latched
# (transient local) by matcher_node once it is solved.

# stamp: when it was solved.
std_msgs/Header header

# Node (joint) names of each graph, in graph order.
string[] learner_nodes
string[] expert_nodes

# The pairs of M*: every node of both graphs appears in at least one pair.
NodePair[] pairs

# The soft assignment before discretisation, row-major, len(learner_nodes) x len(expert_nodes).
float64[] scores

# The solver used (for example "spectral") and the time it took to solve, in seconds.
string solver
float64 solve_seconds

# Each body's frame as the correspondence saw it: A, row-major 3 x 3, whose rows are the body's
# forward, left and up in its description's base frame; and the cue of each axis, as
# "up=legs forward=mirror plane front=knees" ("file" where the description's axis was kept,
# "named" where learner_axes / expert_axes named the axes).
float64[9] learner_frame
string learner_frame_cues
float64[9] expert_frame
string expert_frame_cues
