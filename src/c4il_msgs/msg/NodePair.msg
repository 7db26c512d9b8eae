# One matched pair of the bidirectional correspondence M*.

# Indices into Correspondence.learner_nodes and Correspondence.expert_nodes.
uint32 learner_index
uint32 expert_index

# The spectral score of the pair (the entry of the normalised leading eigenvector), >= 0.
float64 score
