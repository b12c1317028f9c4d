# Parameters of the controller node (deepc_ros/nodes/controller_node.py), ROS 2
# --params-file format. Values are the core's defaults (deepc_ros/config.py: ControllerConfig,
# ReferenceConfig, OsqpConfig); tests/test_node_config.py checks that they agree.
# Changeable at run time: method, u_min, u_max. All others are read-only after start.
/**:
  ros__parameters:
    method: arx                   # arx | op | bl | iv
    schedule: ""                  # e.g. "arx,op,bl,iv": one method per closed-loop day
    ident_bag: ""                 # a recorded bag: Hankel data from its identification phase
    formulation: condensed        # condensed | lifted
    tini: 6
    tf: 48                        # horizon; must equal the plant's horizon
    lam: 100000.0                 # OP regularisation weight
    # eps_g: 0.03                 # BL relaxation; unset = eq. bleps (tini^2 * noise_variance)
    noise_variance: 0.0008333333333333335   # K^2, what eq. bleps uses (0.1^2 / 12)
    bl_reg: 1.0e-10
    u_min: 0.0                    # W
    u_max: 600.0                  # W
    u_hardware_max: 600.0         # W
    ident_steps: 720              # identification experiment, steps (>= 221 for tini 6, tf 48)
    excitation_seed: 1
    excitation_hold_min: 1
    excitation_hold_max: 6
    pinv_rtol: 1.0e-10
    reference:
      day_setpoint: 21.0          # degC
      night_setpoint: 18.0        # degC
      day_start_hour: 7.0
      day_end_hour: 19.0
    osqp:
      eps_abs: 1.0e-06
      eps_rel: 1.0e-06
      max_iter: 4000
      polish: false
      adaptive_rho: true
      scaling: 10
      sigma: 1.0e-06
      eps_dual_inf: 0.0001
    max_consecutive_fallbacks: 6
    safe_input: 300.0             # W
    temperature_min: -40.0        # degC: a measurement outside [min, max] is rejected and substituted
    temperature_max: 60.0         # degC
    max_gap_steps: 12             # skipped steps refilled from predictions; a longer gap restarts the history
    offset_free: false            # add d_k = y_k - yhat_{k|k-1} to the prediction (deepc_ros/offset.py)
    offset_filter: 0.1            # gain of that estimate, (0, 1]
    affine: false                 # constant column 1'g = 1 (DeePC) / constant term (ARX)
    bl_uncertainty_ambient: 0.0   # K at the last lead; > 0 makes BL robust (deepc_ros/robust.py)
    bl_uncertainty_solar: 0.0     # W/m2 at the last lead
    qos_depth: 1000
    ack_timeout: 60.0             # s on stop to wait for every subscriber (recorder) to acknowledge
    use_sim_time: true            # the plant publishes /clock
