# The correspondence reward for one learner state, published by matcher_node (Eq. 3.6 - 3.8).

# stamp: copied from the learner JointState the reward was computed from.
std_msgs/Header header

# Episode and step of that learner state (from the learner's StepResult with the same stamp);
# both 0 when the learner publishes only joint states (a real robot).
uint64 episode_id
uint64 step_id

# r = exp(-distance / tau), in (0, 1].
float64 reward

# The correspondence distance d_C = tr(M* B^T), >= 0.
float64 distance

# Which expert sample it was compared with: the expert's episode and sample index (time and
# nearest alignment) or its arrival count (latest alignment).
uint64 expert_episode
uint64 expert_sample
