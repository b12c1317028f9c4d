# A trajectory the controller planned at one step: the predicted zone temperature (planned
# output, degC, steps k+1 .. k+tf) or the planned heating power (planned input, W, steps
# k .. k+tf-1). Empty values outside closed-loop control.

# stamp: the simulated time of the step that planned it, k * 600 s; frame_id: the zone.
std_msgs/Header header

# The step that values[0] belongs to.
uint64 first_step

# Time between consecutive values, in s (600: one step).
float64 step_s

# One value per step from first_step on: degC for the planned output, W for the planned input.
float64[] values
