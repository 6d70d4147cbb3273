# Offline planner configuration (road2track plan --config FILE). The values are the paper's
# (Table "Weight settings", the state/input bounds, x_init, Np = 90, Ts = 0.1 s) and VW e-Golf
# vehicle parameters; every key is optional. See mpc_planner_node.config for the meaning.
vehicle:
  m_kg: 1615.0
  izz_kgm2: 2500.0
  lf_m: 1.05
  lr_m: 1.58
  cf_npr: 90000.0
  cr_npr: 90000.0
track:
  length_x_m: 175.0
  width_y_m: 70.0
  margin_m: 1.0
weights:
  ax: 300.0
  ay: 500.0
  x: 0.05
  y: 0.25
  ddelta: 0.2
  dax: 0.2
bounds:
  vx_min_mps: 1.0
  vx_max_mps: 11.1
  delta_max_deg: 20.0
  ax_min_mps2: -4.1
  ax_max_mps2: 2.5
  ddelta_max_degps: 14.4
  dax_min_mps3: -4.1
  dax_max_mps3: 2.3
mpc:
  ts_s: 0.1
  horizon: 90
  substeps: 10                # RK4 sub-steps of the simulated car the plan is driven with
  prediction_substeps: null   # of the MPC prediction; null: the fewest stable at the speed floor (6)
  x_init:
  - 15.0
  - 65.0
  - 2.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
standstill:
  enabled: true
  speed_threshold_mps: 0.3
  min_duration_s: 1.0
  phase_ax_mps2: 0.2
  min_rate_mps2: 0.5
  default_decel_mps2: 1.5
  default_accel_mps2: 1.0
reference:
  lowpass: equiripple         # or butterworth (the 0.107 Hz reading), or none
  drift_highpass_hz: 0.02     # removes tilt/grade offsets below the MS band; 0 keeps them
  dose_match: true            # scale ax, ay so the plan's running MSDV follows the road's
  dose_gain_max: 1.5
  dose_warmup_s: 20.0
  dose_horizon_s: 60.0        # the plan's running dose meets the road's this far ahead
  dose_memory_s: 60.0         # window of the planner's delivered share of the asked dose
  dose_bands: false           # true: match per octave band too (experimental, see the README)
solver:
  method: rti
  qp_solver: hpipm
  compile: true
  cache_dir: ~/.cache/road2track
  init_iterations: 15
  tighten_m: 0.1
  tighten_mps: 0.02
  norm4_cap: 0.99
  ipopt_max_iter: 200
  ipopt_fallback: false
  terminal_radius_m: null     # null: 1.25 x (lf + lr) / tan(delta_max)
  terminal_weight: 3000.0
