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
