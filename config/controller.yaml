# Parameters of the controller node (deepc_ros/nodes/controller_node.py).
#
# ROS 2 --params-file format. The controller's fields are those of deepc_ros/config.py
# (ControllerConfig, ReferenceConfig, OsqpConfig), with the core's defaults.
# Changeable at run time: method, u_min, u_max and the methods' own parameters (reg_lam,
# reg_lam_cv, reg_cv_folds, reg_cv_rule, gddpc_beta2, gddpc_beta3). All others are read-only
# after start.
#
# Generated from ControllerNodeParams (deepc_ros/ros/node_params.py) by
# `deepc-ros params --write config/`: edit the dataclass, not this file.
/**:
  ros__parameters:
    # -- ControllerConfig: The four predictive controllers and their identification experiment.
    # a name of the method table (`deepc-ros methods` lists them); changeable at run time
    method: arx
    # condensed | lifted (g as a decision variable, as the paper writes it)
    formulation: condensed
    tini: 6                      # initialisation length, steps (1 h)
    tf: 48                       # prediction horizon, steps (8 h); must equal the plant's horizon
    lam: 100000.0                # OP regularisation weight (paper, Sec. III)
    # eps_g:                     # BL relaxation; None derives eq. bleps from tini and the noise
    noise_variance: 0.0008333333333333335  # measurement-noise variance that eq. bleps uses
    bl_reg: 1.0e-10              # the paper's small quadratic cost on g, kappa, u_bar, K
    # regularized DeePC's weight lambda on ||g||^2 (eq. deepc), finite > 0 (the best of the
    # sweep in docs/tuning/report.md); changeable at run time
    reg_lam: 1.0
    # regularized DeePC: lambda by k-fold cross-validation of the multi-step prediction error
    # on the identification data (reg_lam is then unused); changeable at run time
    reg_lam_cv: false
    reg_cv_folds: 5              # folds of that cross-validation, >= 2; changeable at run time
    # how the cross-validation picks lambda: "1se" (the largest within one standard error of
    # the smallest error) or "min" (the smallest error); changeable at run time
    reg_cv_rule: 1se
    # gamma-DDPC's weight on ||gamma_2||^2, finite >= 0 (0: the SPC plan; it pulls the input
    # toward the data's mean input given p: one day's RMSE 0.20 K at 1e-3, 0.76 K at 1);
    # changeable at run time
    gddpc_beta2: 0.001
    # gamma-DDPC's weight on ||gamma_3||^2, finite > 0; unset: gamma_3 = 0; changeable at run
    # time
    # gddpc_beta3:
    u_min: 0.0                   # W; changeable at run time
    u_max: 600.0                 # W; changeable at run time
    u_hardware_max: 600.0        # W, the heater's range [0, u_hardware_max]
    ident_steps: 720             # identification experiment, steps (>= 221 for tini 6, tf 48)
    excitation_seed: 1           # seed of the excitation signal
    excitation_hold_min: 1       # steps an excitation level is held, at least
    excitation_hold_max: 6       # steps, at most
    pinv_rtol: 1.0e-10           # relative cut-off of the pseudo-inverses
    reference:  # day/night set-point schedule
      day_setpoint: 21.0         # degC
      night_setpoint: 18.0       # degC
      day_start_hour: 7.0        # h, day set-point from this hour
      day_end_hour: 19.0         # h, night set-point from this hour
    osqp:  # OSQP settings
      eps_abs: 1.0e-06           # absolute tolerance
      eps_rel: 1.0e-06           # relative tolerance
      max_iter: 4000             # iterations per solve
      polish: false              # OSQP 1.1 prints to stdout from polishing even with verbose off
      adaptive_rho: true         # OSQP's step-size adaptation
      scaling: 10                # Ruiz equilibration iterations
      # OSQP's proximal regularisation of x; the lifted BL needs 1e-3 to converge
      sigma: 1.0e-06
      # the lifted BL (cost 1e-10 on most variables) needs ~0 against false alarms
      eps_dual_inf: 0.0001
    max_consecutive_fallbacks: 6  # failed solves in a row before safe_input is applied
    safe_input: 300.0            # W, held when the controller cannot act
    temperature_min: -40.0       # degC
    temperature_max: 60.0        # degC
    ambient_min: -60.0           # degC
    ambient_max: 60.0            # degC
    solar_min: 0.0               # W/m2
    solar_max: 1500.0            # W/m2 (above the solar constant at ground level)
    # skipped steps refilled from predictions; a longer gap restarts the history
    max_gap_steps: 12
    # add the disturbance estimate d_k = y_k - yhat_{k|k-1} to the prediction
    offset_free: false
    # gain of that estimate: d_k = d_{k-1} + offset_filter (e_k - d_{k-1})
    offset_filter: 0.1
    # constant column in the data: 1'g = 1 (DeePC), a constant term (ARX)
    affine: false
    bl_uncertainty_ambient: 0.0  # K
    bl_uncertainty_solar: 0.0    # W/m2
    # -- the node
    schedule: ""                 # e.g. "arx,op,bl,iv": one method per closed-loop day
    ident_bag: ""                # a recorded bag: Hankel data from its identification phase
    qos_depth: 1000              # history depth of publishers and subscriptions
    ack_timeout: 60.0            # s on stop to wait for every subscriber (recorder) to acknowledge
    # stop (exit 3) when another live node of this name publishes this controller's topics
    collision_check: true
    # the node (in the controller's namespace) whose /clock, measurements and forecasts are
    # used, or several comma-separated (a gateway that relays the plant's measurements);
    # empty: any publisher
    plant_name: plant
    # s a step waits, after its /clock, for a valid sample of its plant before substituting
    # (keep it below the plant's command_timeout)
    sample_timeout: 2.0
    # configure and activate at start; false: a managed node that waits unconfigured for its
    # lifecycle transitions (`deepc-ros lifecycle /controller configure`)
    autostart: true
    use_sim_time: true           # the plant publishes /clock
