# The simulated building and its disturbance profiles (deepc_ros/building.py).
# The paper (Koch and Jones) does not publish its profiles; these are designed for
# "cold, moderately sunny days with low internal gains" and are deterministic for a seed.
#
# Model: eq. buildEq-buildC, 3rd order (zone air, internal wall, external wall), 10-minute step.
# Steady-state gains on the zone temperature (C (I-A)^-1 [B E]):
#   heating 0.0546 K/W, ambient 0.792 K/K, solar 0.0312 K per W/m2, internal gains 1.51 K/unit
# so 600 W lift the zone by about 33 K over ambient at steady state: the reference
# (21 degC by day, 18 degC by night) is trackable inside [0, 600] W for ambient -6..+6 degC.
#
# Step 0 is Monday 00:00. Disturbances w = [ambient degC, solar W/m2, internal gains (-)].
# Only ambient and solar are measured and forecast (perfectly); the internal gains are the
# paper's unobserved, biased input noise and never reach a controller.
plant:
  weather:
    # Ambient: mean - amplitude * cos(2 pi (h - min_hour) / 24) + slow AR(1) + fast white noise
    ambient_mean: 0.0           # degC
    ambient_daily_amplitude: 3.5  # degC, minimum at ambient_min_hour
    ambient_min_hour: 5.0
    ambient_slow_std: 1.5       # degC, AR(1) with correlation time ambient_slow_corr_h
    ambient_slow_corr_h: 24.0
    ambient_fast_std: 0.15      # degC per sample
    # Solar: half-sine between sunrise and sunset, times a per-day cloudiness in
    # [cloud_day_min, 1] plus a fast AR(1) cloud process, clipped to [0, 1]
    solar_peak: 450.0           # W/m2 on a clear day
    sunrise_hour: 8.0
    sunset_hour: 16.5
    cloud_day_min: 0.55
    cloud_fast_std: 0.12
    cloud_fast_corr_h: 1.0
    # Internal gains: office on/off pattern, weekdays only by default (unit-less, as in the paper)
    gains_on: 1.0
    gains_off: 0.2              # base load outside office hours: a constant bias
    gains_start_hour: 8.0
    gains_end_hour: 18.0
    gains_weekend: false
