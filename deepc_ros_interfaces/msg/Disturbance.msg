# The measured disturbance at one step: what the plant publishes on `disturbance`. The
# internal gains (the third disturbance of the building model) are unobserved and not part
# of it.

# stamp: the step's simulated time, step * 600 s.
std_msgs/Header header

# The step index k.
uint64 step

# Ambient (outdoor) air temperature at step k, degC.
float64 ambient_degc

# Solar radiation at step k, W/m2.
float64 solar_w_m2
