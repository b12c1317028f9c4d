# Offline study configuration (deepc-ros study --config config/study.yaml).
# Every key is optional; the values below are the defaults (the paper's settings).
# Unknown keys or wrong types are rejected with the key's name.
days: 7.0               # closed-loop days per scenario and method
seed: 0                 # weather variation and measurement noise
methods: [arx, op, bl, iv]
scenarios: [with_gains, without_gains]
settle_hours: 3.0       # first hours of control excluded from the KPIs (paper: 3 h)
oracle: false           # also run the true-model MPC (deepc_ros/sim/oracle.py): the lower bound
plant:
  noise_amplitude: 0.05 # uniform +-0.05 K on the measured zone temperature
  initial_input: 300.0  # W; the plant starts at the equilibrium for this input
controller:
  formulation: condensed  # or lifted: g as a decision variable, exactly as the paper writes it
  tini: 6               # initialisation length (1 h)
  tf: 48                # prediction horizon (8 h)
  lam: 100000.0         # OP regularisation weight
  eps_g: null           # BL relaxation; null derives eq. bleps: Tini^2 * noise variance = 0.03
  bl_reg: 1.0e-10       # the paper's small quadratic cost on g, kappa, u_bar, K
  u_min: 0.0            # W
  u_max: 600.0          # W
  ident_steps: 720      # identification samples (5 days)
  excitation_seed: 1
  reference:
    day_setpoint: 21.0
    night_setpoint: 18.0
    day_start_hour: 7.0
    day_end_hour: 19.0
