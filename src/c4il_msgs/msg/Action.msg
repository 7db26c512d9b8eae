# An action for sim_node. In lock-step mode the simulator applies it only if it answers the step
# it is at, so that a late or duplicated action never advances the wrong step.

# stamp: when the learner sent the action.
std_msgs/Header header

# The episode and step this action answers: the episode_id and step_id of the StepResult the
# policy saw when it chose the action.
uint64 episode_id
uint64 step_id

# The action, in the environment's action space (its length is the action dimension).
float64[] data
