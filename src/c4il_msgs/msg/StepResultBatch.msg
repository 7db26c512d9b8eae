# The results of a vector step of sim_node's environments (num_envs > 1, or batch:=true), or of a
# reset of one of them, in one message: one row per result. A row is what a StepResult holds, with
# the environment's index and its joint state, so that the matcher needs this message alone.
# An environment that ended its episode and started the next (auto_reset) has two rows, in order:
# the last step of the episode that ended, then step 0 of the new one.

# stamp: when the step was taken (strictly increasing); joint_states, for environment 0, carries
# the same stamp when environment 0 has a row here.
std_msgs/Header header

# How many environments the simulator steps (a row's env_index is below it).
uint32 num_envs

# Per row: the environment, and its StepResult's fields (see StepResult.msg).
uint32[] env_index
uint64[] episode_id
uint64[] step_id
uint64[] episode_index
float64[] reward
bool[] terminated
bool[] truncated

# Row-major arrays: row k's observation is observation[k * observation_dim : (k + 1) * observation_dim],
# and likewise state (MuJoCo qpos then qvel), position and velocity (one per joint name).
uint32 observation_dim
float64[] observation
uint32 state_dim
float64[] state
# The joints of every environment's body (one model), as in sensor_msgs/JointState.
string[] joint_names
float64[] position
float64[] velocity
