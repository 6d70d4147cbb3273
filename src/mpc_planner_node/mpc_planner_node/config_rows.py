"""The planner configuration's rows: each key's default, description and limits, written once.

One tuple of :class:`road2track_core.params.Param` rows per section of the planner file
(``section.key``, ``field`` the key): the settings dataclasses of :mod:`mpc_planner_node.config`
check their fields against them (:func:`road2track_core.params.check_fields`; what a row cannot
say, a choice of names or one key against another, is checked there; an open lower limit is
:class:`Above`), and ``config/planner.yaml`` is written from them by ``scripts/gen_params.py``
(:func:`render_config_yaml`), as generate_parameter_library generates a node's parameters,
so the shipped file never drifts from the defaults (``test/test_params_files.py``).
"""

from __future__ import annotations

from road2track_core import Param, render_sections
from road2track_core.vehicle import VEHICLE_PARAMS


class Above(float):
    """An open lower limit in a row: ``Above(0.0)`` is ``> 0`` (``Param.min_exclusive``)."""


def _rows(section: str, *rows: tuple) -> tuple[Param, ...]:
    """Return a section's rows from ``(key, default, description, min, max[, type_hint])``.

    ``min`` is inclusive, or open when given as :class:`Above`.
    """
    return tuple(Param(f'{section}.{key}', default, description, True,
                       None if low is None else float(low), high, *hint, field=key,
                       min_exclusive=isinstance(low, Above))
                 for key, default, description, low, high, *hint in rows)


#: The rows of :class:`Track` (the rectangle; ``area``, ``frame`` and ``polygon`` are files
#: and mappings, checked when the area is read).
TRACK_PARAMS = _rows(
    'track',
    ('length_x_m', 175.0, 'extent along X of the rectangle [m] (the paper: 175); or give '
     'area: FILE (GeoJSON or YAML polygon, relative to this file)', Above(0.0), None),
    ('width_y_m', 70.0, 'extent along Y of the rectangle [m] (the paper: 70)', Above(0.0), None),
    ('margin_m', 1.0, 'every plan point keeps at least this distance from the edges [m]', 0.0,
     None))


#: The rows of :class:`Weights`; ``ddelta`` and ``dax`` are > 0 (the QP needs them).
WEIGHTS_PARAMS = _rows(
    'weights',
    ('ax', 300.0, 'constant part w_c,ax of the adaptive a_x tracking weight', 0.0, None),
    ('ay', 500.0, 'constant part w_c,ay of the adaptive a_y tracking weight', 0.0, None),
    ('x', 0.05, 'constant part w_c,X of the adaptive X position weight', 0.0, None),
    ('y', 0.25, 'constant part w_c,Y of the adaptive Y position weight', 0.0, None),
    ('ddelta', 0.2, 'weight of the squared steering rate [per (rad/s)^2]', Above(0.0), None),
    ('dax', 0.2, 'weight of the squared jerk [per (m/s^3)^2]', Above(0.0), None))


#: The rows of :class:`Bounds`: numbers whose limits are each other (checked in
#: ``__post_init__``: ``0 < vx_min_mps < vx_max_mps``, ``ax_min_mps2 < 0 < ax_max_mps2``, ...).
BOUNDS_PARAMS = _rows(
    'bounds',
    ('vx_min_mps', 1.0, 'speed floor [m/s] (0 < vx_min_mps < vx_max_mps)', None, None),
    ('vx_max_mps', 11.1, 'speed limit [m/s]', None, None),
    ('delta_max_deg', 20.0, 'steering angle limit, either way [deg] (0 to 60, both open)', None,
     None),
    ('ax_min_mps2', -4.1, 'longitudinal acceleration limit, braking [m/s^2] (< 0)', None, None),
    ('ax_max_mps2', 2.5, 'longitudinal acceleration limit, accelerating [m/s^2] (> 0)', None,
     None),
    ('ddelta_max_degps', 14.4, 'steering rate limit, either way [deg/s] (> 0)', None, None),
    ('dax_min_mps3', -4.1, 'jerk limit, decreasing a_x [m/s^3] (< 0)', None, None),
    ('dax_max_mps3', 2.3, 'jerk limit, increasing a_x [m/s^3] (> 0)', None, None))


#: Largest sizes of :class:`MpcSettings` (no real use comes near them; the paper's are 90 and
#: 10). A bigger size is refused before anything is allocated: ``horizon: 900`` (steps taken
#: for seconds) took 4.5 GB and ``horizon: 100000`` asked for 5.8 TiB.
MPC_SIZE_LIMITS = {'horizon': 300, 'substeps': 100, 'prediction_substeps': 100}
MPC_SIZE_WHY = {'horizon': 'steps of ts_s, the paper: 90; the QP grows with it',
                'substeps': 'RK4 sub-steps per ts_s, 10 by default; the time grows with it',
                'prediction_substeps': 'RK4 sub-steps per ts_s of the prediction, 6 by '
                'default; the linearisation grows with it'}
#: Longest look-ahead ``horizon * ts_s`` [s].
MAX_HORIZON_S = 30.0
#: Largest iteration counts of :class:`SolverSettings`.
SOLVER_ITERATION_LIMITS = {'init_iterations': 1000, 'ipopt_max_iter': 10_000}
#: The paper's start state (its rectangle); on any other area it means "choose one inside".
PAPER_X_INIT = (15.0, 65.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0)


#: The rows of :class:`MpcSettings` (``x_init``'s length and ``horizon * ts_s`` are checked in
#: ``__post_init__``).
MPC_PARAMS = _rows(
    'mpc',
    ('ts_s', 0.1, 'MPC sampling time and plan time step [s] (the paper: 0.1)', 0.005, 1.0),
    ('horizon', 90, 'prediction horizon Np [steps of ts_s] (the paper: 90; the QP grows with '
     f'it; horizon * ts_s at most {MAX_HORIZON_S:g} s)', 5, MPC_SIZE_LIMITS['horizon']),
    ('substeps', 10, 'RK4 sub-steps per ts_s of the simulated car the plan is driven with', 1,
     MPC_SIZE_LIMITS['substeps']),
    ('prediction_substeps', None, 'RK4 sub-steps per ts_s of the MPC prediction; null: the '
     'fewest stable at the speed floor (6 with the default car)', 1,
     MPC_SIZE_LIMITS['prediction_substeps'], int),
    ('x_init', list(PAPER_X_INIT), 'initial state [X, Y, vx, vy, psi, r, delta, ax] (m, m/s, '
     'rad, rad/s, rad, m/s^2); the paper\'s, the top-left corner heading along +X, means '
     '"choose one inside" on another area', None, None))


#: The rows of :class:`StandstillSettings`; every number's lower limit is open (> 0).
STANDSTILL_PARAMS = _rows(
    'standstill',
    ('enabled', True, 'insert the reference\'s stops into the plan (the paper)', None, None),
    ('speed_threshold_mps', 0.3, 'reference speed below which the car counts as standing '
     '[m/s]', Above(0.0), None),
    ('min_duration_s', 1.0, 'shortest standstill that is reproduced [s]', Above(0.0), None),
    ('phase_ax_mps2', 0.2, '|a_x| above which the reference is braking or pulling away '
     '[m/s^2]', Above(0.0), None),
    ('min_rate_mps2', 0.5, 'smallest desired deceleration or acceleration used [m/s^2]',
     Above(0.0), None),
    ('default_decel_mps2', 1.5, 'desired deceleration when the reference shows none [m/s^2]',
     Above(0.0), None),
    ('default_accel_mps2', 1.0, 'desired acceleration when the reference shows none [m/s^2]',
     Above(0.0), None),
    ('end_as_road', True, 'the plan ends as the road does (at standstill, or at its last speed)',
     None, None))


#: The rows of :class:`ReferenceSettings` (``lowpass`` is one of its designs, checked in
#: ``__post_init__``).
REFERENCE_PARAMS = _rows(
    'reference',
    ('lowpass', 'equiripple', 'the zero-phase low-pass: equiripple (keeps the motion-sickness '
     'band), butterworth (the 0.107 Hz reading) or none', None, None),
    ('drift_highpass_hz', 0.02, 'corner of the high-pass that removes tilt and grade offsets '
     'below the motion-sickness band [Hz]; 0 keeps them', 0.0, 0.2),
    ('dose_match', True, 'scale a_x, a_y so that the plan\'s running MSDV follows the road\'s',
     None, None),
    ('dose_gain_max', 1.5, 'the dose gain stays in [1 / dose_gain_max, dose_gain_max]', 1.0,
     3.0),
    ('dose_warmup_s', 20.0, 'planned time before the dose gain starts to adapt [s]', 0.0,
     600.0),
    ('dose_horizon_s', 60.0, 'the plan\'s running dose meets the road\'s this far ahead [s]',
     1.0, 3600.0),
    ('dose_memory_s', 60.0, 'window of the planner\'s delivered share of the asked dose [s]',
     1.0, 3600.0),
    ('dose_bands', False, 'match the dose per octave band too (experimental: README); false: '
     'one gain per axis', None, None),
    ('dose_ay_max_mps2', None, 'the gains boost a_y nowhere above this [m/s^2]; null: no cap '
     '(a pilot\'s plan sets one: README)', 0.5, 20.0, float))


#: The rows of :class:`SolverSettings` (``method`` and ``qp_solver`` are names of solvers,
#: ``cache_dir`` a folder: checked in ``__post_init__``).
SOLVER_PARAMS = _rows(
    'solver',
    ('method', 'rti', 'rti (one SQP step per MPC step, fast) or ipopt (solved to convergence, '
     'slow)', None, None),
    ('qp_solver', 'hpipm', 'the QP solver of rti: hpipm, qpoases, daqp or osqp', None, None),
    ('compile', True, 'compile the linearisation to C (cached under cache_dir); else CasADi\'s '
     'virtual machine, about 3x slower', None, None),
    ('cache_dir', '~/.cache/road2track', 'folder of the compiled functions', None, None),
    ('init_iterations', 15, 'SQP iterations at the first step and after every inserted stop',
     1, SOLVER_ITERATION_LIMITS['init_iterations']),
    ('tighten_m', 0.1, 'the QP position bounds are pulled in by this much beyond the margin '
     '[m]', 0.0, 5.0),
    ('tighten_mps', 0.02, 'the QP speed floor is raised by this much above vx_min_mps [m/s]',
     0.0, 1.0),
    ('norm4_cap', 0.99, 'cap on i_norm^4 in the adaptive weights', 0.5, 0.9999),
    ('ipopt_max_iter', 200, 'iteration limit of one IPOPT solve', 1,
     SOLVER_ITERATION_LIMITS['ipopt_max_iter']),
    ('ipopt_fallback', False, 'when the QP and its recoveries fail, solve the step with IPOPT '
     '(up to 5 s of CPU a step)', None, None),
    ('terminal_radius_m', None, 'turning radius of the soft terminal condition [m]; null: 1.25 '
     'x (lf + lr) / tan(delta_max)', 0.0, None, float),
    ('terminal_weight', 3000.0, 'weight of the soft terminal penalty [1/m^2]; 0 disables it',
     0.0, None))


#: The sections of the planner file, in its order, and their rows: the one source of each
#: key's default, description and limits. ``config/planner.yaml`` is written from them
#: (:func:`render_config_yaml`, by ``scripts/gen_params.py``).
CONFIG_ROWS: tuple[tuple[str, tuple[Param, ...]], ...] = (
    ('vehicle', VEHICLE_PARAMS), ('track', TRACK_PARAMS), ('weights', WEIGHTS_PARAMS),
    ('bounds', BOUNDS_PARAMS), ('mpc', MPC_PARAMS), ('standstill', STANDSTILL_PARAMS),
    ('reference', REFERENCE_PARAMS), ('solver', SOLVER_PARAMS))
CONFIG_HEADER = (
    'Offline planner configuration (road2track plan --config FILE). The values are the paper\'s',
    '(Table "Weight settings", the state/input bounds, x_init, Np = 90, Ts = 0.1 s) and VW e-Golf',
    'vehicle parameters; every key is optional. See mpc_planner_node.config for the meaning.',
    'Generated from the rows of mpc_planner_node.config_rows by scripts/gen_params.py: change',
    'a row, not this file, and run it again.')


def render_config_yaml() -> str:
    """Return ``config/planner.yaml``: every section's defaults, described, from the rows."""
    return render_sections(CONFIG_ROWS, CONFIG_HEADER)
