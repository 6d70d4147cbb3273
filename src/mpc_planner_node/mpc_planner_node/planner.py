"""The receding-horizon planner: a preprocessed reference in, a track plan out.

At every step ``k`` (time ``k Ts``) the MPC (:mod:`mpc_planner_node.ocp`) is solved at the
simulated car's state for the reference over the next ``Np`` steps, the first input is applied
to the bicycle model for one ``Ts`` (RK4), the solution is shifted as the next warm start.  The
plan is that closed-loop trajectory on the constant ``Ts`` grid, time-aligned with the
reference.

Standstills (paper, section "Standstill sections"): the MPC keeps ``vx >= 1 m/s``, so stops
found in the reference (:func:`mpc_planner_node.reference.find_stops`) are inserted: when the car
at speed ``v0`` is ``t_d = round(v0 / a_desired, 1)`` before the reference comes to rest, it
brakes at the constant ``a = -v0 / t_d`` along the path the MPC has just predicted, stands for
the reference's standstill, then pulls away at ``a = v_end / round(v_end / a_desired, 1)`` along
the rest of that path (``v_end = v0``, less if that would use more than half of the predicted
path), and the MPC resumes from there with a cold start.  Speed and distance follow
``v(t+1) = v(t) + a T``, ``s(t+1) = s(t) + v(t) T + a T^2 / 2`` (the exact constant-acceleration
kinematics; the paper prints ``v(t+1) T`` in the distance, which double-counts the acceleration
term), and ``s`` is interpolated on the predicted path for ``X, Y, psi``.

Dose matching (``reference.dose_match``, not in the paper): the MPC's trade-offs (edges, the
speed floor, steering limits) make a plan that tracks the reference fall short of the road's
MSDV, by about 14 % per axis on the real drive.  :class:`mpc_planner_node.dose.DoseGain` scales
the tracked ``ax`` and ``ay``, per axis and octave band, so that the plan's running dose follows
the road's (the unfiltered reference, Wf), within ``[1 / dose_gain_max, dose_gain_max]``.  The
broadband gains over time are part of the plan (extras ``gain_x``, ``gain_y``) and of the
report.

Area frame: the MPC plans in the area's canonical pose (:mod:`mpc_planner_node.area_frame`:
long side along x, bounding box at the origin; the identity on the paper's rectangle and any
area already so oriented), so a turned rectangle takes the paper's box bounds and weights.  The
start pose goes in by the rigid motion, the plan's ``X, Y, psi`` come back by its inverse; the
plan records the configured area, and every check runs on the final plan against it.

Failed steps: a failed QP is retried with the un-tightened bounds; if that fails the step is
recovered in bounded time (:meth:`mpc_planner_node.ocp.RtiSolver.step`: the QP without the later
stages' position bounds, then from a fresh rollout); if that fails the previous solution's next
input is applied (fallback).  All are counted in :class:`PlanStats`, recoveries with their
time.  After
planning every point is checked against the track (with the margin) and the speed bounds
(:func:`check_plan`); the violations are returned, never hidden.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
import math
import time
from typing import TYPE_CHECKING

import numpy as np

from mpc_planner_node.area_frame import AreaFrame
from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.dose import BandDoseGain, DoseGain
from mpc_planner_node.ocp import make_solver
from mpc_planner_node.reference import (
    EndEvent,
    Reference,
    ReferenceDataError,
    StopEvent,
    find_end,
    find_stops,
)
from road2track_core import TrackPlan
from road2track_core.area import Area
from road2track_core.vehicle import IAX, IDELTA, IPSI, IR, IVX, IVY, IX, IY, NX

if TYPE_CHECKING:
    from mpc_planner_node.ocp import StepStats

#: Phase codes of plan points.
PHASE_MPC, PHASE_BRAKE, PHASE_STOP, PHASE_PULL_AWAY = 0, 1, 2, 3

ProgressFn = Callable[[int, int], None]


@dataclass
class PlanStats:
    """How the planning went (part of the report)."""

    n_points: int = 0
    mpc_steps: int = 0
    failed_steps: int = 0
    retried_steps: int = 0
    recovered_steps: int = 0
    fallback_steps: int = 0
    stops_found: int = 0
    stops_inserted: int = 0
    step_time_s: list[float] = field(default_factory=list)
    lin_time_s: list[float] = field(default_factory=list)
    qp_time_s: list[float] = field(default_factory=list)
    recovery_time_s: list[float] = field(default_factory=list)
    #: interior-point iterations of each step's QPs (see ``StepStats.qp_iterations``)
    qp_iterations: list[int] = field(default_factory=list)
    build_time_s: float = 0.0
    wall_time_s: float = 0.0
    solver: str = ''
    violations: list[str] = field(default_factory=list)
    #: ``(t_s, what, solver status)`` of every retried or failed step
    events: list[tuple[float, str, str]] = field(default_factory=list)

    def count(self, st: StepStats, step_time_s: float, t_s: float) -> None:
        """Count one MPC step ``st`` (at plan time ``t_s``) that took ``step_time_s``."""
        self.step_time_s.append(step_time_s)
        self.lin_time_s.append(st.t_lin_s)
        self.qp_time_s.append(st.t_qp_s)
        self.qp_iterations.append(st.qp_iterations)
        self.mpc_steps += 1
        self.retried_steps += int(st.retried)
        self.recovered_steps += int(st.recovered)
        self.fallback_steps += int(st.fallback)
        self.failed_steps += int(not st.ok)
        if st.recovered:
            self.recovery_time_s.append(st.t_recovery_s)
        if st.retried or not st.ok:
            what = 'fallback' if st.fallback else 'recovered' if st.recovered else 'retried'
            self.events.append((t_s, what, st.qp_status))

    def summary(self) -> dict:
        """Return a JSON-able summary (times in ms)."""
        def pct(a: list[float], q: float) -> float | None:
            return float(np.percentile(a, q) * 1e3) if a else None

        d = {k: v for k, v in asdict(self).items()
             if k not in ('step_time_s', 'lin_time_s', 'qp_time_s', 'recovery_time_s',
                          'qp_iterations')}
        d.update({
            'step_ms_median': pct(self.step_time_s, 50), 'step_ms_p95': pct(self.step_time_s, 95),
            'step_ms_max': pct(self.step_time_s, 100),
            'linearise_ms_median': pct(self.lin_time_s, 50),
            'qp_ms_median': pct(self.qp_time_s, 50),
            'qp_iterations_median': (float(np.median(self.qp_iterations))
                                     if self.qp_iterations else None),
            'recovery_ms_max': pct(self.recovery_time_s, 100),
        })
        return d


@dataclass
class PlanResult:
    """A plan, the reference it tracks on the same grid, and the statistics."""

    plan: TrackPlan
    ax_ref: np.ndarray
    ay_ref: np.ndarray
    phase: np.ndarray
    states: np.ndarray
    stats: PlanStats
    stops: list[StopEvent]
    #: the reference resampled but unfiltered (the road's ISO 2631-1 dose), if known
    ax_raw: np.ndarray | None = None
    ay_raw: np.ndarray | None = None
    #: the road's yaw rate [rad/s] and speed [m/s] on the plan grid, if the reference has them
    yaw_rate_road: np.ndarray | None = None
    v_road: np.ndarray | None = None


def _ref_window(ax: np.ndarray, ay: np.ndarray, k: int, n: int,
                gain: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Return the 2 x (n+1) reference from step k (times ``gain``), zero past the end."""
    out = np.zeros((2, n + 1))
    m = max(0, min(n + 1, len(ax) - k))
    out[0, :m] = ax[k:k + m] * gain[0]
    out[1, :m] = ay[k:k + m] * gain[1]
    return out


def _stop_profile(v0: float, v1: float, a_desired: float, ts: float) -> tuple[np.ndarray, float]:
    """Return the speeds after each step of a constant-acceleration change ``v0 -> v1``.

    ``t = round(|v1 - v0| / a_desired, 1)`` (a multiple of ``ts``, at least one step), then
    ``a = (v1 - v0) / t``.
    """
    dur = max(ts, round(abs(v1 - v0) / a_desired / ts) * ts)
    steps = int(round(dur / ts))
    a = (v1 - v0) / dur
    v = v0 + a * ts * np.arange(1, steps + 1)
    v[-1] = v1
    return v, a


class _PathOnPrediction:
    """The MPC's predicted path, parametrised by arc length."""

    def __init__(self, pred: np.ndarray) -> None:
        xy = pred[:, [IX, IY]]
        ds = np.hypot(*np.diff(xy, axis=0).T)
        keep = np.concatenate([[True], ds > 1e-9])
        self.pred = pred[keep]
        self.s = np.concatenate([[0.0], np.cumsum(ds[ds > 1e-9])])
        self.psi = np.unwrap(self.pred[:, IPSI])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s: float) -> np.ndarray:
        """Return the interpolated predicted state at arc length ``s`` (extrapolated straight)."""
        p = self.pred
        if s <= self.s[-1] or len(self.s) < 2:
            out = np.array([np.interp(s, self.s, p[:, i]) for i in range(NX)])
            out[IPSI] = np.interp(s, self.s, self.psi)
            return out
        out = p[-1].copy()
        extra = s - self.s[-1]
        out[IX] += extra * math.cos(self.psi[-1])
        out[IY] += extra * math.sin(self.psi[-1])
        out[IPSI] = self.psi[-1]
        return out


def _stop_due(ev: StopEvent, k: int, x: np.ndarray, ts: float) -> bool:
    """True if braking for ``ev`` from state ``x`` must begin at point ``k``.

    Decided one step early (``k T + t_brake``): the rest may begin up to a step late. Deciding
    it a step later (``(k + 1) T``) put the broadband dose controller into the corner trap on
    a 90 s urban drive (156 failed steps; ``test_bridge_closed_loop``).
    """
    t_brake = max(ts, round(float(x[IVX]) / ev.decel_mps2 / ts) * ts)
    return k * ts + t_brake >= ev.t_start_s - 1e-9


def plan_reference(ref: Reference, cfg: PlannerConfig, progress: ProgressFn | None = None,
                   solver=None, plan_id: str = 'plan') -> PlanResult:
    """Plan ``ref`` (already preprocessed to ``cfg.mpc.ts_s``) onto the track.

    :param ref: output of :func:`mpc_planner_node.reference.preprocess` (or ``average``).
    :param cfg: planner configuration.
    :param progress: called as ``progress(done_steps, total_steps)`` now and then.
    :param solver: a prebuilt solver from :func:`mpc_planner_node.ocp.make_solver` (reuse
        between plans); built from ``cfg`` when ``None``, or from the canonical config
        (:func:`planning_config`) when the area is not in its canonical pose and ``solver``
        was built for another area.
    :param plan_id: id written into the plan.
    :raises mpc_planner_node.reference.ReferenceDataError: the reference grid differs from
        ``Ts``.
    """
    ts = cfg.mpc.ts_s
    if abs(float(ref.t_s[1] - ref.t_s[0]) - ts) > 1e-9:
        raise ReferenceDataError(f'plan_reference: the reference step is '
                             f'{ref.t_s[1] - ref.t_s[0]:g} s, the planner step {ts:g} s; '
                             'preprocess the reference first')
    t_wall = time.perf_counter()
    frame = AreaFrame.of(cfg.track.shape)
    pcfg = planning_config(cfg, frame)
    if solver is None or (pcfg is not cfg and solver.cfg.track.shape != pcfg.track.shape):
        solver = make_solver(pcfg)
    stats = PlanStats(solver=cfg.solver.method + (
        f'/{cfg.solver.qp_solver}' if cfg.solver.method == 'rti' else ''),
        build_time_s=getattr(solver, 'build_time_s', 0.0))
    b = cfg.bounds
    stops = find_stops(ref, cfg.standstill, decel_max_mps2=-b.ax_min_mps2,
                       accel_max_mps2=b.ax_max_mps2)
    stats.stops_found = len(stops)
    end = find_end(ref, cfg.standstill, (b.vx_min_mps, b.vx_max_mps),
                   decel_max_mps2=-b.ax_min_mps2, accel_max_mps2=b.ax_max_mps2)
    total = len(ref.t_s)
    ax_ref, ay_ref = ref.ax_mps2, ref.ay_mps2
    tr = _Trace.empty(total)
    gains = _drive(ref, (stops, end), _dose_gain(ref, cfg), solver, pcfg, tr, stats, progress)
    tr.states = frame.states_from_canonical(tr.states)
    stats.n_points = total
    plan = tr.plan(ts, plan_id, ax_ref, ay_ref, gains, area=cfg.track.shape)
    stats.violations = check_plan(plan, tr.phase, cfg)
    stats.wall_time_s = time.perf_counter() - t_wall
    if progress is not None:
        progress(total, total)
    return PlanResult(plan=plan, ax_ref=ax_ref, ay_ref=ay_ref, phase=tr.phase, states=tr.states,
                      stats=stats, stops=stops, ax_raw=ref.ax_raw_mps2, ay_raw=ref.ay_raw_mps2,
                      yaw_rate_road=ref.yaw_rate_radps, v_road=ref.v_mps)


def _dose_gain(ref: Reference, cfg: PlannerConfig) -> DoseGain:
    """Return the dose controller of ``ref`` (``reference.dose_*``; see the module docstring)."""
    rs = cfg.reference
    ax_ref, ay_ref = ref.ax_mps2, ref.ay_mps2
    road = (ax_ref if ref.ax_raw_mps2 is None else ref.ax_raw_mps2,
            ay_ref if ref.ay_raw_mps2 is None else ref.ay_raw_mps2)
    return (BandDoseGain if rs.dose_bands else DoseGain)(
        road, (ax_ref, ay_ref), cfg.mpc.ts_s, rs.dose_gain_max, rs.dose_warmup_s,
        enabled=rs.dose_match, horizon_s=rs.dose_horizon_s, memory_s=rs.dose_memory_s,
        ay_max=math.inf if rs.dose_ay_max_mps2 is None else rs.dose_ay_max_mps2)


def planning_config(cfg: PlannerConfig, frame: AreaFrame) -> PlannerConfig:
    """Return ``cfg`` in the area's canonical pose ``frame`` (``cfg`` itself if the identity).

    The area and the start pose ``mpc.x_init`` are moved by the rigid motion
    (:mod:`mpc_planner_node.area_frame`); everything else is the same.
    """
    if frame.is_identity:
        return cfg
    x0 = frame.pose_to_canonical(cfg.mpc.x_init)
    track = replace(cfg.track, area=None, polygon=frame.area(cfg.track.shape).to_dict())
    out = replace(cfg, track=track, mpc=replace(cfg.mpc, x_init=x0))
    if out.mpc.x_init != x0:  # the paper's start value by chance: auto_start took over
        object.__setattr__(out, 'mpc', replace(out.mpc, x_init=x0))
    return out


def _drive(ref: Reference, events: tuple[list[StopEvent], EndEvent | None], dose: DoseGain,
           solver, cfg: PlannerConfig, tr: _Trace, stats: PlanStats,
           progress: ProgressFn | None) -> np.ndarray:
    """Drive the MPC along ``ref`` into ``tr``, inserting the stops and the end ``events``.

    Returns the dose gains.
    """
    stops, end = events
    ts, n = cfg.mpc.ts_s, cfg.mpc.horizon
    wheelbase = cfg.vehicle.wheelbase_m
    total = len(ref.t_s)
    gains = np.ones((total, 2))
    x = np.array(cfg.mpc.x_init, dtype=float)
    solver.reset(x)
    if progress is not None:
        progress(0, total)
    k = 0
    next_stop = 0
    last_progress = -1
    while k < total:
        # skip stops that are already behind us (too close to the start to be inserted)
        while next_stop < len(stops) and stops[next_stop].t_start_s < k * ts - 1e-9:
            next_stop += 1
        dose.update(k, tr.ax, tr.ay)
        gains[k:] = dose.gain
        t0 = time.perf_counter()
        st = solver.step(x, dose.command(k, n))
        stats.count(st, time.perf_counter() - t0, round(k * ts, 3))
        tr.record(k, x, wheelbase)
        if end is not None and next_stop >= len(stops) and _end_due(end, k, x, solver, cfg):
            k = _insert_end(k, x, end, solver, cfg, tr)
        elif next_stop < len(stops) and _stop_due(stops[next_stop], k, x, ts):
            k, s_used = _insert_stop(k, x, stops[next_stop], solver, cfg, tr)
            stats.stops_inserted += 1
            next_stop += 1
            if k < total:
                x = tr.states[k].copy()
                solver.resume_along(x, s_used)
        else:
            u0 = solver.u0
            x = solver.simulate(x, u0)
            solver.shift()
            k += 1
        if progress is not None and k // 50 != last_progress:
            last_progress = k // 50
            progress(min(k, total), total)
    return gains


@dataclass
class _Trace:
    """The plan being built: plant states, phases and the plan's point values."""

    states: np.ndarray
    phase: np.ndarray
    v: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    curv: np.ndarray

    @classmethod
    def empty(cls, total: int) -> _Trace:
        return cls(np.zeros((total, NX)), np.zeros(total, dtype=np.int8),
                   *(np.zeros(total) for _ in range(4)))

    def plan(self, ts: float, plan_id: str, ax_ref: np.ndarray, ay_ref: np.ndarray,
             gains: np.ndarray, area: Area | None = None) -> TrackPlan:
        """Return the plan of the trace (with the reference and dose gains as extras)."""
        st = self.states
        return TrackPlan(
            t_s=np.arange(len(self.v)) * ts, x_m=st[:, IX], y_m=st[:, IY],
            psi_rad=np.arctan2(np.sin(st[:, IPSI]), np.cos(st[:, IPSI])), v_mps=self.v,
            ax_mps2=self.ax, ay_mps2=self.ay,
            curvature_1pm=self.curv, stop=self.phase == PHASE_STOP, ts_s=ts, plan_id=plan_id,
            extras={'phase': self.phase.astype(float), 'ax_ref': ax_ref.copy(),
                    'ay_ref': ay_ref.copy(), 'vy': st[:, IVY], 'yaw_rate': st[:, IR],
                    'delta': st[:, IDELTA], 'gain_x': gains[:, 0], 'gain_y': gains[:, 1]},
            area=area)

    def place(self, idx: int, p: np.ndarray, v: float, a: float, ph: int,
              wheelbase: float) -> None:
        """Store point ``idx`` at the predicted state ``p``, driven at ``v`` and ``a``."""
        self.states[idx] = p
        self.states[idx, IVX] = v
        scale = v / max(float(p[IVX]), 1e-6)
        self.states[idx, IVY] = p[IVY] * scale
        self.states[idx, IR] = p[IR] * scale
        self.states[idx, IAX] = a
        self.phase[idx] = ph
        self.v[idx] = v
        self.ax[idx] = a
        self.curv[idx] = p[IDELTA] / wheelbase
        self.ay[idx] = v * v * self.curv[idx]

    def record(self, k: int, x: np.ndarray, wheelbase: float) -> None:
        """Store the MPC-driven plant state ``x`` as point ``k``."""
        self.states[k] = x
        self.v[k] = x[IVX]
        self.ax[k] = x[IAX]
        self.curv[k] = x[IDELTA] / wheelbase
        self.ay[k] = x[IVX] ** 2 * self.curv[k]


def _end_target(ev: EndEvent, v0: float, path_length: float, cfg: PlannerConfig
                ) -> tuple[float, float]:
    """Return the speed [m/s] and rate [m/s^2] of the end's speed change from ``v0``.

    The points are placed on the path the MPC predicts, so the change must fit into 90 % of
    it: the desired rate of ``ev`` is raised (within the ``ax`` bounds) until it does.  A
    speed-up ends no faster than leaves room on that path, after it, to stop at the end's
    deceleration (the car stops after the plan's end; the predicted path is inside the track).
    """
    room = max(0.9 * path_length, 1e-3)
    up = ev.v_end_mps > v0
    bound = cfg.bounds.ax_max_mps2 if up else -cfg.bounds.ax_min_mps2
    v_end = ev.v_end_mps
    if up:
        v_fit = math.sqrt((room + v0 ** 2 / (2.0 * bound))
                          / (1.0 / (2.0 * bound) + 1.0 / (2.0 * ev.decel_mps2)))
        v_end = max(v0, min(v_end, v_fit))
    rate = ev.accel_mps2 if up else ev.decel_mps2
    return v_end, min(max(rate, abs(v_end ** 2 - v0 ** 2) / (2.0 * room)), bound)


def _end_due(ev: EndEvent, k: int, x: np.ndarray, solver, cfg: PlannerConfig) -> bool:
    """True if the speed change that ends the plan (``ev``) must begin at point ``k``.

    Never while the speed is within 0.05 m/s of a moving end: the MPC drives to the end.
    """
    ts = cfg.mpc.ts_s
    v0 = float(x[IVX])
    dv = ev.v_end_mps - v0
    if ev.v_end_mps > 0 and abs(dv) < 0.05:
        return False
    slowest = abs(dv) / min(ev.accel_mps2, ev.decel_mps2)
    if k * ts + slowest + ts < ev.t_done_s:
        return False  # not yet, whatever the rate (spares the prediction's conversion)
    v_end, rate = _end_target(ev, v0, _PathOnPrediction(solver.predicted_states()).length,
                              cfg)
    return k * ts + max(ts, round(abs(v_end - v0) / rate / ts) * ts) >= ev.t_done_s - 1e-9


def _insert_end(k: int, x: np.ndarray, ev: EndEvent, solver, cfg: PlannerConfig,
                tr: _Trace) -> int:
    """Fill the points after ``k`` with the plan's end: a speed change to ``ev.v_end_mps``.

    At a constant rate along the path the MPC has just predicted (:func:`_end_target`), done
    by ``ev.t_done_s`` (faster if the time left is shorter, within the ``ax`` bounds),
    then, for a standstill, standing to the last point.  Returns the number of points.
    """
    total, ts = len(tr.v), cfg.mpc.ts_s
    b = cfg.bounds
    path = _PathOnPrediction(solver.predicted_states())
    v0 = float(x[IVX])
    v_end, rate = _end_target(ev, v0, path.length, cfg)
    dv = v_end - v0
    left = max(ts, ev.t_done_s - k * ts)
    rate = min(max(rate, abs(dv) / left), b.ax_max_mps2 if dv > 0 else -b.ax_min_mps2)
    speeds, a = _stop_profile(v0, v_end, rate, ts)
    phase = PHASE_PULL_AWAY if dv > 0 else PHASE_BRAKE
    s, v_prev = 0.0, v0
    for idx in range(k + 1, total):
        j = idx - k - 1
        v, acc, ph = ((float(speeds[j]), a, phase) if j < len(speeds)
                      else (v_end, 0.0, PHASE_STOP if v_end == 0 else phase))
        s += max(0.0, v_prev * ts + 0.5 * acc * ts * ts)
        v_prev = v
        tr.place(idx, path.at(s), v, acc, ph, cfg.vehicle.wheelbase_m)
    return total


def _insert_stop(k: int, x: np.ndarray, ev: StopEvent, solver, cfg: PlannerConfig,
                 tr: _Trace) -> tuple[int, float]:
    """Fill the brake / stand / pull-away points after point ``k``.

    Returns the index the MPC resumes at and how far along the prediction it is [m].
    """
    total = len(tr.v)
    ts = cfg.mpc.ts_s
    wheelbase = cfg.vehicle.wheelbase_m
    path = _PathOnPrediction(solver.predicted_states())
    v0 = float(x[IVX])
    v_brake, a_brake = _stop_profile(v0, 0.0, ev.decel_mps2, ts)
    v_end = _pull_away_speed(v0, v0 ** 2 / (2 * abs(a_brake)), path.length, ev, cfg)
    v_pull, a_pull = _stop_profile(0.0, v_end, ev.accel_mps2, ts)
    t_rest_start = (k + len(v_brake)) * ts
    n_stand = max(0, int(round((ev.t_end_s - t_rest_start) / ts)))
    s = 0.0
    v_prev = v0
    idx = k

    def put(v: float, a: float, ph: int) -> None:
        nonlocal idx, s, v_prev
        idx += 1
        if idx >= total:
            return
        s_new = s + v_prev * ts + 0.5 * a * ts * ts if ph != PHASE_STOP else s
        s = max(s, s_new)
        v_prev = v
        tr.place(idx, path.at(s), v, a, ph, wheelbase)

    for v in v_brake:
        put(float(v), a_brake, PHASE_BRAKE)
    for _ in range(n_stand):
        put(0.0, 0.0, PHASE_STOP)
    for v in v_pull:
        put(float(v), a_pull, PHASE_PULL_AWAY)
    # the state the MPC resumes from: the last pull-away point (still accelerating, a_pull)
    resume = idx if idx < total else total
    if resume < total:
        tr.states[resume, IAX] = min(a_pull, cfg.bounds.ax_max_mps2)
    return resume, s


def _pull_away_speed(v0: float, d_brake: float, path_length: float, ev: StopEvent,
                     cfg: PlannerConfig) -> float:
    """Return the speed to pull away to after a stop (braking from ``v0`` took ``d_brake``).

    ``v0`` if the first half of the predicted path has room for it, else what fits: the MPC
    resumes with the rest of the prediction (known to stay inside) ahead of it.
    """
    room = 0.5 * path_length - d_brake
    v_end = v0
    if v_end ** 2 / (2 * ev.accel_mps2) > room:
        v_end = math.sqrt(max(room, 0.0) * 2 * ev.accel_mps2)
    return min(max(v_end, cfg.bounds.vx_min_mps + cfg.solver.tighten_mps),
               cfg.bounds.vx_max_mps)


def margin_points(plan: TrackPlan, cfg: PlannerConfig) -> np.ndarray:
    """Return the indices of the plan's points closer than ``track.margin_m`` to an edge.

    No-go zones included; empty for a plan with non-finite positions (reported apart).
    """
    if not np.all(np.isfinite(plan.x_m)) or not np.all(np.isfinite(plan.y_m)):
        return np.zeros(0, dtype=int)
    d = cfg.track.shape.edge_distance(plan.x_m, plan.y_m)
    return np.flatnonzero(d < cfg.track.margin_m - 1e-6)


def _area_violations(plan: TrackPlan, cfg: PlannerConfig) -> list[str]:
    """Return the points closer than ``track.margin_m`` to an edge, no-go zones included."""
    from shapely import Polygon, contains_xy

    area, m = cfg.track.shape, cfg.track.margin_m
    bad = margin_points(plan, cfg)
    if not bad.size:
        return []
    i = int(bad[0])
    d_i = float(area.edge_distance(plan.x_m[i:i + 1], plan.y_m[i:i + 1])[0])
    where = 'inside its margin' if area.contains(plan.x_m[i], plan.y_m[i]) else 'outside the area'
    for z, hole in enumerate(area.holes):
        if contains_xy(Polygon(hole).buffer(m), plan.x_m[i], plan.y_m[i]):
            where = f'in no-go zone {z + 1} or its margin'
    return [f'{bad.size} point(s) closer than the {m:g} m margin to an edge (first at t = '
            f'{plan.t_s[i]:.1f} s: ({plan.x_m[i]:.2f}, {plan.y_m[i]:.2f}) m, {d_i:.3f} m from '
            f'the nearest edge, {where})']


def check_plan(plan: TrackPlan, phase: np.ndarray, cfg: PlannerConfig) -> list[str]:
    """Return the guarantee violations of ``plan`` (empty when it is fine).

    Checked: every point inside the area at least the margin from every edge, no-go zones
    included; speed within the bounds while the
    MPC drives (brake / stand / pull-away points go below the floor by design, and must be
    within ``[0, vx_max]``); a constant-rate time grid; finite values.
    """
    out = []
    eps = 1e-6
    arrays = {'t': plan.t_s, 'X': plan.x_m, 'Y': plan.y_m, 'psi': plan.psi_rad,
              'v': plan.v_mps, 'ax': plan.ax_mps2, 'ay': plan.ay_mps2}
    for name, arr in arrays.items():
        if not np.all(np.isfinite(arr)):
            out.append(f'{name} has non-finite values')
    out += _area_violations(plan, cfg)
    b = cfg.bounds
    driving = phase == PHASE_MPC
    v = plan.v_mps
    v_tol = 1e-3  # m/s: the QP meets its bounds to its tolerance, not to the last bit
    bad = np.flatnonzero(driving & ((v < b.vx_min_mps - v_tol) | (v > b.vx_max_mps + v_tol)))
    if bad.size:
        i = int(bad[0])
        out.append(f'{bad.size} driving point(s) with speed outside [{b.vx_min_mps:g}, '
                   f'{b.vx_max_mps:g}] m/s (first at t = {plan.t_s[i]:.1f} s: {v[i]:.4f} m/s)')
    bad = np.flatnonzero(~driving & ((v < -eps) | (v > b.vx_max_mps + eps)))
    if bad.size:
        out.append(f'{bad.size} stop-profile point(s) with speed outside [0, {b.vx_max_mps:g}]')
    dt = np.diff(plan.t_s)
    if dt.size and np.max(np.abs(dt - plan.ts_s)) > 1e-9:
        out.append('the time grid is not constant')
    return out
