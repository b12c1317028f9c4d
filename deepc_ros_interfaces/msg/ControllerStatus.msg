# What the controller did at one step, published after its command. The counters are running
# totals since the node started; the planned trajectories are on their own topics (Plan).

# stamp: the step's simulated time, step * 600 s; frame_id: the zone.
std_msgs/Header header

# The step index k.
uint64 step

# identification (excitation while the Hankel data are collected), warmup (a controller built
# from recorded data, before Tini steps of history exist) or control.
string phase
string PHASE_IDENTIFICATION = "identification"
string PHASE_WARMUP = "warmup"
string PHASE_CONTROL = "control"

# The method in force at step k, a name of the method table (arx, op, bl, iv).
string method

# The command published for step k, W.
float64 u_w

# The input bounds in force at step k, W (u_min, u_max: changeable at run time). u_w lies inside
# them.
float64 u_min_w
float64 u_max_w

# The set-point in force at step k, degC.
float64 reference_degc

# Wall-clock time of the step's QP update and solve, ms (0 when no QP was solved).
float64 solve_ms

# OSQP's status text for the step's solve (empty when no QP was solved).
string osqp_status

# OSQP iterations of the step's solve.
uint32 iterations

# This step: the QP solve did not succeed and the controller fell back on its previous plan
# (shifted) or, past the fallback limit, on safe_input.
bool fallback

# This step: the command is the configured safe_input.
bool safe_input

# This step's guard flags: the measurement was substituted by the one-step prediction, the
# forecast by the last valid one shifted, the history was restarted.
bool substituted
bool forecast_substituted
bool restarted

# This step: steps skipped since the previous step that ran, and how many of them were
# refilled into the history.
uint64 skipped
uint64 filled

# Running totals.
# Steps whose QP was not solved.
uint64 fallbacks
# Fallbacks in a row up to this step.
uint64 consecutive_fallbacks
# Steps that raised an error (no command was sent for them).
uint64 failed_steps
# Messages not used as they came: the sum of the five reasons below and foreign.
uint64 bad_messages
# Temperatures not finite, outside the physical range, or stamped off the 600 s grid.
uint64 rejected_temperatures
# Forecasts of the wrong length or layout, not finite, or without a step.
uint64 rejected_forecasts
# A second message for a step already received.
uint64 duplicates
# Messages for a step already run or abandoned.
uint64 out_of_order
# Messages that arrived after the plant's /clock of a later step.
uint64 stale
# Steps never run between two that were.
uint64 skipped_steps
# /clock went backwards (the plant restarted).
uint64 time_jumps
# Measurements made up (the one-step prediction).
uint64 substituted_temperatures
# Forecasts made up (the last valid one, shifted).
uint64 substituted_forecasts
# Skipped steps refilled into the history.
uint64 filled_steps
# The history (and an unfinished identification) started over.
uint64 history_restarts
# Steps that applied safe_input (fallback limit, or a guard).
uint64 safe_inputs
# Commands that were not finite, replaced by safe_input.
uint64 nonfinite_commands
# Messages lost before their callback ran (gaps in each publisher's sequence numbers on the
# subscribed topics: /clock, zone_temperature, forecast).
uint64 lost_messages
# /clock, measurements and forecasts from a publisher other than the paired plant (the node
# plant_name of the controller's namespace): never used.
uint64 foreign
# Steps run at their deadline (sample_timeout after their /clock) without a valid measurement
# or forecast from the plant: the missing sample was substituted.
uint64 timed_out
