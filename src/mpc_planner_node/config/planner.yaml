# Offline planner configuration (road2track plan --config FILE). The values are the paper's
# (Table "Weight settings", the state/input bounds, x_init, Np = 90, Ts = 0.1 s) and VW e-Golf
# vehicle parameters; every key is optional. See mpc_planner_node.config for the meaning.
# Generated from the rows of mpc_planner_node.config_rows by scripts/gen_params.py: change
# a row, not this file, and run it again.
vehicle:
  # bicycle model: m [kg] (default VW e-Golf)
  #   range 1 to 1000000
  m_kg: 1615.0
  # bicycle model: izz [kgm2] (default VW e-Golf)
  #   range 1 to 100000000
  izz_kgm2: 2500.0
  # bicycle model: lf [m] (default VW e-Golf)
  #   range 0.01 to 100
  lf_m: 1.05
  # bicycle model: lr [m] (default VW e-Golf)
  #   range 0.01 to 100
  lr_m: 1.58
  # bicycle model: cf [npr] (default VW e-Golf)
  #   range 1 to 100000000
  cf_npr: 90000.0
  # bicycle model: cr [npr] (default VW e-Golf)
  #   range 1 to 100000000
  cr_npr: 90000.0
track:
  # extent along X of the rectangle [m] (the paper: 175); or give area: FILE (GeoJSON or YAML
  # polygon, relative to this file)
  #   range > 0
  length_x_m: 175.0
  # extent along Y of the rectangle [m] (the paper: 70)
  #   range > 0
  width_y_m: 70.0
  # every plan point keeps at least this distance from the edges [m]
  #   range >= 0
  margin_m: 1.0
weights:
  # constant part w_c,ax of the adaptive a_x tracking weight
  #   range >= 0
  ax: 300.0
  # constant part w_c,ay of the adaptive a_y tracking weight
  #   range >= 0
  ay: 500.0
  # constant part w_c,X of the adaptive X position weight
  #   range >= 0
  x: 0.05
  # constant part w_c,Y of the adaptive Y position weight
  #   range >= 0
  y: 0.25
  # weight of the squared steering rate [per (rad/s)^2]
  #   range > 0
  ddelta: 0.2
  # weight of the squared jerk [per (m/s^3)^2]
  #   range > 0
  dax: 0.2
bounds:
  # speed floor [m/s] (0 < vx_min_mps < vx_max_mps)
  vx_min_mps: 1.0
  # speed limit [m/s]
  vx_max_mps: 11.1
  # steering angle limit, either way [deg] (0 to 60, both open)
  delta_max_deg: 20.0
  # longitudinal acceleration limit, braking [m/s^2] (< 0)
  ax_min_mps2: -4.1
  # longitudinal acceleration limit, accelerating [m/s^2] (> 0)
  ax_max_mps2: 2.5
  # steering rate limit, either way [deg/s] (> 0)
  ddelta_max_degps: 14.4
  # jerk limit, decreasing a_x [m/s^3] (< 0)
  dax_min_mps3: -4.1
  # jerk limit, increasing a_x [m/s^3] (> 0)
  dax_max_mps3: 2.3
mpc:
  # MPC sampling time and plan time step [s] (the paper: 0.1)
  #   range 0.005 to 1
  ts_s: 0.1
  # prediction horizon Np [steps of ts_s] (the paper: 90; the QP grows with it; horizon * ts_s
  # at most 30 s)
  #   range 5 to 300
  horizon: 90
  # RK4 sub-steps per ts_s of the simulated car the plan is driven with
  #   range 1 to 100
  substeps: 10
  # RK4 sub-steps per ts_s of the MPC prediction; null: the fewest stable at the speed floor (6
  # with the default car)
  #   range 1 to 100
  prediction_substeps: null
  # initial state [X, Y, vx, vy, psi, r, delta, ax] (m, m/s, rad, rad/s, rad, m/s^2); the
  # paper's, the top-left corner heading along +X, means "choose one inside" on another area
  x_init: [15.0, 65.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
standstill:
  # insert the reference's stops into the plan (the paper)
  enabled: true
  # reference speed below which the car counts as standing [m/s]
  #   range > 0
  speed_threshold_mps: 0.3
  # shortest standstill that is reproduced [s]
  #   range > 0
  min_duration_s: 1.0
  # |a_x| above which the reference is braking or pulling away [m/s^2]
  #   range > 0
  phase_ax_mps2: 0.2
  # smallest desired deceleration or acceleration used [m/s^2]
  #   range > 0
  min_rate_mps2: 0.5
  # desired deceleration when the reference shows none [m/s^2]
  #   range > 0
  default_decel_mps2: 1.5
  # desired acceleration when the reference shows none [m/s^2]
  #   range > 0
  default_accel_mps2: 1.0
  # the plan ends as the road does (at standstill, or at its last speed)
  end_as_road: true
reference:
  # the zero-phase low-pass: equiripple (keeps the motion-sickness band), butterworth (the
  # 0.107 Hz reading) or none
  lowpass: "equiripple"
  # corner of the high-pass that removes tilt and grade offsets below the motion-sickness band
  # [Hz]; 0 keeps them
  #   range 0 to 0.2
  drift_highpass_hz: 0.02
  # scale a_x, a_y so that the plan's running MSDV follows the road's
  dose_match: true
  # the dose gain stays in [1 / dose_gain_max, dose_gain_max]
  #   range 1 to 3
  dose_gain_max: 1.5
  # planned time before the dose gain starts to adapt [s]
  #   range 0 to 600
  dose_warmup_s: 20.0
  # the plan's running dose meets the road's this far ahead [s]
  #   range 1 to 3600
  dose_horizon_s: 60.0
  # window of the planner's delivered share of the asked dose [s]
  #   range 1 to 3600
  dose_memory_s: 60.0
  # match the dose per octave band too (experimental: README); false: one gain per axis
  dose_bands: false
  # the gains boost a_y nowhere above this [m/s^2]; null: no cap (a pilot's plan sets one:
  # README)
  #   range 0.5 to 20
  dose_ay_max_mps2: null
solver:
  # rti (one SQP step per MPC step, fast) or ipopt (solved to convergence, slow)
  method: "rti"
  # the QP solver of rti: hpipm, qpoases, daqp or osqp
  qp_solver: "hpipm"
  # compile the linearisation to C (cached under cache_dir); else CasADi's virtual machine,
  # about 3x slower
  compile: true
  # folder of the compiled functions
  cache_dir: "~/.cache/road2track"
  # SQP iterations at the first step and after every inserted stop
  #   range 1 to 1000
  init_iterations: 15
  # the QP position bounds are pulled in by this much beyond the margin [m]
  #   range 0 to 5
  tighten_m: 0.1
  # the QP speed floor is raised by this much above vx_min_mps [m/s]
  #   range 0 to 1
  tighten_mps: 0.02
  # cap on i_norm^4 in the adaptive weights
  #   range 0.5 to 0.9999
  norm4_cap: 0.99
  # iteration limit of one IPOPT solve
  #   range 1 to 10000
  ipopt_max_iter: 200
  # when the QP and its recoveries fail, solve the step with IPOPT (up to 5 s of CPU a step)
  ipopt_fallback: false
  # turning radius of the soft terminal condition [m]; null: 1.25 x (lf + lr) / tan(delta_max)
  #   range >= 0
  terminal_radius_m: null
  # weight of the soft terminal penalty [1/m^2]; 0 disables it
  #   range >= 0
  terminal_weight: 3000.0
