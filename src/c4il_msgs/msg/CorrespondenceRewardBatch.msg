# The correspondence rewards of one c4il_msgs/StepResultBatch, published by matcher_node: one row
# per learner row it scored (CorrespondenceReward.msg says what each field means).

# stamp: copied from the StepResultBatch the rewards were computed from.
std_msgs/Header header

# Per row: the learner's environment, its episode and step, the reward r in (0, 1], the
# distance >= 0, and the expert sample it was compared with.
uint32[] env_index
uint64[] episode_id
uint64[] step_id
float64[] reward
float64[] distance
uint64[] expert_episode
uint64[] expert_sample
