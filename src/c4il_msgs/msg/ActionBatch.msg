# Actions for a sim_node that steps several environments (num_envs > 1, or batch:=true): one row per
# environment it answers. In lock-step mode each row is applied only if it answers the step its
# environment is at (see Action.msg); the others are refused one by one.

# stamp: when the learner sent the actions.
std_msgs/Header header

# Per row: the environment, and the episode and step of the StepResultBatch row the policy saw.
uint32[] env_index
uint64[] episode_id
uint64[] step_id

# Row-major: row k's action is data[k * action_dim : (k + 1) * action_dim].
uint32 action_dim
float64[] data
