"""A small synthetic study with known effects, written as the suite's MCAP recordings.

:func:`generate_study` writes, for every participant, an on-road and a test-track run as the
recorder would (metadata records ``road2track.session`` and ``road2track.parameters``; topics
``vehicle/state``, ``misc/prompt``, ``misc/rating``, ``misc/ndrt``, ``abort``, ``session`` and, on
the track, the latched ``plan``), plus the plan file of the generated case.  The effects are
built in and returned as :class:`StudyTruth`, so a test (or a demo) can check that the report
finds them:

- one reference drive of stops, accelerations, curves and brakings; every on-road run drives it
  with a participant gain (mean exactly 1) and random traffic delays at the standstills;
- the plan reproduces it with its accelerations scaled by ``generated_ratio``, a larger yaw
  rate and a lower speed, as the paper's planner does; the test-track runs follow the plan with
  accelerations scaled by ``track_ratio`` (MSDV is linear in the amplitude, so the track's MSDV
  is ``track_ratio`` times the road's) and standstills held ``track_stop_delay_s`` longer, the
  path follower's delay;
- MISC rises over time to a per-participant maximum on the road; the track maximum follows
  ``round(misc_slope * road max)`` except for a few participants moved by one level either way;
  a rating of 6 aborts the run; some minutes go unanswered (carried forward) and some ratings
  are self-reports between prompts;
- NDRT events every 90 s, a few missed, more on the track.

``problems=True`` adds a folder of runs the report must list rather than use: one without any
metadata, one truncated, one without ``vehicle/state``, one shorter than planned, and a short
duplicate of a participant's on-road run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import datetime as _dt
import math
import os
from pathlib import Path

import numpy as np

from road2track_core import Condition, Param, TrackPlan, check_fields, plan_to_msg_dict
from road2track_core.io import Writer, save_plan, type_encoder
from road2track_report.errors import InputError

EPOCH_S = 1_780_000_000.0  # the study's first day (2026-05-28 UTC), ROS time of the first run
VEHICLE_STATE = 'road2track_interfaces/msg/VehicleState'


def _spec(field: str, default, description: str, low=None, high=None) -> Param:
    return Param(f'StudySpec.{field}', default, description, min_value=low, max_value=high,
                 field=field)


#: The limits of :class:`StudySpec` (no node declares them; the defaults are the dataclass's:
#: ``test_study.py`` checks it). ``road_gain_spread < 0.5``, ``misc_slope > 0`` and
#: ``road_misc_max`` are checked by hand.
SPEC_PARAMS = (
    _spec('participants', 8, 'Number of participants.', 2),
    _spec('duration_s', 300.0, 'Planned duration of every run [s].', 120.0, 4 * 3600.0),
    _spec('vehicle_rate_hz', 50.0, 'Rate of vehicle/state [Hz].', 10.0, 200.0),
    _spec('track_ratio', 0.88, 'Test-track acceleration relative to the road [-].', 0.1, 2.0),
    _spec('generated_ratio', 0.90, 'Plan acceleration relative to the road reference [-].',
          0.1, 2.0),
    _spec('track_speed_ratio', 0.35, 'Track speed relative to the road [-].', 0.05, 1.0),
    _spec('road_gain_spread', 0.05, 'On-road participant gains span 1 +- spread [-] (< 0.5).',
          0.0),
    _spec('track_stop_delay_s', 0.6, 'Extra hold of each standstill on the track [s].',
          0.0, 10.0),
    _spec('traffic_delay_max_s', 3.0, 'On-road standstills last up to this much longer [s].',
          0.0, 30.0),
    _spec('misc_slope', 1.0, 'Track MISC_max relative to road MISC_max [-] (> 0).', None, 3.0),
    _spec('ndrt_interval_s', 90.0, 'Time between NDRT events in the video [s].', 10.0),
    _spec('noise_mps2', 0.02, 'White noise added to the measured accelerations [m/s^2].',
          0.0, 1.0),
    _spec('problems', False, 'Also write the folder of problem runs.'),
    _spec('seed', 7, 'Random seed.'),
)


@dataclass(frozen=True)
class StudySpec:
    """What to generate.

    :param participants: number of participants (each drives on-road and on the test track).
    :param duration_s: planned duration of every run [s].
    :param vehicle_rate_hz: rate of ``vehicle/state`` [Hz] (the bus runs at 50 Hz).
    :param track_ratio: test-track acceleration (and so MSDV) relative to the road.
    :param generated_ratio: plan acceleration relative to the road reference.
    :param track_yaw_gain: test-track / generated yaw rate relative to the road.
    :param track_speed_ratio: track speed relative to the road.
    :param road_gain_spread: on-road participant gains span ``1 +- spread`` (mean exactly 1).
    :param track_stop_delay_s: extra time the path follower holds each standstill [s].
    :param traffic_delay_max_s: on-road standstills last up to this much longer [s].
    :param misc_slope: track MISC_max is about ``misc_slope`` times the road MISC_max.
    :param road_misc_max: on-road MISC_max per participant (cycled); None: a default spread.
    :param ndrt_interval_s: time between NDRT events in the video [s].
    :param noise_mps2: white noise added to the measured accelerations [m/s^2].
    :param problems: also write the folder of problem runs.
    :param seed: random seed; the same spec gives the same files.
    """

    participants: int = 8
    duration_s: float = 300.0
    vehicle_rate_hz: float = 50.0
    track_ratio: float = 0.88
    generated_ratio: float = 0.90
    track_yaw_gain: float = 1.4
    track_speed_ratio: float = 0.35
    road_gain_spread: float = 0.05
    track_stop_delay_s: float = 0.6
    traffic_delay_max_s: float = 3.0
    misc_slope: float = 1.0
    road_misc_max: tuple[int, ...] | None = None
    ndrt_interval_s: float = 90.0
    noise_mps2: float = 0.02
    problems: bool = False
    seed: int = 7

    def __post_init__(self) -> None:
        """Check the values; raise :class:`InputError` naming the first bad one."""
        check_fields(self, SPEC_PARAMS, InputError)
        if not self.road_gain_spread < 0.5:
            raise InputError(f'StudySpec.road_gain_spread: expected in [0, 0.5), got '
                             f'{self.road_gain_spread!r}')
        if not self.misc_slope > 0:
            raise InputError(f'StudySpec.misc_slope: expected in (0, 3], got {self.misc_slope!r}')
        if self.road_misc_max is not None and (
                not self.road_misc_max or any(not 0 <= v <= 10 for v in self.road_misc_max)):
            raise InputError('StudySpec.road_misc_max: expected MISC levels 0-10, got '
                             f'{self.road_misc_max!r}')


@dataclass
class StudyTruth:
    """The effects built into a generated study (for checking the report)."""

    spec: StudySpec
    folder: Path
    plan_path: Path
    run_paths: dict[tuple[str, str], Path]
    road_gain: dict[str, float]
    misc_max: dict[tuple[str, str], int]
    ndrt_final: dict[tuple[str, str], int]
    aborted: dict[tuple[str, str], float]
    stop_departures: dict[tuple[str, str], list[float]]
    generated_departures: list[float]
    problem_paths: dict[str, Path] = field(default_factory=dict)

    @property
    def participants(self) -> list[str]:
        """The participant ids, in order."""
        return sorted({pid for pid, _ in self.run_paths})


# --- the reference drive -------------------------------------------------------------------

@dataclass(frozen=True)
class _Leg:
    stop_s: float
    v_mps: float
    accel_s: float
    cruise_s: float
    brake_s: float
    curves: tuple[tuple[float, float, float], ...]  # (start in cruise [s], length [s], ay peak)


def _legs(rng: np.random.Generator, duration_s: float, max_delay_s: float) -> list[_Leg]:
    """Legs that end, standing, early enough for every run's delays to fit in the duration."""
    legs: list[_Leg] = []

    def length(leg: _Leg) -> float:
        return leg.stop_s + leg.accel_s + leg.cruise_s + leg.brake_s

    while True:
        v = float(rng.uniform(8.0, 13.0))
        accel, brake = float(rng.uniform(6.0, 9.0)), float(rng.uniform(5.0, 8.0))
        cruise = float(rng.uniform(25.0, 45.0))
        curves, t = [], float(rng.uniform(2.0, 5.0))
        sign = 1.0 if rng.random() < 0.5 else -1.0
        while t < cruise - 6.0:
            span = float(rng.uniform(4.0, 9.0))
            if t + span > cruise - 1.0:
                break
            curves.append((t, span, sign * float(rng.uniform(1.0, 2.8))))
            sign = -sign
            t += span + float(rng.uniform(1.0, 6.0))
        stop = float(rng.uniform(10.0, 16.0)) if legs else 5.0
        leg = _Leg(stop, v, accel, cruise, brake, tuple(curves))
        slack = 10.0 + (len(legs) + 1) * max_delay_s
        if sum(length(g) for g in legs) + length(leg) + slack > duration_s:
            break
        legs.append(leg)
    if not legs:
        raise InputError(f'StudySpec.duration_s: {duration_s:g} s is too short for one leg of '
                         'the reference drive with the delays asked for')
    return legs


def _render(legs: Sequence[_Leg], fs: float, duration_s: float,
            stop_extra_s: Sequence[float]) -> dict[str, np.ndarray]:
    """Sample the drive: t, speed, ax, ay, yaw_rate on a ``fs`` grid; departures in 'dep'."""
    n = int(round(duration_s * fs)) + 1
    t = np.arange(n) / fs
    v = np.zeros(n)
    ax = np.zeros(n)
    ay = np.zeros(n)
    departures = []
    t_leg = 0.0
    for i, leg in enumerate(legs):
        t_go = t_leg + leg.stop_s + stop_extra_s[i % len(stop_extra_s)]
        departures.append(t_go)
        # Acceleration: ax = A sin^2(pi tau / Ta) integrates to v over Ta.
        a_peak = 2.0 * leg.v_mps / leg.accel_s
        tau = t - t_go
        m = (tau >= 0) & (tau < leg.accel_s)
        ax[m] += a_peak * np.sin(np.pi * tau[m] / leg.accel_s) ** 2
        v[m] += leg.v_mps * (tau[m] / leg.accel_s
                             - np.sin(2 * np.pi * tau[m] / leg.accel_s) / (2 * np.pi))
        t_cruise = t_go + leg.accel_s
        m = (t >= t_cruise) & (t < t_cruise + leg.cruise_s)
        v[m] += leg.v_mps
        for start, length, peak in leg.curves:
            tau = t - (t_cruise + start)
            m = (tau >= 0) & (tau < length)
            ay[m] += peak * np.sin(np.pi * tau[m] / length) ** 2
        t_brake = t_cruise + leg.cruise_s
        b_peak = 2.0 * leg.v_mps / leg.brake_s
        tau = t - t_brake
        m = (tau >= 0) & (tau < leg.brake_s)
        ax[m] -= b_peak * np.sin(np.pi * tau[m] / leg.brake_s) ** 2
        v[m] += leg.v_mps * (1.0 - tau[m] / leg.brake_s
                             + np.sin(2 * np.pi * tau[m] / leg.brake_s) / (2 * np.pi))
        t_leg = t_brake + leg.brake_s
    yaw = np.where(v > 0.5, ay / np.maximum(v, 0.5), 0.0)
    return {'t': t, 'speed': np.maximum(v, 0.0), 'ax': ax, 'ay': ay, 'yaw_rate': yaw,
            'dep': np.array([d for d in departures if d < duration_s])}


# --- message helpers -----------------------------------------------------------------------

def _stamp(t_abs: float) -> dict[str, int]:
    sec = int(math.floor(t_abs))
    return {'sec': sec, 'nanosec': int(round((t_abs - sec) * 1e9)) % 1_000_000_000}


def _header(t_abs: float, frame: str = '') -> dict:
    return {'stamp': _stamp(t_abs), 'frame_id': frame}


def _session_msg(meta: dict[str, str]) -> dict:
    return {'participant_id': meta['participant_id'], 'condition': meta['condition'],
            'session_number': int(meta['session_number']),
            'planned_duration_s': float(meta['planned_duration_s']), 'run_id': meta['run_id']}


def _misc_levels(max_level: int, minutes: int, rise_frac: float) -> list[int]:
    """MISC at minute 0..minutes: 0 at the start, reaching ``max_level`` at ``rise_frac``."""
    top = max(1, int(round(minutes * rise_frac)))
    return [int(min(max_level, math.floor(max_level * min(1.0, k / top) + 1e-9)))
            for k in range(minutes + 1)]


@dataclass
class _RunSpec:
    pid: str
    condition: str
    session_number: int
    start_abs: float
    signals: dict[str, np.ndarray]
    extra_axes: dict[str, np.ndarray]
    misc: list[int]
    skip_minutes: set[int]
    self_report_minutes: set[int]
    ndrt_missed: set[int]
    plan_msg: dict | None


_Event = tuple[float, str, str, dict]  # (run time [s], topic, type, message)


def _write_run(path: Path, rs: _RunSpec, spec: StudySpec, *, with_metadata: bool = True,
               with_vehicle: bool = True, with_session: bool = True,
               end_s: float | None = None, chunk_size: int = 256 * 1024) -> tuple[float | None,
                                                                                  int]:
    """Write one run; return (abort time or None, final NDRT count)."""
    meta, params = _run_metadata(rs, spec)
    session = _session_msg(meta) if with_session else _session_msg(
        {**{k: '' for k in meta}, 'session_number': '0', 'planned_duration_s': '0'})
    events, abort_t = _misc_events(rs, spec, session)
    stop_at = spec.duration_s if end_s is None else end_s
    if abort_t is not None:
        stop_at = min(stop_at, abort_t + 5.0)
    ndrt, count = _ndrt_events(rs, spec, session, stop_at)
    events = [e for e in events + ndrt if e[0] <= stop_at]
    events.sort(key=lambda e: e[0])
    n_v = int(np.searchsorted(rs.signals['t'], stop_at, side='right')) if with_vehicle else 0
    metadata = {'road2track.session': meta, 'road2track.parameters': params} \
        if with_metadata else None
    _write_messages(path, rs, events, n_v, session if with_session else None, metadata,
                    chunk_size)
    return abort_t, count


def _run_metadata(rs: _RunSpec, spec: StudySpec) -> tuple[dict[str, str], dict[str, str]]:
    """The run's ``road2track.session`` and ``road2track.parameters`` metadata records."""
    run_id = f'{rs.pid}-{rs.condition}-s{rs.session_number}'
    meta = {'participant_id': rs.pid, 'condition': rs.condition,
            'session_number': str(rs.session_number), 'run_id': run_id,
            'planned_duration_s': f'{spec.duration_s:g}', 'suite_version': '0.1.0',
            'start_time_utc': _dt.datetime.fromtimestamp(rs.start_abs, _dt.UTC).isoformat()}
    params = {'generator': 'road2track_report.study', 'seed': str(spec.seed),
              'vehicle_rate_hz': f'{spec.vehicle_rate_hz:g}'}
    return meta, params


def _misc_events(rs: _RunSpec, spec: StudySpec,
                 session: dict) -> tuple[list[_Event], float | None]:
    """The run's MISC prompts and ratings, and its abort at MISC 6; (events, abort time)."""
    minute_s = 60.0
    abort_t = None
    events: list[_Event] = []
    for k, level in enumerate(rs.misc):
        tp = k * minute_s
        if tp > spec.duration_s:
            break
        events.append((tp, 'misc/prompt', 'road2track_interfaces/msg/MiscPrompt',
                       {'header': _header(rs.start_abs + tp), 'minute_index': k,
                        'run_time_s': tp, 'window_s': 10.0, 'session': session}))
        if k in rs.self_report_minutes and 0 < k and rs.misc[k - 1] < level < 6:
            ts = tp - 25.0  # reported between prompts, confirmed at the prompt
            events.append((ts, 'misc/rating', 'road2track_interfaces/msg/MiscRating',
                           {'header': _header(rs.start_abs + ts), 'value': level, 'source': 1,
                            'run_time_s': ts, 'minute_index': k - 1, 'session': session}))
        if k in rs.skip_minutes and 0 < k and level == rs.misc[k - 1]:
            continue  # unanswered prompt: the series rules carry the last rating forward
        ta = tp + 3.0
        events.append((ta, 'misc/rating', 'road2track_interfaces/msg/MiscRating',
                       {'header': _header(rs.start_abs + ta), 'value': level, 'source': 0,
                        'run_time_s': ta, 'minute_index': k, 'session': session}))
        if level >= 6:
            abort_t = ta + 0.5
            events.append((abort_t, 'abort', 'road2track_interfaces/msg/Abort',
                           {'header': _header(rs.start_abs + abort_t), 'source': 0,
                            'reason': f'MISC {level} reached', 'session': session}))
            break
    return events, abort_t


def _ndrt_events(rs: _RunSpec, spec: StudySpec, session: dict,
                 stop_at: float) -> tuple[list[_Event], int]:
    """The run's NDRT counts until ``stop_at`` (the missed ones left out); (events, count)."""
    events: list[_Event] = []
    count = 0
    for j, te in enumerate(np.arange(spec.ndrt_interval_s / 2, stop_at, spec.ndrt_interval_s)):
        if j in rs.ndrt_missed:
            continue
        count += 1
        tc = float(te) + 2.0
        events.append((tc, 'misc/ndrt', 'road2track_interfaces/msg/NdrtCount',
                       {'header': _header(rs.start_abs + tc), 'count': count,
                        'run_time_s': tc, 'session': session}))
    return events, count


def _write_messages(path: Path, rs: _RunSpec, events: list[_Event], n_v: int,
                    session: dict | None, metadata: dict | None, chunk_size: int) -> None:
    """Write the MCAP file in log-time order.

    The session and the plan first, then the first ``n_v`` vehicle states with the
    (time-sorted) ``events`` in between.
    """
    sig = rs.signals
    with Writer(path, chunk_size=chunk_size, metadata=metadata) as w:
        if session is not None:
            w.write('/session', 'road2track_interfaces/msg/SessionInfo', session,
                    int(rs.start_abs * 1e9))
        if rs.plan_msg is not None:
            w.write('/plan', 'road2track_interfaces/msg/Plan', rs.plan_msg,
                    int(rs.start_abs * 1e9))
        ei = 0
        datas, logs = _vehicle_states(rs, n_v)
        cid = w.channel('/vehicle/state', VEHICLE_STATE)
        ts = sig['t'][:n_v].tolist()
        for i in range(n_v):
            t = ts[i]
            while ei < len(events) and events[ei][0] <= t:
                te, topic, typ, msg = events[ei]
                w.write('/' + topic, typ, msg, int((rs.start_abs + te) * 1e9))
                ei += 1
            w.write_channel(cid, datas[i], logs[i])
        for te, topic, typ, msg in events[ei:]:
            w.write('/' + topic, typ, msg, int((rs.start_abs + te) * 1e9))


def _state_dicts(rs: _RunSpec, idx: Sequence[int]) -> list[dict]:
    """The VehicleState messages ``idx`` of a run as dicts (for the generic encoder)."""
    sig, extra, nan = rs.signals, rs.extra_axes, float('nan')
    return [{
        'header': _header(rs.start_abs + float(sig['t'][i]), 'base_link'),
        'ax_mps2': float(sig['ax'][i]), 'ay_mps2': float(sig['ay'][i]),
        'az_mps2': float(extra['az'][i]) if extra else nan,
        'roll_rate_radps': float(extra['roll'][i]) if extra else nan,
        'pitch_rate_radps': float(extra['pitch'][i]) if extra else nan,
        'yaw_rate_radps': float(sig['yaw_rate'][i]), 'speed_mps': float(sig['speed'][i]),
        'steering_angle_rad': nan, 'has_pose': False, 'x_m': nan, 'y_m': nan,
        'heading_rad': nan, 'sequence': i % 16} for i in idx]


#: CDR layout of a VehicleState with ``frame_id`` "base_link" (see mcap_io.decode_states).
_STATE_DTYPE = np.dtype({
    'names': ['enc', 'sec', 'nsec', 'flen', 'frame', 'ax', 'ay', 'az', 'roll', 'pitch', 'yaw',
              'speed', 'steer', 'has_pose', 'x', 'y', 'heading', 'seq'],
    'formats': ['S4', '<i4', '<u4', '<u4', 'S10'] + ['<f8'] * 8 + ['u1'] + ['<f8'] * 3 + ['<u4'],
    'offsets': [0, 4, 8, 12, 16] + [28 + 8 * k for k in range(8)] + [92, 100, 108, 116, 124],
    'itemsize': 128})


def _vehicle_states(rs: _RunSpec, n: int) -> tuple[list[bytes], list[int]]:
    """The first ``n`` VehicleState messages of a run as CDR bytes, and their log times [ns].

    Encoded at once with numpy (a 25-minute run at 50 Hz is 75,000 messages); a sample is
    checked byte for byte against the generic encoder, which encodes them all otherwise.
    """
    sig, extra = rs.signals, rs.extra_axes
    t_abs = rs.start_abs + sig['t'][:n]
    sec = np.floor(t_abs)
    logs = [int(x * 1e9) for x in t_abs.tolist()]
    a = np.zeros(n, dtype=_STATE_DTYPE)
    a['enc'], a['flen'], a['frame'] = b'\x00\x01\x00\x00', 10, b'base_link'
    a['sec'] = sec
    a['nsec'] = np.mod(np.round((t_abs - sec) * 1e9), 1_000_000_000)
    nan = np.full(n, np.nan)
    for name, values in (('ax', sig['ax']), ('ay', sig['ay']), ('yaw', sig['yaw_rate']),
                         ('speed', sig['speed']),
                         ('az', extra['az'] if extra else nan),
                         ('roll', extra['roll'] if extra else nan),
                         ('pitch', extra['pitch'] if extra else nan)):
        a[name] = values[:n]
    for name in ('steer', 'x', 'y', 'heading'):
        a[name] = np.nan
    a['seq'] = np.arange(n) % 16
    blob = a.tobytes()
    datas = [blob[i:i + 128] for i in range(0, 128 * n, 128)]
    encode = type_encoder(VEHICLE_STATE)
    sample = sorted({0, n - 1, *range(0, n, max(1, n // 50))}) if n else []
    if any(encode(d) != datas[i] for i, d in zip(sample, _state_dicts(rs, sample),
                                                  strict=True)):
        datas = [encode(d) for d in _state_dicts(rs, range(n))]
    return datas, logs


# --- the plan ------------------------------------------------------------------------------

def _plan_points(gen: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A path inside the 175 m x 70 m track whose speed and curvature follow the plan."""
    t, v = gen['t'], gen['speed']
    dt = np.diff(t, prepend=t[0])
    psi = np.cumsum(gen['yaw_rate'] * dt)
    x = 87.5 + np.cumsum(v * np.cos(psi) * dt)
    y = 35.0 + np.cumsum(v * np.sin(psi) * dt)
    # Fold the dead-reckoned path into the track (the report uses t, v, ax, ay, curvature).
    x = 5.0 + np.mod(x - 5.0, 330.0)
    x = np.where(x > 170.0, 340.0 - x, x)
    y = 5.0 + np.mod(y - 5.0, 120.0)
    y = np.where(y > 65.0, 130.0 - y, y)
    curvature = np.where(v > 0.1, gen['yaw_rate'] / np.maximum(v, 0.1), 0.0)
    return {'t_s': t, 'x_m': x, 'y_m': y, 'psi_rad': np.mod(psi + np.pi, 2 * np.pi) - np.pi,
            'v_mps': v, 'ax_mps2': gen['ax'], 'ay_mps2': gen['ay'],
            'curvature_1pm': curvature, 'stop': v < 0.05}


def _write_plan(path: Path, pts: dict[str, np.ndarray], plan_id: str) -> dict:
    """Write the plan MCAP file; return the Plan message dict."""
    plan = TrackPlan(**{k: np.asarray(v) for k, v in pts.items()}, ts_s=0.1, plan_id=plan_id)
    save_plan(plan, path)
    return plan_to_msg_dict(plan, stamp_s=EPOCH_S)


# --- the study -----------------------------------------------------------------------------

def _default_misc_max(n: int) -> list[int]:
    base = [0, 1, 2, 3, 2, 4, 6, 1, 3, 5, 0, 2]
    return [base[i % len(base)] for i in range(n)]


def generate_study(folder: str | os.PathLike, spec: StudySpec | None = None) -> StudyTruth:
    """Write a study with known effects into ``folder``; return what was built in.

    Files: ``plan.mcap``, ``runs/<pid>_<condition>.mcap`` and, with ``spec.problems``,
    ``problems/*.mcap``.
    """
    spec = spec or StudySpec()
    folder = Path(folder)
    (folder / 'runs').mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(spec.seed)
    legs = _legs(rng, spec.duration_s,
                 max(spec.traffic_delay_max_s, spec.track_stop_delay_s, 1.0))
    pids, gains, road_max, track_max = _participant_effects(rng, spec)
    # The generated case.
    gen = _render(legs, 10.0, spec.duration_s, [0.0])
    gen_sig = {'t': gen['t'], 'speed': gen['speed'] * spec.track_speed_ratio,
               'ax': gen['ax'] * spec.generated_ratio, 'ay': gen['ay'] * spec.generated_ratio,
               'yaw_rate': gen['yaw_rate'] * spec.track_yaw_gain}
    plan_path = folder / 'plan.mcap'
    plan_msg = _write_plan(plan_path, _plan_points(gen_sig), f'study-seed{spec.seed}')
    truth = StudyTruth(spec=spec, folder=folder, plan_path=plan_path, run_paths={},
                       road_gain={}, misc_max={}, ndrt_final={}, aborted={},
                       stop_departures={}, generated_departures=list(gen['dep']))
    for index, pid in enumerate(pids):
        road_first = index % 2 == 0
        for cond in (Condition.ON_ROAD, Condition.TEST_TRACK):
            session_number = 1 if (cond == Condition.ON_ROAD) == road_first else 2
            start = EPOCH_S + 86400.0 * (4 * index + 5 * (session_number - 1))
            on_road = cond == Condition.ON_ROAD
            run_spec = _study_run(rng, legs, spec, pid, cond, session_number, start,
                            gain=float(gains[index]),
                            misc_top=road_max[index] if on_road else track_max[index],
                            plan_msg=None if on_road else plan_msg)
            path = folder / 'runs' / f'{pid}_{cond}.mcap'
            abort_t, count = _write_run(path, run_spec, spec)
            key = (pid, cond)
            truth.run_paths[key] = path
            levels = run_spec.misc
            stop = next((minute + 1 for minute, level in enumerate(levels) if level >= 6),
                        len(levels))
            truth.misc_max[key] = max(levels[:stop])
            truth.ndrt_final[key] = count
            truth.stop_departures[key] = list(run_spec.signals['dep'])
            if abort_t is not None:
                truth.aborted[key] = abort_t
        truth.road_gain[pid] = float(gains[index])
    if spec.problems:
        _write_problems(folder / 'problems', legs, spec, truth, rng)
    return truth


def _participant_effects(rng: np.random.Generator,
                         spec: StudySpec) -> tuple[list[str], np.ndarray, list[int], list[int]]:
    """Participant ids, their on-road motion gains and their MISC_max on road and on track."""
    n = spec.participants
    pids = [f'P{i + 1:02d}' for i in range(n)]
    gains = 1.0 + spec.road_gain_spread * (np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1))
    rng.shuffle(gains)
    road_max = list(spec.road_misc_max) if spec.road_misc_max else _default_misc_max(n)
    road_max = [road_max[i % len(road_max)] for i in range(n)]
    track_max = [min(6, int(round(spec.misc_slope * m))) for m in road_max]
    # A few participants one level apart, balanced up and down (individual differences).
    for i, delta in ((1, 1), (3, -1), (n - 2, 1), (n - 1, -1)):
        if 0 <= i < n and 0 < track_max[i] + delta < 6 and road_max[i] < 6:
            track_max[i] += delta
    return pids, gains, road_max, track_max


def _study_run(rng: np.random.Generator, legs: list[_Leg], spec: StudySpec, pid: str,
               cond: str, session_number: int, start: float, gain: float, misc_top: int,
               plan_msg: dict | None) -> _RunSpec:
    """One participant's run in ``cond``: its signals, MISC course and NDRT misses.

    On road: the traffic delays and the participant's ``gain``; on the track: the follower's
    stop delay, the track's ratios and the recorded plan.
    """
    minutes = int(spec.duration_s // 60)
    n_ndrt = len(np.arange(spec.ndrt_interval_s / 2, spec.duration_s, spec.ndrt_interval_s))
    if cond == Condition.ON_ROAD:
        delays = list(rng.uniform(0.0, spec.traffic_delay_max_s, len(legs)))
        sig = _render(legs, spec.vehicle_rate_hz, spec.duration_s, delays)
        for key in ('ax', 'ay', 'yaw_rate'):
            sig[key] = sig[key] * gain
        extra_scale, p_ndrt_miss = 1.0, 0.3
    else:
        sig = _render(legs, spec.vehicle_rate_hz, spec.duration_s, [spec.track_stop_delay_s])
        sig['speed'] = sig['speed'] * spec.track_speed_ratio
        sig['ax'] = sig['ax'] * spec.track_ratio
        sig['ay'] = sig['ay'] * spec.track_ratio
        sig['yaw_rate'] = sig['yaw_rate'] * spec.track_yaw_gain
        extra_scale, p_ndrt_miss = 0.4, 0.7
    ndrt_missed = {int(rng.integers(0, n_ndrt))} if rng.random() < p_ndrt_miss else set()
    samples = sig['t'].size
    for key in ('ax', 'ay'):
        sig[key] = sig[key] + rng.normal(0.0, spec.noise_mps2, samples)
    extra = {'az': extra_scale * 0.3 * np.sin(2 * np.pi * 0.3 * sig['t'])
             + rng.normal(0.0, 0.05 * extra_scale, samples),
             'roll': extra_scale * 0.02 * np.sin(2 * np.pi * 0.4 * sig['t']),
             'pitch': extra_scale * 0.015 * np.sin(2 * np.pi * 0.25 * sig['t'] + 1.0)}
    misc = _misc_levels(misc_top, minutes, rise_frac=float(rng.uniform(0.5, 0.9)))
    skip = {int(key) for key in rng.choice(np.arange(1, minutes + 1), size=1)}
    self_rep = {int(key) for key in rng.choice(np.arange(1, minutes + 1), size=2)}
    return _RunSpec(pid, cond, session_number, start, sig, extra, misc, skip, self_rep,
                    ndrt_missed, plan_msg)


def _write_problems(folder: Path, legs: list[_Leg], spec: StudySpec, truth: StudyTruth,
                    rng: np.random.Generator) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    fs_bus = spec.vehicle_rate_hz
    minutes = int(spec.duration_s // 60)

    def run(pid: str, cond: str, session: int = 1) -> _RunSpec:
        sig = _render(legs, fs_bus, spec.duration_s, [1.0])
        return _RunSpec(pid, cond, session, EPOCH_S + 86400.0 * 200, sig, {},
                        _misc_levels(2, minutes, 0.6), set(), set(), set(), None)

    path = folder / 'P90_on-road_nometa.mcap'
    _write_run(path, run('P90', Condition.ON_ROAD), spec, with_metadata=False, with_session=False)
    truth.problem_paths['no-metadata'] = path
    path = folder / 'P91_on-road_truncated.mcap'
    _write_run(path, run('P91', Condition.ON_ROAD), spec, chunk_size=16 * 1024)
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * 0.6)])
    truth.problem_paths['truncated'] = path
    path = folder / 'P92_test-track_novehicle.mcap'
    _write_run(path, run('P92', Condition.TEST_TRACK), spec, with_vehicle=False)
    truth.problem_paths['no-vehicle-state'] = path
    path = folder / 'P93_test-track_short.mcap'
    _write_run(path, run('P93', Condition.TEST_TRACK), spec, end_s=0.5 * spec.duration_s)
    truth.problem_paths['partial'] = path
    path = folder / 'P01_on-road_false-start.mcap'
    _write_run(path, run('P01', Condition.ON_ROAD, session=9), spec, end_s=40.0)
    truth.problem_paths['duplicate'] = path
