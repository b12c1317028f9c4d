# Parameters of the plant node (deepc_ros/nodes/plant_node.py), ROS 2 --params-file format.
# Values are the core's defaults (deepc_ros/config.py: PlantConfig, WeatherConfig);
# tests/test_node_config.py checks that they agree.
/**:
  ros__parameters:
    # -- the building (PlantConfig) ------------------------------------------------------
    scenario: with_gains          # with_gains | without_gains (unmeasured internal gains on/off)
    seed: 0                       # disturbance and noise realisation
    noise_amplitude: 0.05         # K, uniform measurement noise +-a (variance a^2/3 is published)
    initial_input: 300.0          # W, equilibrium input at the start; held until a command arrives
    zone: zone                    # frame_id of the temperature messages
    size: 1.0                     # zone size factor: capacities and conductances x size (B / size)
    weather:
      ambient_mean: 0.0
      ambient_daily_amplitude: 3.5
      ambient_min_hour: 5.0
      ambient_slow_std: 1.5
      ambient_slow_corr_h: 24.0
      ambient_fast_std: 0.15
      solar_peak: 450.0
      sunrise_hour: 8.0
      sunset_hour: 16.5
      cloud_day_min: 0.55
      cloud_fast_std: 0.12
      cloud_fast_corr_h: 1.0
      gains_on: 1.0
      gains_off: 0.2
      gains_start_hour: 8.0
      gains_end_hour: 18.0
      gains_weekend: false
    # -- the run -------------------------------------------------------------------------
    # Total steps, identification included (720 + 4 days x 144). A longer run extends the
    # disturbance and noise realisation of a shorter one with the same seed.
    n_steps: 1296
    horizon: 48                   # forecast rows; must equal the controller's tf
    timing: lockstep              # lockstep | realtime
    seconds_per_step: 1.0         # realtime: wall seconds per 10-minute step
    command_timeout: 10.0         # lockstep: s to wait for heating_power before holding
    wait_for_controller: true     # wait before step 0 until the controller is matched
    # wait_for_nodes: [recorder]  # also wait until these nodes subscribe to every loop topic
    startup_timeout: 30.0         # s
    startup_delay: 0.5            # s after matching, for the remote ends of discovery
    ack_timeout: 60.0             # s at the end to wait for every subscriber (recorder) to acknowledge
    qos_depth: 1000
