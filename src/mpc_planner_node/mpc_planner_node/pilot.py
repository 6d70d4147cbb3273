"""Correct a plan from pilot runs: the ride the participant feels, not the plan, gets the dose.

A test-track team drives a plan once without a participant (a *pilot run*), looks at what the
car did and corrects.  The vehicle's own path follower changes the motion: the simulated pure
pursuit cuts the corners of the plan and smooths ``a_y`` (the ride's MSDV_y is 10-20 % below the
plan's), and its speed controller adds longitudinal motion; a real car's follower does
something else.  This module measures that change on a recorded pilot run and writes it back
into the planner's targets.

**Method: the car's dose transfer, identified and pre-compensated (iterated over pilots).**
For each axis (``x``, ``y``), each frequency band (the octave bands of
:mod:`motion_sickness.fidelity`, 0.0625-1 Hz, plus below and above) and each stretch of time
(frames of :attr:`PilotSettings.frame_s`, half overlapping), the Wf-weighted energy of the ride
is divided by that of the plan the car drove: ``H = E_ride / E_plan``.  The ride is put on the
plan's time by where the car was (each state's position matched to the plan's path, forward
only), so a car that falls behind the plan's clock, or stands longer at a stop, is compared
with the right stretch of the plan.  Energies come from a short-time Fourier transform (Hann,
half overlap), and sparse estimates are pulled towards the band's and the axis' whole-record
ratio (a frame or band with little energy says little).  The corrected reference is the road
scaled, per axis, band and frame, by ``C = sqrt(m / H)`` in amplitude, bounded to
``[1 / gain_max, gain_max]``; ``m = E_target / E_plan`` is what the planner itself fell short of
its target in the pilot's plan (its own part of the error).  The planner's dose matching then
aims the plan at the corrected dose (``reference.dose_match``), so the ride that loses ``H``
delivers the road's.  A second pilot of the corrected plan measures ``H`` again on a plan
closer to the next one, and the correction is recomputed from it (with ``m`` against that
plan's corrected target), so the iteration converges as the plan stops changing: iterative
learning control on the planner's dose targets.  The ride outside the plan (the car stopping
after the plan's end) is part of the participant's dose: the target is the road's energy less
the pilot's outside-the-plan energy (at most :data:`MAX_REST_SHARE` of it), so the whole
recording, not only the ride during the plan, meets the road.

Why this method: the follower is unknown (every car's is different), so a model of it would
have to be identified anyway, and a pure-pursuit model would be wrong for the next car.  Dose
ratios need no model and are robust to the small lags between plan and ride that make a
sample-by-sample ILC on the acceleration signals fight the follower's delay; the per-band and
per-frame resolution keeps the corrected plan's motion like the road's (a single gain per axis
would reproduce the total while boosting the wrong band).  The planner still produces the plan,
so every guarantee it checks (track margin, speed bounds, dose-gain bounds) holds for the
corrected plan as for any other.

Plain Python and numpy/scipy (no ROS); :func:`read_pilot_run` reads a recording with the
suite's MCAP reader.  For a notebook::

    from mpc_planner_node.pilot import read_pilot_run, correction_from_pilots
    run = read_pilot_run('pilot_run/')
    corr = correction_from_pilots(reference, [run])
    corrected = corr.apply(reference)
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np

from motion_sickness import FidelitySettings, compare, weighted_signals
from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.dose import limit_boost
from mpc_planner_node.errors import Error
from mpc_planner_node.fidelity import fidelity_report
from mpc_planner_node.pilot_limits import plan_within_limits
from mpc_planner_node.reference import Reference, average, preprocess, read_reference
from road2track_core import ConfigError as _SuiteConfigError
from road2track_core import Param, PlanError, check_fields, plan_from_points
from road2track_core import io as mcap_io
from road2track_core.io import bag

#: Translational axes the correction works on (the dose targets of the study).
AXES = ('x', 'y')
#: The most of the road's energy the ride outside the plan may take from the plan's target
#: (10 %: the ride during the plan then stays within about 5 % of the road's MSDV).
MAX_REST_SHARE = 0.10


class PilotError(Error, _SuiteConfigError, ValueError):
    """A pilot run cannot be used: not a recording, not a run of a plan of this reference."""


#: The rows of :class:`PilotSettings` (``pilot.<field>``): the one source of each default,
#: description and range.
PILOT_PARAMS = tuple(
    Param(f'pilot.{name}', default, description, True, low, high, field=name)
    for name, default, description, low, high in (
        ('frame_s', 60.0, 'length of a time frame of the estimate [s]', 10.0, 600.0),
        ('gain_max', 1.5, 'the amplitude gain stays in [1 / gain_max, gain_max]', 1.0, 3.0),
        ('band_prior', 0.02, 'weight of the axis\' whole-record ratio in a band\'s estimate',
         0.0, 1.0),
        ('frame_prior', 1.0, 'weight of the band\'s ratio in a frame\'s estimate [frames]',
         0.0, 100.0),
        ('min_coverage', 0.95, 'least share of the plan the pilot must have driven', 0.0, 1.0),
        ('min_match', 0.5, 'least correlation of the pilot\'s plan with the reference', -1.0,
         1.0),
        ('moving_mps', 0.5, 'a state at this speed or more is matched by position [m/s]', 0.05,
         5.0),
        ('max_abs_ax_mps2', 4.1, 'the vehicle\'s |a_x| limit in a plan [m/s^2]', 0.1, 20.0),
        ('max_abs_ay_mps2', 4.5, 'the vehicle\'s |a_y| limit in a plan [m/s^2]', 0.1, 20.0),
        ('headroom', 0.85, 'the correction boosts the road no higher than this share of the '
         'limits', 0.1, 1.0)))


@dataclass(frozen=True)
class PilotSettings:
    """How the correction is estimated and bounded.

    :param frame_s: length of a time frame of the estimate [s] (frames overlap by half).
    :param gain_max: the correction's amplitude gain stays in ``[1 / gain_max, gain_max]``.
    :param band_prior: weight of the axis' whole-record ratio in a band's estimate, as a share
        of the axis' plan energy.
    :param frame_prior: weight of the band's ratio in a frame's estimate, in frames of average
        energy.
    :param min_coverage: least share of the plan the pilot must have driven.
    :param min_match: least correlation of the pilot's plan with the reference (a plan of
        another reference correlates near 0).
    :param moving_mps: a state at this speed or more is matched to the plan by position [m/s].
    :param max_abs_ax_mps2: the vehicle's limit of ``|a_x|`` in a plan (the CAN bridge's
        ``safety.max_abs_ax_mps2``, default 4.1) [m/s^2].
    :param max_abs_ay_mps2: the same for ``|a_y|`` (``safety.max_abs_ay_mps2``, 4.5) [m/s^2].
    :param headroom: the correction boosts the road no higher than this share of the limits
        (the plan overshoots its reference a little); the corrected plan is checked against the
        limits themselves.
    """

    frame_s: float = 60.0
    gain_max: float = 1.5
    band_prior: float = 0.02
    frame_prior: float = 1.0
    min_coverage: float = 0.95
    min_match: float = 0.5
    moving_mps: float = 0.5
    max_abs_ax_mps2: float = 4.1
    max_abs_ay_mps2: float = 4.5
    headroom: float = 0.85

    def __post_init__(self) -> None:
        check_fields(self, PILOT_PARAMS, PilotError, label='pilot settings: {field}')


@dataclass(frozen=True)
class PilotRun:
    """A recorded test-track run: the plan it drove and the car's states.

    :param source: where it was read from.
    :param plan: the plan recorded in the run (topic ``plan``), hash verified.
    :param t_s: state times [s], increasing.
    :param ax: longitudinal acceleration [m/s^2].
    :param ay: lateral acceleration [m/s^2].
    :param speed: speed [m/s] (NaN where not reported).
    :param x_m: track position X [m] (NaN without pose).
    :param y_m: track position Y [m] (NaN without pose).
    :param yaw_rate: yaw rate [rad/s] (NaN where not reported).
    """

    source: str
    plan: Any
    t_s: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    speed: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rate: np.ndarray


def _topic_key(topic: str) -> str | None:
    """Map a recorded topic to ``plan`` / ``vehicle/state`` (any namespace), else None."""
    t = topic.strip('/')
    if t == 'plan' or t.endswith('/plan'):
        return 'plan'
    if t == 'vehicle/state' or t.endswith('/vehicle/state'):
        return 'vehicle/state'
    return None


def _read_messages(path: Path) -> tuple[Any, list[tuple]]:
    """Return the last plan message and ``(t, ax, ay, v, x, y, has_pose, r)`` per state."""
    plan_msg, rows = None, []
    try:
        files = bag.mcap_files(path)
        for f in files:
            topics = [t for t in mcap_io.topic_types(f) if _topic_key(t)]
            for topic, m, log_ns in mcap_io.read_messages(f, topics=topics,
                                                          on_damage=lambda _t: None):
                if _topic_key(topic) == 'plan':
                    plan_msg = m
                    continue
                st = m.header.stamp
                t = st.sec + st.nanosec * 1e-9 if (st.sec or st.nanosec) else log_ns * 1e-9
                rows.append((t, m.ax_mps2, m.ay_mps2, m.speed_mps, m.x_m, m.y_m,
                             bool(m.has_pose), m.yaw_rate_radps))
    except (bag.BagError, mcap_io.McapReadError, FileNotFoundError) as e:
        raise PilotError(f'--pilot {path}: not a readable recording ({e})') from e
    except AttributeError as e:
        raise PilotError(f'--pilot {path}: vehicle/state is not a VehicleState ({e})') from e
    return plan_msg, rows


def read_pilot_run(path: str | Path) -> PilotRun:
    """Read a recorded test-track run (a bag folder or an MCAP file).

    :raises PilotError: not a recording, no plan recorded, a plan whose points do not match
        its recorded SHA-256, or fewer than 100 vehicle states.
    """
    path = Path(path)
    plan_msg, rows = _read_messages(path)
    if plan_msg is None:
        raise PilotError(f'--pilot {path}: no plan recorded (topic plan); a pilot run is a '
                         'recording of a test-track drive of a plan')
    try:
        plan = plan_from_points(list(plan_msg.points), ts_s=plan_msg.ts_s,
                                plan_id=str(plan_msg.plan_id),
                                declared_sha256=str(plan_msg.sha256), source=str(path)).verified()
    except PlanError as e:
        raise PilotError(f'--pilot {path}: its recorded plan is damaged ({e})') from e
    if len(rows) < 100:
        raise PilotError(f'--pilot {path}: {len(rows)} vehicle states, expected a whole drive')
    a = np.array(rows, dtype=float)
    order = np.argsort(a[:, 0], kind='stable')
    a = a[order]
    a = a[np.concatenate([[True], np.diff(a[:, 0]) > 0])]
    pose = a[:, 6] > 0.5
    xy = np.where(pose[:, None], a[:, 4:6], np.nan)
    return PilotRun(str(path), plan, a[:, 0], a[:, 1], a[:, 2], a[:, 3], xy[:, 0], xy[:, 1],
                    a[:, 7])


def check_plan_of_reference(run: PilotRun, ref: Reference, settings: PilotSettings) -> None:
    """Check that ``run`` drove a plan of ``ref`` (preprocessed, on the plan grid).

    The plan's time grid must be the reference's, and its ``a_x`` and ``a_y`` must follow the
    reference's (a plan tracks its reference; a plan of another drive correlates near 0).

    :raises PilotError: the message names the run, its plan and what differs.
    """
    plan = run.plan
    name = f'--pilot {run.source}: its plan {plan.plan_id} ({plan.sha256[:12]})'
    ts = float(ref.t_s[1] - ref.t_s[0])
    if abs(plan.ts_s - ts) > 1e-9 or abs(len(plan) - len(ref.t_s)) > 1:
        raise PilotError(f'{name} has {len(plan)} points of {plan.ts_s:g} s, the reference '
                         f'{len(ref.t_s)} of {ts:g} s: a plan of another reference or of '
                         'another --duration')
    n = min(len(plan), len(ref.t_s))
    a = np.concatenate([plan.ax_mps2[:n], plan.ay_mps2[:n]])
    b = np.concatenate([ref.ax_mps2[:n], ref.ay_mps2[:n]])
    r = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else 0.0
    if not r >= settings.min_match:
        raise PilotError(f'{name} does not follow this reference (correlation of a_x, a_y '
                         f'{r:.2f}, a plan of it has more than {settings.min_match:g}): a run '
                         'of another reference')


def plan_progress(run: PilotRun, settings: PilotSettings) -> np.ndarray:
    """Return the plan index (fractional, non-decreasing) the car was at, per state.

    Moving states are matched to the nearest moving plan point, searching forward from the
    last match (the track's paths cross; a match never jumps back); standstills, and states
    without pose, are interpolated in time between their neighbours.  Without any pose the
    car is assumed on the plan's clock from its first motion.

    :raises PilotError: the car's positions never come near the plan.
    """
    plan = run.plan
    moving = np.flatnonzero(~plan.stop)
    pxy = np.column_stack([plan.x_m[moving], plan.y_m[moving]])
    ok = np.isfinite(run.x_m) & (np.nan_to_num(run.speed, nan=1.0) >= settings.moving_mps)
    if not np.any(ok):
        return _progress_by_time(run, settings)
    idx = np.flatnonzero(ok)[::5] if ok.sum() > 5 else np.flatnonzero(ok)  # 10 Hz at 50 Hz
    k = 0
    found = np.empty(len(idx))
    dist = np.empty(len(idx))
    for n, i in enumerate(idx):
        lo, hi = max(0, k - 5), min(len(moving), k + 80)
        d = np.hypot(pxy[lo:hi, 0] - run.x_m[i], pxy[lo:hi, 1] - run.y_m[i])
        j = int(np.argmin(d))
        k = max(k, lo + j)
        found[n], dist[n] = moving[k], d[j]
    if np.median(dist) > 5.0:
        raise PilotError(f'--pilot {run.source}: the car was {np.median(dist):.1f} m from its '
                         'plan\'s path (median): not a drive of that plan')
    prog = np.interp(run.t_s, run.t_s[idx], np.maximum.accumulate(found))
    first = run.t_s[idx[0]]
    prog[run.t_s < first] = np.interp(run.t_s[run.t_s < first], [run.t_s[0], first],
                                      [0.0, found[0]]) if found[0] > 0 else 0.0
    return prog


def _progress_by_time(run: PilotRun, settings: PilotSettings) -> np.ndarray:
    """Plan index from the time since the car first moved (no pose in the run)."""
    v = np.nan_to_num(run.speed, nan=0.0)
    moved = np.flatnonzero(v >= settings.moving_mps)
    if not len(moved):
        raise PilotError(f'--pilot {run.source}: the car never moved (no state at '
                         f'{settings.moving_mps:g} m/s or more)')
    t0 = run.t_s[max(0, moved[0] - 1)]
    return np.clip((run.t_s - t0) / run.plan.ts_s, 0.0, len(run.plan) - 1.0)


def ride_on_plan_time(run: PilotRun, settings: PilotSettings
                      ) -> tuple[dict[str, np.ndarray], float, dict[str, float]]:
    """Return the ride's Wf-weighted ``x``, ``y`` on the plan's grid, coverage, and the rest.

    The weighting runs on the ride's own time (resampled to its median rate); each plan point
    takes the weighted ride where the car was at it, scaled by the square root of the time the
    car spent per plan step, so that energy (the dose) is kept.  The rest is the ride's
    weighted energy before the plan's first point and after its last (the car pulling away to
    it, and stopping after the plan's end from its last speed): part of the ride, not of the
    plan.
    """
    t = run.t_s
    dt = float(np.median(np.diff(t)))
    tu = t[0] + np.arange(int((t[-1] - t[0]) / dt) + 1) * dt
    sig = {'x': np.interp(tu, t, run.ax), 'y': np.interp(tu, t, run.ay)}
    w = weighted_signals(tu, sig).signals
    prog = np.interp(tu, t, plan_progress(run, settings))
    prog = prog + np.arange(len(prog)) * 1e-9  # strictly increasing for the inverse
    n = len(run.plan)
    j = np.arange(n, dtype=float)
    t_of = np.interp(j, prog, tu)
    stretch = np.clip(np.gradient(t_of) / run.plan.ts_s, 0.25, 4.0)
    out = {a: np.interp(t_of, tu, w[a]) * np.sqrt(stretch) for a in AXES}
    covered = float(min(1.0, (prog[-1] + 1.0) / n))
    outside = (tu < t_of[0]) | (tu > t_of[-1])
    rest = {a: float(np.dot(w[a][outside], w[a][outside])) * dt for a in AXES}
    return out, covered, rest


@dataclass(frozen=True)
class Frames:
    """The short-time Fourier frames of the estimate: bins' bands, frame times, length."""

    fs_hz: float
    nperseg: int
    band_of_bin: np.ndarray
    n_bands: int
    labels: tuple[str, ...]

    @classmethod
    def for_grid(cls, ts_s: float, settings: PilotSettings) -> Frames:
        """Return the frames of a grid of step ``ts_s`` (bands of the fidelity metrics)."""
        fs = 1.0 / ts_s
        nper = max(16, int(round(settings.frame_s * fs)) // 2 * 2)
        edges = FidelitySettings().band_edges_hz()
        f = np.fft.rfftfreq(nper, d=ts_s)
        band = np.searchsorted(edges, f, side='right')
        labels = ('below', *(f'{c:g} Hz' for c in FidelitySettings().band_centres_hz), 'above')
        return cls(fs, nper, band, len(edges) + 1, labels)

    def stft(self, x: np.ndarray) -> np.ndarray:
        """Return the short-time Fourier transform of ``x`` (bins x frames)."""
        from scipy import signal

        return signal.stft(x, fs=self.fs_hz, window='hann', nperseg=self.nperseg,
                           noverlap=self.nperseg // 2)[2]

    def istft(self, z: np.ndarray, n: int) -> np.ndarray:
        """Return the ``n`` samples of the signal of the frames ``z``."""
        from scipy import signal

        y = signal.istft(z, fs=self.fs_hz, window='hann', nperseg=self.nperseg,
                         noverlap=self.nperseg // 2)[1]
        return y[:n] if len(y) >= n else np.pad(y, (0, n - len(y)))

    def band_energy(self, x: np.ndarray) -> np.ndarray:
        """Return the energy per band and frame, ``(n_bands, n_frames)``."""
        p = np.abs(self.stft(x)) ** 2
        out = np.zeros((self.n_bands, p.shape[1]))
        np.add.at(out, self.band_of_bin, p)
        return out


def _shrunk_ratio(e_ride: np.ndarray, e_plan: np.ndarray, s: PilotSettings) -> np.ndarray:
    """``H = E_ride / E_plan`` per band and frame, pulled towards the band's and axis' ratio."""
    tot_p = max(float(e_plan.sum()), 1e-12)
    h_axis = float(e_ride.sum()) / tot_p
    prior_b = s.band_prior * tot_p
    h_band = (e_ride.sum(axis=1) + prior_b * h_axis) / (e_plan.sum(axis=1) + prior_b)
    mean_f = np.maximum(e_plan.mean(axis=1, keepdims=True), 1e-12 * tot_p)
    prior_f = s.frame_prior * mean_f
    return (e_ride + prior_f * h_band[:, None]) / (e_plan + prior_f)


@dataclass
class Transfer:
    """What the car did to the plan's dose on one pilot, per axis (see the module docstring).

    :param h: axis -> ``E_ride / E_plan`` per band and frame.
    :param ride_msdv: axis -> the ride's MSDV on the plan's time [m/s^1.5].
    :param plan_msdv: axis -> the pilot's plan's MSDV.
    :param coverage: share of the plan the car drove.
    :param rest: axis -> the ride's energy outside the plan (before its start, after its end)
        [m^2/s^3].
    """

    h: dict[str, np.ndarray]
    ride_msdv: dict[str, float]
    plan_msdv: dict[str, float]
    coverage: float
    rest: dict[str, float] = field(default_factory=dict)
    v_end_mps: float = 0.0

    def rest_for(self, axis: str, v_end_mps: float) -> float:
        """The energy outside a plan that ends at ``v_end_mps``: the car then stops from it.

        The stop after the plan's end is short against the weighting's time scales, so its
        energy goes with the speed change squared (the pilot's, scaled).
        """
        e = self.rest.get(axis, 0.0)
        if self.v_end_mps < 0.5:
            return e
        return e * (max(v_end_mps, 0.0) ** 2 + 1.0) / (self.v_end_mps ** 2 + 1.0)


def estimate_transfer(run: PilotRun, frames: Frames, settings: PilotSettings) -> Transfer:
    """Return the car's dose transfer measured on ``run`` against the plan it drove.

    :raises PilotError: the run covers less than ``settings.min_coverage`` of its plan.
    """
    ride, covered, rest = ride_on_plan_time(run, settings)
    if covered < settings.min_coverage:
        raise PilotError(f'--pilot {run.source}: the car drove {covered:.0%} of its plan '
                         f'(expected at least {settings.min_coverage:.0%}): a pilot run must '
                         'drive the whole plan')
    p = run.plan
    tp = np.arange(len(p)) * p.ts_s
    wp = weighted_signals(tp, {'x': p.ax_mps2, 'y': p.ay_mps2}).signals
    h, rm, pm = {}, {}, {}
    for a in AXES:
        h[a] = _shrunk_ratio(frames.band_energy(ride[a]), frames.band_energy(wp[a]), settings)
        rm[a] = math.sqrt(float(np.dot(ride[a], ride[a])) * p.ts_s)
        pm[a] = math.sqrt(float(np.dot(wp[a], wp[a])) * p.ts_s)
    return Transfer(h, rm, pm, covered, rest, float(p.v_mps[-1]))


def _energy(x: np.ndarray, ts: float) -> float:
    w = weighted_signals(np.arange(len(x)) * ts, {'x': x}).signals['x']
    return float(np.dot(w, w)) * ts


@dataclass
class Correction:
    """The correction of the road's dose per axis, band and frame (amplitude gains).

    :param frames: the frames and bands the gains are given on.
    :param gains: axis -> amplitude gain per band and frame (1: unchanged).
    :param planner_m: axis -> ``E_target / E_plan`` of the last pilot's plan.
    :param transfers: one :class:`Transfer` per pilot, in order.
    :param runs: the pilots' summaries (source, plan id and hash, coverage).
    :param settings: how it was estimated.
    """

    frames: Frames
    gains: dict[str, np.ndarray]
    planner_m: dict[str, float] = field(default_factory=dict)
    #: axis -> the last pilot's ride outside its plan, as a share of the road's energy
    rest_share: dict[str, float] = field(default_factory=dict)
    transfers: list[Transfer] = field(default_factory=list)
    runs: list[dict[str, Any]] = field(default_factory=list)
    settings: PilotSettings = field(default_factory=PilotSettings)

    @classmethod
    def none(cls, n: int, ts_s: float, settings: PilotSettings) -> Correction:
        """Return the identity correction of a grid of ``n`` points."""
        frames = Frames.for_grid(ts_s, settings)
        n_frames = frames.stft(np.zeros(n)).shape[1]
        return cls(frames, {a: np.ones((frames.n_bands, n_frames)) for a in AXES},
                   settings=settings)

    def scale(self, axis: str, x: np.ndarray) -> np.ndarray:
        """Return ``x`` (on the plan grid) with the axis' gains applied per band and frame."""
        z = self.frames.stft(x)
        g = self.gains[axis]
        if g.shape[1] != z.shape[1]:  # a grid one point longer or shorter: hold the last frame
            g = g[:, np.minimum(np.arange(z.shape[1]), g.shape[1] - 1)]
        return self.frames.istft(z * g[self.frames.band_of_bin], len(x))

    def apply(self, ref: Reference) -> Reference:
        """Return the corrected road: ``ref``'s unfiltered ``ax``, ``ay`` scaled, as a raw drive.

        ``ref`` is preprocessed (on the plan grid, with ``ax_raw_mps2``); the result is planned
        like any reference (it is low-passed like the road was).
        """
        raw = {'x': ref.ax_raw_mps2 if ref.ax_raw_mps2 is not None else ref.ax_mps2,
               'y': ref.ay_raw_mps2 if ref.ay_raw_mps2 is not None else ref.ay_mps2}
        s = self.settings
        out = {a: limit_boost(raw[a], self.scale(a, raw[a]), s.headroom * lim)
               for a, lim in (('x', s.max_abs_ax_mps2), ('y', s.max_abs_ay_mps2))}
        return Reference(t_s=ref.t_s, ax_mps2=out['x'], ay_mps2=out['y'], v_mps=ref.v_mps,
                         yaw_rate_radps=ref.yaw_rate_radps, sources=ref.sources)

    def summary(self) -> dict[str, Any]:
        """Return what was corrected, per axis and band (JSON-able)."""
        lo, hi = 1.0 / self.settings.gain_max, self.settings.gain_max
        out: dict[str, Any] = {'method': 'dose transfer per axis, octave band and frame, '
                                         'pre-compensated in the planner\'s dose targets',
                               'frame_s': self.settings.frame_s, 'gain_bounds': [lo, hi],
                               'pilots': self.runs, 'axes': {}}
        for a in AXES:
            g = self.gains[a]
            h = self.transfers[-1].h[a] if self.transfers else np.ones_like(g)
            out['axes'][a] = {
                'planner_m': self.planner_m.get(a, 1.0),
                'outside_plan_share_pct': 100.0 * self.rest_share.get(a, 0.0),
                'gain_min': float(g.min()), 'gain_max': float(g.max()),
                'at_bound_pct': float(100.0 * np.mean((g <= lo + 1e-9) | (g >= hi - 1e-9))),
                'bands': {lab: {'gain_median': float(np.median(g[i])),
                                'ride_over_plan_pct': float(100.0 * (math.sqrt(
                                    max(float(np.median(h[i])), 0.0)) - 1.0))}
                          for i, lab in enumerate(self.frames.labels)}}
        return out


def limit_violations(plan: Any, settings: PilotSettings) -> list[str]:
    """Return the points of ``plan`` beyond the vehicle's acceleration limits (the bridge's)."""
    out = []
    for name, arr, lim in (('a_x', plan.ax_mps2, settings.max_abs_ax_mps2),
                           ('a_y', plan.ay_mps2, settings.max_abs_ay_mps2)):
        bad = np.flatnonzero(np.abs(arr) > lim + 1e-9)
        if bad.size:
            i = int(bad[np.argmax(np.abs(arr[bad]))])
            out.append(f'{bad.size} point(s) with |{name}| above {lim:g} m/s^2, the CAN '
                       f'bridge\'s safety limit (largest at t = {plan.t_s[i]:.1f} s: '
                       f'{abs(arr[i]):.3f} m/s^2)')
    return out


def correction_from_pilots(ref: Reference, runs: list[PilotRun],
                           settings: PilotSettings | None = None) -> Correction:
    """Return the correction of ``ref`` (preprocessed) learnt from pilot ``runs``, in order.

    Run 1 drove the uncorrected plan of ``ref``; run ``i`` the plan corrected from runs
    ``1 .. i-1``.  Each is checked to be a drive of a plan of ``ref``, of a plan no earlier
    pilot drove.

    :raises PilotError: a run that cannot be used (the message names it).
    """
    s = settings or PilotSettings()
    ts = float(ref.t_s[1] - ref.t_s[0])
    corr = Correction.none(len(ref.t_s), ts, s)
    raw = {'x': ref.ax_raw_mps2 if ref.ax_raw_mps2 is not None else ref.ax_mps2,
           'y': ref.ay_raw_mps2 if ref.ay_raw_mps2 is not None else ref.ay_mps2}
    seen: dict[str, str] = {}
    for run in runs:
        check_plan_of_reference(run, ref, s)
        sha = run.plan.sha256
        if sha in seen:
            raise PilotError(f'--pilot {run.source}: it drove the same plan ({sha[:12]}) as '
                             f'--pilot {seen[sha]}; each further pilot must drive the plan '
                             'corrected from the pilots before it')
        seen[sha] = run.source
        tr = estimate_transfer(run, corr.frames, s)
        target = {a: _energy(corr.scale(a, raw[a]), ts) for a in AXES}
        for a in AXES:
            # the ride outside the plan (the stop after its end) is part of what the
            # participant feels: the plan's ride aims at the road's dose less that
            share = min(MAX_REST_SHARE, tr.rest_for(a, tr.v_end_mps)
                        / max(_energy(raw[a], ts), 1e-12))
            corr.rest_share[a] = share
            m = target[a] * (1.0 - share) / max(tr.plan_msdv[a] ** 2, 1e-12)
            corr.planner_m[a] = m
            corr.gains[a] = np.clip(np.sqrt(m / np.maximum(tr.h[a], 1e-6)),
                                    1.0 / s.gain_max, s.gain_max)
        corr.transfers.append(tr)
        corr.runs.append({'source': run.source, 'plan_id': run.plan.plan_id, 'sha256': sha,
                          'coverage_pct': 100.0 * tr.coverage,
                          'outside_plan_msdv': {a: math.sqrt(tr.rest[a]) for a in AXES},
                          'ride_over_plan_pct': {a: _pct(tr.ride_msdv[a], tr.plan_msdv[a])
                                                 for a in AXES}})
    return corr


def _pct(a: float, b: float) -> float | None:
    return (a / b - 1.0) * 100.0 if b > 0 else None


def expected_ride(plan: Any, corr: Correction) -> dict[str, float]:
    """Return the ride MSDV per axis (and ``total`` of x, y) expected for ``plan``.

    The plan's Wf-weighted energy per band and frame times the last pilot's transfer: the
    ride during the plan (:func:`ride_during_plan`).  ``*_with_end_stop`` add the car's stop
    after the plan's end, from the plan's last speed (:meth:`Transfer.rest_for`).
    """
    tp = np.arange(len(plan)) * plan.ts_s
    wp = weighted_signals(tp, {'x': plan.ax_mps2, 'y': plan.ay_mps2}).signals
    out = {}
    for a in AXES:
        e = corr.frames.band_energy(wp[a])
        h = corr.transfers[-1].h[a]
        k = min(e.shape[1], h.shape[1])
        share = float((h[:, :k] * e[:, :k]).sum()) / max(float(e[:, :k].sum()), 1e-300)
        out[a] = math.sqrt(float(np.dot(wp[a], wp[a])) * plan.ts_s * share)
        out[f'{a}_with_end_stop'] = math.sqrt(
            out[a] ** 2 + corr.transfers[-1].rest_for(a, float(plan.v_mps[-1])))
    out['total'] = math.hypot(out['x'], out['y'])
    out['total_with_end_stop'] = math.hypot(out['x_with_end_stop'], out['y_with_end_stop'])
    return out


def pilot_fidelity(ref: Reference, run: PilotRun) -> dict[str, Any]:
    """Return the fidelity metrics of the pilot's ride against the road (JSON-able).

    :func:`motion_sickness.fidelity.compare`, the ride from the car's first motion on.
    """
    ts = float(ref.t_s[1] - ref.t_s[0])
    road = {'x': ref.ax_raw_mps2 if ref.ax_raw_mps2 is not None else ref.ax_mps2,
            'y': ref.ay_raw_mps2 if ref.ay_raw_mps2 is not None else ref.ay_mps2}
    if ref.yaw_rate_radps is not None:
        road['yaw'] = ref.yaw_rate_radps
    v = np.nan_to_num(run.speed, nan=1.0)
    moved = np.flatnonzero(v >= 0.2)
    t0 = run.t_s[moved[0]] - 1.0 if len(moved) else run.t_s[0]
    t = run.t_s
    dt = float(np.median(np.diff(t)))
    tu = np.arange(max(t0, t[0]), t[-1], dt)
    ride = {'x': np.interp(tu, t, run.ax), 'y': np.interp(tu, t, run.ay)}
    if np.all(np.isfinite(run.yaw_rate)) and 'yaw' in road:
        ride['yaw'] = np.interp(tu, t, run.yaw_rate)
    return compare(np.arange(len(road['x'])) * ts, road, tu - tu[0], ride).to_dict()


def plan_with_pilots(paths: list[str | Path], pilots: list[str | Path], cfg: Any = None,
                     align: str = 'xcorr', plan_id: str | None = None, progress: Any = None,
                     max_duration_s: float | None = None,
                     settings: PilotSettings | None = None) -> Any:
    """Plan the references ``paths`` corrected from the pilot runs ``pilots`` (in order).

    The road (the references, preprocessed and averaged as the planner does) is corrected
    (:func:`correction_from_pilots`) and planned with :func:`mpc_planner_node.pipeline.
    plan_references`; the report then measures the plan against the real road again and gets
    a ``pilot`` section: what was corrected, the ride expected, and the fidelity of each
    pilot's ride against the road.

    :returns: a :class:`mpc_planner_node.pipeline.PlanOutput`.
    :raises PilotError: a pilot run cannot be used.
    """
    cfg = cfg or PlannerConfig()
    rs = cfg.reference
    pre = [preprocess(read_reference(p), cfg.mpc.ts_s, lowpass=rs.lowpass,
                      drift_highpass_hz=rs.drift_highpass_hz) for p in paths]
    ref, lags = average(pre, align=align)
    if max_duration_s is not None:
        ref = ref.head(int(max_duration_s / cfg.mpc.ts_s) + 1)
    runs = [read_pilot_run(p) for p in pilots]
    corr = correction_from_pilots(ref, runs, settings)
    out, retries = plan_within_limits(ref, corr, cfg, plan_id, progress)
    res = out.result
    n = len(res.plan)
    res.ax_raw, res.ay_raw = ref.ax_raw_mps2[:n], ref.ay_raw_mps2[:n]
    out.references = list(ref.sources)
    report = fidelity_report(res, cfg, references=out.references)
    report['reference_lags_s'] = lags
    report['notes'] = list(ref.notes)
    report['pilot'] = pilot_section(ref, runs, corr, res.plan)
    report['pilot']['replans'] = retries
    report['violations'] = list(report.get('violations') or []) + limit_violations(
        res.plan, corr.settings)
    out.report, out.lags_s = report, lags
    return out


def ride_during_plan(run: PilotRun, settings: PilotSettings | None = None
                     ) -> dict[str, float]:
    """Return the ride's MSDV (x, y, total) from the plan's first point to its last.

    The Wf weighting runs over the whole recording; its energy is summed from the time the
    car left the plan's first point to the time it reached its last (:func:`plan_progress`).
    What comes after (the car stopping from the plan's last speed) is the follower's
    end-of-plan behaviour, not the plan's ride (:attr:`Transfer.rest`).
    """
    s = settings or PilotSettings()
    t = run.t_s
    dt = float(np.median(np.diff(t)))
    tu = t[0] + np.arange(int((t[-1] - t[0]) / dt) + 1) * dt
    w = weighted_signals(tu, {'x': np.interp(tu, t, run.ax), 'y': np.interp(tu, t, run.ay)}
                         ).signals
    prog = np.interp(tu, t, plan_progress(run, s))
    inside = (prog > 0) & (prog < len(run.plan) - 1)
    out = {a: math.sqrt(float(np.dot(w[a][inside], w[a][inside])) * dt) for a in AXES}
    out['total'] = math.hypot(out['x'], out['y'])
    return out


def pilot_section(ref: Reference, runs: list[PilotRun], corr: Correction,
                  plan: Any) -> dict[str, Any]:
    """Return the report's ``pilot`` section (see :func:`plan_with_pilots`)."""
    ts = float(ref.t_s[1] - ref.t_s[0])
    road = {'x': ref.ax_raw_mps2, 'y': ref.ay_raw_mps2}
    fid = compare(np.arange(len(road['x'])) * ts, road, np.arange(len(road['x'])) * ts, road,
                  ).to_dict()
    road_msdv = {a: fid['axes'][a]['road_msdv'] for a in AXES}
    road_msdv['total'] = fid['total']['road']
    exp = expected_ride(plan, corr)
    sec = corr.summary()
    sec['road_msdv'] = road_msdv
    sec['expected_ride_msdv'] = exp
    sec['expected_ride_difference_pct'] = {k: _pct(v, road_msdv[k.split('_')[0]])
                                           for k, v in exp.items()}
    sec['plan_end_speed_mps'] = float(plan.v_mps[-1])
    for info, run in zip(sec['pilots'], runs, strict=True):
        info['fidelity'] = pilot_fidelity(ref, run)
    return sec


def format_pilot(sec: dict[str, Any]) -> str:
    """Return the pilot section as text for the terminal."""
    lines = [f'pilot correction ({sec["method"]}; frames of {sec["frame_s"]:g} s, gains '
             f'{sec["gain_bounds"][0]:.2f}-{sec["gain_bounds"][1]:.2f}):']
    for i, p in enumerate(sec['pilots'], 1):
        f = p['fidelity']
        ax = f['axes']
        lines.append(
            f'  pilot {i}: {p["source"]} drove {p["plan_id"]} ({p["sha256"][:12]}), '
            f'{p["coverage_pct"]:.0f} % of it; ride vs its plan x '
            f'{p["ride_over_plan_pct"]["x"]:+.1f} %, y {p["ride_over_plan_pct"]["y"]:+.1f} %')
        lines.append('    ride vs road: MSDV ' + ', '.join(
            f'{a} {ax[a]["difference_pct"]:+.1f} %' for a in ax if ax[a]['difference_pct']
            is not None) + f', total {f["total"]["difference_pct"]:+.1f} %; correlation '
            + ', '.join(f'{a} {ax[a]["correlation"]:.2f} (lag {ax[a]["lag_s"]:+.1f} s)'
                        for a in ax if ax[a]['correlation'] is not None)
            + '; running MSDV worst ' + ', '.join(
                f'{a} {ax[a]["running_worst_pct"]:+.0f} %' for a in ax
                if ax[a]['running_worst_pct'] is not None))
    for a, s in sec['axes'].items():
        bands = ', '.join(f'{lab} x{b["gain_median"]:.2f}' for lab, b in s['bands'].items())
        lines.append(f'  corrected {a}: gains {s["gain_min"]:.2f}-{s["gain_max"]:.2f} '
                     f'({s["at_bound_pct"]:.0f} % of band-frames at a bound), planner '
                     f'shortfall m {s["planner_m"]:.3f}; median per band: {bands}')
    e, d = sec['expected_ride_msdv'], sec['expected_ride_difference_pct']
    lines.append('  expected ride during the plan: ' + ', '.join(
        f'MSDV_{k} {e[k]:.2f} m/s^1.5 ({d[k]:+.1f} % vs road {sec["road_msdv"][k]:.2f})'
        for k in ('x', 'y', 'total')))
    lines.append(f'  with the stop after the plan\'s end (from {sec["plan_end_speed_mps"]:.1f} '
                 'm/s): ' + ', '.join(f'MSDV_{k} {d[k + "_with_end_stop"]:+.1f} %'
                                      for k in ('x', 'y', 'total')))
    return '\n'.join(lines)
