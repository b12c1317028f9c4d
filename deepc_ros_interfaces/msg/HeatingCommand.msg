# The heating power the controller commands for one 10-minute step of the closed loop.

# stamp: the step's simulated time, step * 600 s (the time of the measurement it answers);
# frame_id: the zone the command is for.
std_msgs/Header header

# The step index k (0 = the first step of the run).
uint64 step

# Heating power to apply over step k, in W (inside the controller's [u_min, u_max]).
float64 power_w
