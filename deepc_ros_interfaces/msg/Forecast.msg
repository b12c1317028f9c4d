# The disturbance forecast the plant publishes at step k, for the controller's horizon:
# one row per step from first_step on (ambient_degc and solar_w_m2 have the same length).

# stamp: the simulated time of the step it is published at, k * 600 s.
std_msgs/Header header

# The step that ambient_degc[0] and solar_w_m2[0] belong to.
uint64 first_step

# Time between consecutive values, in s (600: one step).
float64 step_s

# Forecast ambient (outdoor) air temperature per step, degC.
float64[] ambient_degc

# Forecast solar radiation per step, W/m2.
float64[] solar_w_m2
