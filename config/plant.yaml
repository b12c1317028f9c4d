# Parameters of the plant node (deepc_ros/nodes/plant_node.py), ROS 2 --params-file format.
#
# The building's fields are those of deepc_ros/config.py (PlantConfig, WeatherConfig), with the
# core's defaults. All parameters are read-only after start.
#
# Generated from PlantNodeParams (deepc_ros/ros/node_params.py) by
# `deepc-ros params --write config/`: edit the dataclass, not this file.
/**:
  ros__parameters:
    # -- PlantConfig: The simulated building (eq. buildEq-buildC) and its measurement noise.
    scenario: with_gains         # with_gains | without_gains (unmeasured internal gains on/off)
    seed: 0                      # disturbance and noise realisation
    noise_amplitude: 0.05        # uniform +-0.05 K on the zone temperature (paper, Sec. III)
    initial_input: 300.0         # W, the plant starts at the equilibrium for this input
    zone: zone                   # frame_id of the temperature messages
    # zone size relative to eq. buildEq (capacities and conductances x size)
    size: 1.0
    weather:  # disturbance profiles
      ambient_mean: 0.0          # degC, mean of the daily cosine
      ambient_daily_amplitude: 3.5  # degC, minimum at ambient_min_hour
      ambient_min_hour: 5.0      # h of the daily minimum
      ambient_slow_std: 1.5      # degC, AR(1) with correlation time ambient_slow_corr_h
      ambient_slow_corr_h: 24.0  # h
      ambient_fast_std: 0.15     # degC per sample (white)
      solar_peak: 450.0          # W/m2 at noon on a clear day
      sunrise_hour: 8.0          # h; solar is a half-sine between sunrise and sunset
      sunset_hour: 16.5          # h
      cloud_day_min: 0.55        # per-day cloudiness factor drawn in [cloud_day_min, 1]
      cloud_fast_std: 0.12       # fast AR(1) cloud process (factor clipped to [0, 1])
      cloud_fast_corr_h: 1.0     # h
      gains_on: 1.0              # internal gains in office hours (unit-less, as in the paper)
      gains_off: 0.2             # base load outside office hours: a constant bias
      gains_start_hour: 8.0      # h
      gains_end_hour: 18.0       # h
      gains_weekend: false       # office hours on Saturday and Sunday too
    # TMY3 (.csv) or EPW (.epw) file for ambient and solar (GHI); "" = generated
    weather_file: ""
    # day of the weather file at step 0, "MM-DD" or "YYYY-MM-DD" (year ignored)
    weather_start: 01-01
    # -- the node
    # Total steps, identification included (720 + 4 days x 144). A longer run extends the
    # disturbance and noise realisation of a shorter one with the same seed.
    n_steps: 1296
    horizon: 48                  # forecast rows; must equal the controller's tf
    timing: lockstep             # lockstep | realtime
    seconds_per_step: 1.0        # realtime: wall seconds per 10-minute step
    command_timeout: 10.0        # lockstep: s to wait for heating_power before holding
    # realtime: s after a step is published by which its command must arrive; a later one is
    # rejected as late and the step held; 0: the whole step (until the next tick)
    command_deadline: 0.0
    wait_for_controller: true    # wait before step 0 until the controller is matched
    # also wait until these nodes (e.g. [recorder]; /ns/name for one namespace) subscribe to
    # every loop topic
    # wait_for_nodes: []
    startup_timeout: 30.0        # s to wait for the controller and wait_for_nodes
    startup_delay: 0.5           # s after matching, for the remote ends of discovery
    # s at the end to wait for every subscriber (recorder) to acknowledge
    ack_timeout: 60.0
    qos_depth: 1000              # history depth of the loop's publishers and subscription
    # W; the heater's lowest power: a command below it is rejected, never applied
    actuator_min: 0.0
    # W; the heater's highest power: a command above it is rejected, never applied
    actuator_max: 600.0
    # the node (in the plant's namespace) whose commands are applied; empty: any publisher
    controller_name: controller
    # stop (exit 3) when another live node of this name publishes this plant's topics
    collision_check: true
