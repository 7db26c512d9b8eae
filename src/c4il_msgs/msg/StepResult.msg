# The outcome of one environment step, published by sim_node after every step (and after a reset,
# with step_id 0), so that a learner can tie what it sees to the action that caused it.

# stamp: when the step was taken; the JointState published for the same step carries the same stamp.
std_msgs/Header header

# Episode counter of this simulator, starting at 1 and increasing at every reset.
uint64 episode_id

# Step index inside the episode: 0 after a reset, t after the t-th action of the episode.
uint64 step_id

# The environment's observation after this step (Gymnasium's obs, as float64).
float64[] observation

# The environment's own reward for this step (0 after a reset).
float64 reward

# Gymnasium's end flags: terminated (a terminal state, e.g. the pendulum fell) and truncated
# (a time limit or a reset forced by a diverging simulation).
bool terminated
bool truncated

# The learner's episode count that expert alignment cycles by: 0 for an episode started by a reset
# with a seed, one more for every episode started without (c4il_sim.conventions.next_episode_index).
uint64 episode_index

# The simulator's full physical state after this step (MuJoCo qpos, then qvel), so that a
# restarted simulator can be put back exactly here (c4il_msgs/srv/Reset with a state).
float64[] state
