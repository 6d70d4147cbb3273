"""Planner configuration: the paper's values as defaults, overridable from a YAML file.

The YAML file has one section per dataclass below (all keys optional)::

    vehicle:    {m_kg: 1615.0, izz_kgm2: 2500.0, lf_m: 1.05, lr_m: 1.58,
                 cf_npr: 90000.0, cr_npr: 90000.0}
    track:      {length_x_m: 175.0, width_y_m: 70.0, margin_m: 1.0}   # or {area: FILE}
    weights:    {ax: 300.0, ay: 500.0, x: 0.05, y: 0.25, ddelta: 0.2, dax: 0.2}
    bounds:     {vx_min_mps: 1.0, vx_max_mps: 11.1, delta_max_deg: 20.0, ax_min_mps2: -4.1,
                 ax_max_mps2: 2.5, ddelta_max_degps: 14.4, dax_min_mps3: -4.1,
                 dax_max_mps3: 2.3}
    mpc:        {ts_s: 0.1, horizon: 90, substeps: 10, x_init: [15, 65, 2, 0, 0, 0, 0, 0]}
    standstill: {enabled: true, speed_threshold_mps: 0.3, min_duration_s: 1.0, ...}
    reference:  {lowpass: equiripple, drift_highpass_hz: 0.02}
    solver:     {method: rti, qp_solver: hpipm, compile: true, ...}

Each key's default, description and limits are written once, as a row of
:mod:`mpc_planner_node.config_rows`: the dataclasses check their fields against the rows, and
the shipped ``config/planner.yaml`` is generated from them (``scripts/gen_params.py``).
Every value is checked when the file is read; an unknown key, a wrong type or an infeasible
combination (start outside the track, a track too small to turn in) is a :class:`ConfigError`
naming the key.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
import math
from pathlib import Path
from typing import Any

import numpy as np

from motion_sickness import LOWPASS_DESIGNS
from mpc_planner_node.area_frame import AreaFrame
from mpc_planner_node.config_rows import (  # noqa: F401 (the rows and limits, re-exported)
    BOUNDS_PARAMS,
    CONFIG_ROWS,
    MAX_HORIZON_S,
    MPC_PARAMS,
    MPC_SIZE_LIMITS,
    MPC_SIZE_WHY,
    PAPER_X_INIT,
    REFERENCE_PARAMS,
    SOLVER_ITERATION_LIMITS,
    SOLVER_PARAMS,
    STANDSTILL_PARAMS,
    TRACK_PARAMS,
    WEIGHTS_PARAMS,
    render_config_yaml,
)
from mpc_planner_node.errors import ConfigError
from road2track_core import AreaError, Param, VehicleParamError, check_fields, yamlio
from road2track_core.area import Area, area_from_mapping, load_area, paper_rectangle, rectangle
from road2track_core.vehicle import VehicleParams

__all__ = [
    'Bounds', 'ConfigError', 'MpcSettings', 'PlannerConfig', 'ReferenceSettings',
    'SolverSettings', 'StandstillSettings', 'Track', 'Weights', 'load_config',
    'render_config_yaml',
]


def _check(settings: Any, rows: tuple[Param, ...]) -> None:
    """Check a section's fields against its rows (:func:`road2track_core.params.check_fields`).

    The message starts with the row's name, the section and key of the file
    (``weights.ax: expected float, got 'lots'``). A row with a ``None`` default (a value that
    may be left unset) has its type in ``type_hint`` and is checked when set. A float field is
    stored as a float (``ay: 800`` reads as 800.0), so a plan records the same config.
    """
    checked = []
    for row in rows:
        value = getattr(settings, row.field)
        if row.default is None:
            if value is None:
                continue
            row = replace(row, default=row.type_hint(1))
        checked.append(row)
    check_fields(settings, checked, ConfigError, label='{name}')
    for row in checked:
        if isinstance(row.default, float):
            object.__setattr__(settings, row.field, float(getattr(settings, row.field)))


def _from_dict(cls: type, section: str, data: dict[str, Any] | None) -> Any:
    data = dict(data or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f'{section}: unknown key(s) {unknown}; expected some of {sorted(known)}')
    return cls(**data)


@dataclass(frozen=True)
class Track:
    """The test area: the paper's rectangle by default, or a polygon with no-go zones.

    The area is, in this order of precedence: ``polygon`` (an inline mapping: ``outer``,
    ``holes``, and as a plan records it ``frame``, ``origin_lonlat``, ``offset_m``, ``sha256``),
    ``area`` (a GeoJSON or YAML file, see :func:`road2track_core.area.load_area`; relative to
    the config file), or the rectangle ``[0, length_x_m] x [0, width_y_m]``.
    :attr:`shape` is the resolved :class:`road2track_core.area.Area`.

    :param length_x_m: extent along X of the rectangle [m] (paper: 175).
    :param width_y_m: extent along Y of the rectangle [m] (paper: 70).
    :param margin_m: every plan point keeps at least this distance from the edges [m]; the
        paper's bounds are the edges themselves (margin 0); 1 m keeps the car body inside.
    :param area: an area file (GeoJSON: WGS84 Polygon; YAML: local metric polygon).
    :param frame: the metric frame of a GeoJSON area: ``enu`` (tangent plane) or ``utm``.
    :param polygon: an inline area (the form a plan's config records).
    """

    length_x_m: float = 175.0
    width_y_m: float = 70.0
    margin_m: float = 1.0
    area: str | None = None
    frame: str = 'enu'
    polygon: dict | None = None

    def __post_init__(self) -> None:
        _check(self, TRACK_PARAMS)
        object.__setattr__(self, '_shape', self._resolve())

    def _resolve(self) -> Area:
        try:
            if self.polygon is not None:
                return area_from_mapping(self.polygon, source='track.polygon')
            if self.area is not None:
                if not isinstance(self.area, str) or not self.area:
                    raise ConfigError(f'track.area: expected a file name, got {self.area!r}')
                return load_area(self.area, frame=self.frame)
        except AreaError as e:
            raise ConfigError(f'track: {e}') from e
        except FileNotFoundError as e:
            raise ConfigError(f'track.area: {e}') from e
        if (self.length_x_m, self.width_y_m) == (175.0, 70.0):
            return paper_rectangle()
        return rectangle(self.length_x_m, self.width_y_m)

    @property
    def shape(self) -> Area:
        """The resolved test area (:class:`road2track_core.area.Area`)."""
        return self._shape

    @property
    def centre(self) -> tuple[float, float]:
        """The centre of the area's bounding box ``(X, Y)`` [m]."""
        x0, y0, x1, y1 = self.shape.bounds
        return (x0 + x1) / 2, (y0 + y1) / 2

    def to_dict(self) -> dict[str, Any]:
        """Return the section as the YAML records it: a non-default area inline."""
        d = {'length_x_m': self.length_x_m, 'width_y_m': self.width_y_m,
             'margin_m': self.margin_m}
        if self.polygon is not None or self.area is not None:
            d['polygon'] = self.shape.to_dict()
        return d


@dataclass(frozen=True)
class Weights:
    """Cost weights (paper, Table "Weight settings").

    ``ax`` and ``ay`` are the constant parts ``w_c,ax``, ``w_c,ay`` of the adaptive acceleration
    weights, ``x`` and ``y`` the constants ``w_c,X``, ``w_c,Y`` of the adaptive position weights,
    ``ddelta`` and ``dax`` the input weights.  The paper prints the input terms linearly
    (``w * ddelta``); a linear input cost is unbounded below, so the planner uses the squared form
    ``w * ddelta^2`` (ddelta in rad/s, dax in m/s^3).
    """

    ax: float = 300.0
    ay: float = 500.0
    x: float = 0.05
    y: float = 0.25
    ddelta: float = 0.2
    dax: float = 0.2

    def __post_init__(self) -> None:
        _check(self, WEIGHTS_PARAMS)


@dataclass(frozen=True)
class Bounds:
    """State and input bounds (paper, section "Cost function")."""

    vx_min_mps: float = 1.0
    vx_max_mps: float = 11.1
    delta_max_deg: float = 20.0
    ax_min_mps2: float = -4.1
    ax_max_mps2: float = 2.5
    ddelta_max_degps: float = 14.4
    dax_min_mps3: float = -4.1
    dax_max_mps3: float = 2.3

    def __post_init__(self) -> None:
        _check(self, BOUNDS_PARAMS)
        if not 0 < self.vx_min_mps < self.vx_max_mps:
            raise ConfigError('bounds: expected 0 < vx_min_mps < vx_max_mps, got '
                              f'{self.vx_min_mps}, {self.vx_max_mps}')
        if not 0 < self.delta_max_deg < 60:
            raise ConfigError(f'bounds.delta_max_deg: expected in (0, 60), got '
                              f'{self.delta_max_deg}')
        if not self.ax_min_mps2 < 0 < self.ax_max_mps2:
            raise ConfigError('bounds: expected ax_min_mps2 < 0 < ax_max_mps2, got '
                              f'{self.ax_min_mps2}, {self.ax_max_mps2}')
        if not self.ddelta_max_degps > 0:
            raise ConfigError(f'bounds.ddelta_max_degps: expected > 0, got '
                              f'{self.ddelta_max_degps}')
        if not self.dax_min_mps3 < 0 < self.dax_max_mps3:
            raise ConfigError('bounds: expected dax_min_mps3 < 0 < dax_max_mps3, got '
                              f'{self.dax_min_mps3}, {self.dax_max_mps3}')


@dataclass(frozen=True)
class MpcSettings:
    """Horizon, sampling time, integration and initial state.

    :param ts_s: MPC sampling time and plan time step [s] (paper: 0.1).
    :param horizon: prediction horizon Np in steps (paper: 90).
    :param substeps: RK4 sub-steps per ``ts_s`` of the simulated car the plan is driven with
        (the lateral dynamics are stiff at 1 m/s).
    :param prediction_substeps: RK4 sub-steps of the MPC's prediction model; ``None``: the
        fewest that keep the lateral dynamics stable at the QP's speed floor
        (:func:`road2track_core.vehicle.min_stable_substeps`: 6 with the default car), at most
        ``substeps``.  The linearisation's cost is nearly proportional to it; on the real drive
        6 instead of 10 moved the planned path by at most 5 mm.
    :param x_init: initial state ``[X, Y, vx, vy, psi, r, delta, ax]`` (paper:
        ``[15, 65, 2, 0, 0, 0, 0, 0]``, the top-left corner heading along +X).
    """

    ts_s: float = 0.1
    horizon: int = 90
    substeps: int = 10
    x_init: tuple[float, ...] = (15.0, 65.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    prediction_substeps: int | None = None

    def __post_init__(self) -> None:
        try:
            xi = tuple(self.x_init)
        except TypeError:
            xi = None
        if xi is None or len(xi) != 8:
            got = f'{self.x_init!r:.80}' if xi is None else len(xi)
            raise ConfigError('mpc.x_init: expected 8 values [X, Y, vx, vy, psi, r, delta, ax], '
                              f'got {got}')
        object.__setattr__(self, 'x_init', xi)
        try:
            _check(self, MPC_PARAMS)
        except ConfigError as e:   # a size too big: say what grows with it
            name, _, why = str(e).partition(': ')
            name = name.removeprefix('mpc.')
            if name in MPC_SIZE_WHY and why.startswith('expected <='):
                raise ConfigError(f'{e} ({MPC_SIZE_WHY[name]})') from None
            raise
        for i, v in enumerate(xi):
            if not math.isfinite(v):
                raise ConfigError(f'mpc.x_init[{i}]: expected a finite number, got {v!r}')
        object.__setattr__(self, 'x_init', tuple(float(v) for v in xi))
        if self.horizon * self.ts_s > MAX_HORIZON_S:
            raise ConfigError(f'mpc.horizon: {self.horizon} steps of {self.ts_s} s look '
                              f'{self.horizon * self.ts_s:g} s ahead; expected at most '
                              f'{MAX_HORIZON_S:g} s (the paper: 90 steps, 9 s)')


@dataclass(frozen=True)
class StandstillSettings:
    """Standstill handling (paper, section "Standstill sections").

    A stop is a stretch of at least ``min_duration_s`` where the reference speed is below
    ``speed_threshold_mps``.  The desired deceleration (acceleration) is the mean reference
    ``ax`` over the braking (pulling-away) phase, i.e. the contiguous stretch before (after) the
    stop where the reference speed is above the threshold and the reference ``|ax|`` above
    ``phase_ax_mps2``, limited to ``[min_rate_mps2, max(|bounds|)]``; ``default_*`` is used when
    no such phase exists.

    :param enabled: insert stops at all.
    :param speed_threshold_mps: reference speed below which the car counts as standing [m/s].
    :param min_duration_s: shortest standstill that is reproduced [s].
    :param phase_ax_mps2: |ax| above which the reference is braking / pulling away [m/s^2].
    :param min_rate_mps2: smallest desired deceleration/acceleration used [m/s^2].
    :param default_decel_mps2: desired deceleration when the reference shows none [m/s^2].
    :param default_accel_mps2: desired acceleration when the reference shows none [m/s^2].
    :param end_as_road: end the plan as the road ends (not in the paper): at standstill if
        the reference comes to rest at its end, else at its final speed within the speed
        bounds, by a constant-rate speed change (see :func:`mpc_planner_node.reference.
        find_end`).  Without it the plan ends at whatever speed the MPC had, and the car
        brakes from it after the plan (dose the road does not have).
    """

    enabled: bool = True
    speed_threshold_mps: float = 0.3
    min_duration_s: float = 1.0
    phase_ax_mps2: float = 0.2
    min_rate_mps2: float = 0.5
    default_decel_mps2: float = 1.5
    default_accel_mps2: float = 1.0
    end_as_road: bool = True

    def __post_init__(self) -> None:
        _check(self, STANDSTILL_PARAMS)


@dataclass(frozen=True)
class ReferenceSettings:
    """What the reference keeps before the MPC tracks it.

    :param lowpass: design of the paper's zero-phase low-pass
        (:data:`motion_sickness.filters.LOWPASS_DESIGNS`: ``'equiripple'``, the default that
        keeps the motion-sickness band, or ``'butterworth'``), or ``'none'``.
    :param drift_highpass_hz: corner of the zero-phase high-pass that removes slow offsets
        (sensor tilt, road grade) from ``ax`` and ``ay`` before planning
        (:func:`motion_sickness.filters.remove_drift`) [Hz]; 0 keeps them.  Wf is blind below
        its 0.08 Hz high-pass, so the MSDV is kept (the fidelity report shows how much), while
        the car is no longer asked to follow minutes of constant acceleration.  Not in the paper.
    :param dose_match: scale the tracked ``ax`` and ``ay`` during planning so that the plan's
        running MSDV per axis follows the road's (:class:`mpc_planner_node.planner.DoseGain`).
        The MPC's trade-offs (track edges, the speed floor, steering limits) make a plan that
        tracks the reference itself fall short of the road's dose (by about 14 % on the real
        drive); the gain compensates.  ``false``: the paper's literal tracking.
    :param dose_gain_max: the gain stays in ``[1 / dose_gain_max, dose_gain_max]``.
    :param dose_warmup_s: planned time before the gain starts to adapt [s].
    :param dose_horizon_s: the plan's cumulative dose is steered to meet the road's this far
        ahead [s]: a shortfall or an excess is made up within about this time.
    :param dose_memory_s: window over which the planner's delivered share of the asked dose is
        estimated [s].
    :param dose_bands: match the dose per octave band (0.0625-1 Hz), not only per axis
        (:class:`mpc_planner_node.dose.BandDoseGain`; experimental, off by default: it meets
        every open-loop target on 10 of 11 drives where the broadband gain meets them on 4, but
        it drove the 25-minute urban drive into the corner trap, 1173 failed steps from
        t = 1334 s, and failed 3 steps on ``test_planner_corner_trap``).  ``false``: one gain
        per axis (:class:`mpc_planner_node.dose.DoseGain`).
    :param dose_ay_max_mps2: the gains boost the tracked ``a_y`` nowhere above this [m/s^2]
        (never below the reference itself); ``None`` (the default): no cap.  A pilot's
        corrected plan sets it below the CAN bridge's ``safety.max_abs_ay_mps2`` (4.5), which
        refuses a plan beyond it (:func:`mpc_planner_node.pilot.plan_with_pilots`).
    """

    lowpass: str = 'equiripple'
    drift_highpass_hz: float = 0.02
    dose_match: bool = True
    dose_gain_max: float = 1.5
    dose_warmup_s: float = 20.0
    dose_horizon_s: float = 60.0
    dose_memory_s: float = 60.0
    dose_bands: bool = False
    dose_ay_max_mps2: float | None = None

    def __post_init__(self) -> None:
        if self.lowpass not in (*LOWPASS_DESIGNS, 'none'):
            raise ConfigError(f'reference.lowpass: expected one of '
                              f'{", ".join((*LOWPASS_DESIGNS, "none"))}, got {self.lowpass!r}')
        _check(self, REFERENCE_PARAMS)


@dataclass(frozen=True)
class SolverSettings:
    """How each MPC step is solved.

    :param method: ``'rti'`` (real-time iteration: one Gauss-Newton SQP step per MPC step with a
        structure-exploiting QP, the fast default) or ``'ipopt'`` (the nonlinear problem solved to
        convergence at every step, warm-started; slow, for comparison).
    :param qp_solver: CasADi conic plugin for ``rti``: ``'hpipm'`` (Riccati interior point,
        default), ``'qpoases'``, ``'daqp'`` or ``'osqp'``.
    :param compile: generate C for the linearisation and compile it with the system C compiler,
        cached by content under ``cache_dir``; without a compiler it falls back to CasADi's
        virtual machine (about 3x slower).
    :param cache_dir: folder for compiled functions (``~`` is expanded).
    :param init_iterations: SQP iterations at the first step and after every inserted stop
        (cold starts); later steps do one.
    :param tighten_m: QP position bounds are pulled in by this much beyond the track margin, so
        the plant (which the linearised prediction approximates) stays inside [m].
    :param tighten_mps: QP speed floor is raised by this much above ``bounds.vx_min_mps`` [m/s].
    :param norm4_cap: cap on ``i_norm^4`` in the adaptive weights (the position weight
        ``w/(1 - i_norm^4) - w`` is infinite at the edge and negative beyond).
    :param ipopt_max_iter: iteration limit of one IPOPT solve.
    :param ipopt_fallback: when the QP and its recoveries fail, solve the step with IPOPT
        (up to 5 s of CPU a step) before falling back to the previous solution.  Off by
        default: a step's recovery stays bounded (a few QPs, see
        :meth:`mpc_planner_node.ocp.RtiSolver.step`).
    :param terminal_radius_m: turning radius of the soft terminal condition (the last predicted
        state should be able to circle inside the track) [m]; ``None``: 1.25 x the kinematic
        minimum radius (see :func:`mpc_planner_node.ocp.terminal_radius`).  Not in the paper:
        it keeps the slow car from entering a corner it cannot turn out of.
    :param terminal_weight: weight of the soft terminal penalty [1/m^2] (0 disables it).
    """

    method: str = 'rti'
    qp_solver: str = 'hpipm'
    compile: bool = True
    cache_dir: str = '~/.cache/road2track'
    init_iterations: int = 15
    tighten_m: float = 0.1
    tighten_mps: float = 0.02
    norm4_cap: float = 0.99
    ipopt_max_iter: int = 200
    ipopt_fallback: bool = False
    terminal_radius_m: float | None = None
    terminal_weight: float = 3000.0

    def __post_init__(self) -> None:
        if self.method not in ('rti', 'ipopt'):
            raise ConfigError(f"solver.method: expected 'rti' or 'ipopt', got {self.method!r}")
        if self.qp_solver not in ('hpipm', 'qpoases', 'daqp', 'osqp'):
            raise ConfigError("solver.qp_solver: expected one of 'hpipm', 'qpoases', 'daqp', "
                              f"'osqp', got {self.qp_solver!r}")
        cache = Path(str(self.cache_dir)).expanduser()
        if not isinstance(self.cache_dir, str) or (cache.exists() and not cache.is_dir()):
            raise ConfigError(f'solver.cache_dir: expected a folder (for the compiled solver '
                              f'functions), got {self.cache_dir!r}'
                              + (', a file' if cache.is_file() else ''))
        _check(self, SOLVER_PARAMS)



def auto_start(area: Area, x_init: tuple[float, ...]) -> tuple[float, ...]:
    """Return a start state inside ``area``, placed as the paper's start is on its rectangle.

    Placed in the area's canonical pose (:mod:`mpc_planner_node.area_frame`, where the planner
    plans) and returned in the area's frame, so that a turned area gets the turned start.
    """
    frame = AreaFrame.of(area)
    return frame.pose_from_canonical(_placed_start(frame.area(area), x_init))


def _placed_start(area: Area, x_init: tuple[float, ...]) -> tuple[float, ...]:
    """Return the start state of :func:`auto_start` in ``area``'s own frame.

    The paper starts 15 m along a long edge, 5 m inside it, heading along it.  Here: the
    longest edge of the outer ring, 15 m from its end (or its middle, if shorter than 30 m),
    5 m inside, heading against the ring's direction (the edge on the car's left, as the paper's
    top edge is).  Where that point is less than 4 m from every edge or in a no-go zone, the
    centre of the largest inscribed circle, heading along the area's long axis.  The speed,
    steering and acceleration of ``x_init`` are kept.
    """
    ring = np.asarray(area.outer)
    seg = np.roll(ring, -1, axis=0) - ring
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    i = int(np.argmax(lengths))
    d = -seg[i] / lengths[i]                     # driving direction: against the ring
    start = ring[(i + 1) % len(ring)]            # the edge's end is where the car starts
    along = 15.0 if lengths[i] >= 30.0 else lengths[i] / 2
    inward = np.array([d[1], -d[0]])             # the ring is CCW: inside is left of seg
    p = start + along * d + 5.0 * inward
    psi = math.atan2(d[1], d[0])
    if float(area.edge_distance(p[0], p[1])[0]) < 4.0:
        p = np.asarray(area.inscribed_circle()[:2])
        ax, ay = area.principal_axis()
        psi = math.atan2(ay, ax)
    return (float(p[0]), float(p[1]), x_init[2], 0.0, psi, 0.0, x_init[6], x_init[7])


@dataclass(frozen=True)
class PlannerConfig:
    """The whole planner configuration (see the module docstring for the YAML layout).

    :raises ConfigError: the combination is infeasible: the start pose outside the track (with
        its margin), the initial speed outside the bounds, or a track too small to turn in.
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    track: Track = field(default_factory=Track)
    weights: Weights = field(default_factory=Weights)
    bounds: Bounds = field(default_factory=Bounds)
    mpc: MpcSettings = field(default_factory=MpcSettings)
    standstill: StandstillSettings = field(default_factory=StandstillSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)

    def __post_init__(self) -> None:
        t, b = self.track, self.bounds
        self._check_area_size()
        if self.mpc.x_init == PAPER_X_INIT and not t.shape.is_paper_rectangle():
            object.__setattr__(self, 'mpc', replace(
                self.mpc, x_init=auto_start(t.shape, self.mpc.x_init)))
        x0 = self.mpc.x_init
        self._check_start(x0)
        if not b.vx_min_mps <= x0[2] <= b.vx_max_mps:
            raise ConfigError(f'mpc.x_init: initial speed {x0[2]} m/s is outside the bounds '
                              f'[{b.vx_min_mps}, {b.vx_max_mps}] m/s')
        if abs(x0[6]) > math.radians(b.delta_max_deg) + 1e-12:
            raise ConfigError(f'mpc.x_init: initial steering {x0[6]} rad exceeds '
                              f'bounds.delta_max_deg = {b.delta_max_deg} deg')
        if not b.ax_min_mps2 <= x0[7] <= b.ax_max_mps2:
            raise ConfigError(f'mpc.x_init: initial ax {x0[7]} m/s^2 is outside '
                              f'[{b.ax_min_mps2}, {b.ax_max_mps2}]')

    def _check_area_size(self) -> None:
        """Refuse an area too small to turn in, or to hold a drive (one line, no solver run).

        A drive needs room to turn back both ways at the terminal turning radius ``R``
        (:func:`mpc_planner_node.ocp.terminal_radius`): the area's largest inscribed circle,
        no-go zones avoided, must be at least ``4 R + 2 margin`` across (38 m with the paper's
        car; the paper's track has 70 m).
        """
        t, b = self.track, self.bounds
        r_min = self.vehicle.wheelbase_m / math.tan(math.radians(b.delta_max_deg))
        need = 2 * t.margin_m + 2 * r_min
        if t.shape.is_axis_aligned_rectangle():
            x0, y0, x1, y1 = t.shape.bounds
            for name, size in (('length_x_m', x1 - x0), ('width_y_m', y1 - y0)):
                if size < need:
                    raise ConfigError(
                        f'track.{name}: the track is too small: {size:g} m, but turning at the '
                        f'steering limit ({b.delta_max_deg} deg, radius {r_min:.1f} m) with the '
                        f'{t.margin_m} m margin needs at least {need:.1f} m')
        radius = (self.solver.terminal_radius_m if self.solver.terminal_radius_m is not None
                  else 1.25 * r_min)
        hold = 4 * radius + 2 * t.margin_m
        across = 2 * t.shape.inscribed_radius()
        if across < hold - 0.1:
            where = t.shape.source or 'the area'
            raise ConfigError(
                f'track: {where} is too small to hold a drive: its largest inscribed circle '
                f'(no-go zones avoided) is {across:.1f} m across, but turning back both ways at '
                f'R = {radius:.1f} m with the {t.margin_m:g} m margin needs {hold:.1f} m')

    def _check_start(self, x0: tuple[float, ...]) -> None:
        """Refuse a start pose outside the area (with its margin) or in a no-go zone."""
        t = self.track
        area = t.shape
        if area.is_axis_aligned_rectangle():
            bx0, by0, bx1, by1 = area.bounds
            lo = t.margin_m
            if not (bx0 + lo <= x0[0] <= bx1 - lo and by0 + lo <= x0[1] <= by1 - lo):
                raise ConfigError(
                    f'mpc.x_init: the start ({x0[0]}, {x0[1]}) m is outside the track '
                    f'[{bx0 + lo:g}, {bx1 - lo:g}] x [{by0 + lo:g}, {by1 - lo:g}] m (edges minus '
                    'margin)')
            return
        for i, hole in enumerate(area.holes):
            from shapely import Point, Polygon

            if Polygon(hole).intersects(Point(x0[0], x0[1]).buffer(t.margin_m)):
                raise ConfigError(f'mpc.x_init: the start ({x0[0]:.1f}, {x0[1]:.1f}) m is in '
                                  f'no-go zone {i + 1} (or within its {t.margin_m:g} m margin)')
        d = float(area.edge_distance(x0[0], x0[1])[0])
        if d < t.margin_m:
            raise ConfigError(f'mpc.x_init: the start ({x0[0]:.1f}, {x0[1]:.1f}) m is outside the '
                              f'track: {d:.1f} m from its nearest edge, the margin is '
                              f'{t.margin_m:g} m')

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> PlannerConfig:
        """Build from a nested mapping (the YAML layout); missing keys keep the defaults.

        :raises ConfigError: an unknown section or key, or a bad value.
        """
        data = dict(data or {})
        sections = {'vehicle': VehicleParams, 'track': Track, 'weights': Weights,
                    'bounds': Bounds, 'mpc': MpcSettings, 'standstill': StandstillSettings,
                    'reference': ReferenceSettings, 'solver': SolverSettings}
        unknown = sorted(set(data) - set(sections))
        if unknown:
            raise ConfigError(f'planner config: unknown section(s) {unknown}; expected some of '
                              f'{sorted(sections)}')
        kwargs = {}
        for name, klass in sections.items():
            value = data.get(name)
            if value is not None and not isinstance(value, dict):
                raise ConfigError(f'{name}: expected a mapping, got {type(value).__name__}')
            if name == 'vehicle':
                try:
                    kwargs[name] = VehicleParams.from_dict(value)
                except VehicleParamError as e:
                    raise ConfigError(str(e)) from e
            else:
                if name == 'mpc' and value and 'x_init' in value:
                    if not isinstance(value['x_init'], (list, tuple)):
                        raise ConfigError(
                            'mpc.x_init: expected 8 values [X, Y, vx, vy, psi, r, delta, ax], '
                            f'got {value["x_init"]!r:.80}')
                    value = dict(value, x_init=tuple(value['x_init']))
                kwargs[name] = _from_dict(klass, name, value)
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """Return the nested mapping (YAML layout) of every value."""
        out = {}
        for f in fields(self):
            if f.name == 'track':
                out['track'] = self.track.to_dict()
                continue
            d = asdict(getattr(self, f.name))
            if 'x_init' in d:
                d['x_init'] = list(d['x_init'])
            out[f.name] = d
        return out

    def to_yaml(self) -> str:
        """Return the configuration as YAML text (round-trips through :func:`load_config`)."""
        import yaml

        return yaml.safe_dump(self.to_dict(), sort_keys=False)


def load_config(path: str | Path | None, area: str | Path | None = None,
                frame: str | None = None) -> PlannerConfig:
    """Read a planner YAML file (``None``: the defaults), optionally on another test area.

    The file may also be a ROS params file for the planner (``mpc_planner_node:
    ros__parameters: {planner: {...}}``) or have the sections under a top-level ``planner:``.

    A ``track.area`` file name is relative to the config file.

    :param area: an area file that replaces the config's area (``road2track plan --area``).
    :param frame: the metric frame of a GeoJSON area (``enu`` or ``utm``).
    :raises FileNotFoundError: the file does not exist.
    :raises ConfigError: the YAML is malformed, a key is given twice (two ``bounds:``
        sections) or a value is bad (named in the message, with the file and line).
    """
    data = _read_config(path) if path is not None else {}
    track = dict(data.get('track') or {}) if isinstance(data.get('track'), dict) else None
    if track is not None and track.get('area') and path is not None:
        track['area'] = str(Path(path).parent / str(track['area']))
    if area is not None or frame is not None:
        track = dict(track or {})
        if area is not None:
            track.pop('polygon', None)
            track['area'] = str(area)
        if frame is not None:
            track['frame'] = frame
    if track is not None:
        data = dict(data, track=track)
    try:
        return PlannerConfig.from_dict(data)
    except ConfigError as e:
        raise ConfigError(f'{path}: {e}' if path is not None else str(e)) from e


def _read_config(path: str | Path) -> dict[str, Any]:
    """Return the sections of a planner YAML file (see :func:`load_config`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'planner config not found: {path}')
    try:
        data = yamlio.load_file(path) or {}
    except yamlio.YamlError as e:  # names the file and the line (a duplicate key, too)
        raise ConfigError(str(e)) from e
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of sections, got {type(data).__name__}')
    if 'planner' in data and isinstance(data['planner'], dict):
        data = data['planner']
    return data
