# What the plant applied over one step, published once per step on `applied_input`: after the
# step's command was taken (or the plant stopped waiting for it), before the next step's /clock.
# The plant's own record of held steps, which the bag tools read instead of inferring them.

# stamp: the step's simulated time, step * 600 s; frame_id: the zone.
std_msgs/Header header

# The step index k.
uint64 step

# The heating power the plant integrated over step k, W: the command's, or the last input held.
float64 power_w

# True if no timely command for step k was applied: the plant held its last input.
bool held

# Why: the controller's command was applied, none came in time (lockstep: within
# command_timeout; realtime: before the next tick), or (realtime) the step's command came after
# command_deadline and was rejected as late.
string reason
string REASON_COMMAND = "command"
string REASON_NO_COMMAND = "no_command"
string REASON_PAST_DEADLINE = "past_deadline"
