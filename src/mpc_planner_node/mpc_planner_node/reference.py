"""Reference drives: reading, resampling, the paper's low-pass, averaging, stop detection.

Input formats:

* **CSV** with a header row naming the columns ``t, ax, ay`` and optionally ``v`` and
  ``yaw_rate`` (SI: s, m/s^2, m/s, rad/s; any order, other columns ignored; ``#`` lines are
  comments).  Aliases from the suite's message fields are accepted (``t_s``, ``ax_mps2``,
  ``ay_mps2``, ``speed_mps``/``v_mps``, ``yaw_rate_radps``).
* **MCAP** recorded by the suite: the ``vehicle/state`` topic (VehicleState); time is the
  message header stamp (the CAN frame time), falling back to the log time.

Preprocessing (:func:`preprocess`) follows the paper: resample to the MPC step ``Ts`` (an
anti-aliasing polyphase resampler when the source rate is a multiple of ``1/Ts``, otherwise a
moving average over ``Ts`` followed by linear interpolation), then the zero-phase low-pass of
Table "Zero-phase low-pass filter settings" (:func:`motion_sickness.filters.paper_lowpass`,
design from :class:`~mpc_planner_node.config.ReferenceSettings`) on ``ax`` and ``ay``, then the
removal of slow offsets below the motion-sickness band
(:func:`motion_sickness.filters.remove_drift`; not in the paper, see the settings).  The
resampled, unfiltered ``ax`` and ``ay`` are kept beside (``ax_raw_mps2``, ``ay_raw_mps2``): the
fidelity report measures the plan against them, the ISO 2631-1 dose of the road.  The speed is
resampled but not low-passed (it only serves the stop detection).

Several drives are averaged into one (:func:`average`), as the paper does with five drives: each
drive is aligned to the first by the lag that maximises the cross-correlation of the filtered
lateral acceleration (limited to ``max_lag_s``; ``align='time'`` uses the time stamps as they
are), cut to the common stretch, and ``ax``, ``ay`` and ``v`` are averaged sample by sample.
A stop is therefore reproduced where the averaged speed stands still, i.e. where the drives
agree on it (the paper replicates "the most occurring stops").
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, replace
import math
from pathlib import Path

import numpy as np

from motion_sickness import DEFAULT_LOWPASS, paper_lowpass, remove_drift
from mpc_planner_node.config import ReferenceSettings, StandstillSettings
from mpc_planner_node.errors import Error
from road2track_core.io import read_messages
from road2track_core.io.files import iter_text_lines, shorten

ALIASES = {
    't': ('t', 't_s', 'time', 'time_s'),
    'ax': ('ax', 'ax_mps2'),
    'ay': ('ay', 'ay_mps2'),
    'v': ('v', 'v_mps', 'speed', 'speed_mps'),
    'yaw_rate': ('yaw_rate', 'yaw_rate_radps', 'r'),
}


class ReferenceDataError(Error, ValueError):
    """A reference file is missing columns, has bad samples or is too short."""


@dataclass(frozen=True)
class Reference:
    """One reference drive (or the average of several) on a time grid.

    :param t_s: sample times [s]; strictly increasing.
    :param ax_mps2: longitudinal acceleration [m/s^2].
    :param ay_mps2: lateral acceleration [m/s^2] (left positive).
    :param v_mps: speed [m/s], or ``None`` if the source has none (then no stops are found).
    :param yaw_rate_radps: yaw rate [rad/s] or ``None``.
    :param sources: file names it came from.
    :param ax_raw_mps2: ``ax`` resampled but neither low-passed nor de-drifted (or ``None``).
    :param ay_raw_mps2: the same for ``ay``.
    """

    t_s: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    v_mps: np.ndarray | None = None
    yaw_rate_radps: np.ndarray | None = None
    sources: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default=())
    ax_raw_mps2: np.ndarray | None = None
    ay_raw_mps2: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        if t.ndim != 1 or len(t) < 2:
            raise ReferenceDataError(f'reference {self.sources}: expected at least 2 samples, '
                                     f'got {t.size}')
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ReferenceDataError(f'reference {self.sources}: time must be finite and strictly '
                                     'increasing')
        object.__setattr__(self, 't_s', t)
        for name in ('ax_mps2', 'ay_mps2', 'v_mps', 'yaw_rate_radps', 'ax_raw_mps2',
                     'ay_raw_mps2'):
            val = getattr(self, name)
            if val is None:
                continue
            arr = np.asarray(val, dtype=float)
            if arr.shape != t.shape:
                raise ReferenceDataError(f'reference {self.sources}: {name} has {arr.size} '
                                         f'samples, time has {t.size}')
            bad = ~np.isfinite(arr)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ReferenceDataError(f'reference {self.sources}: {name} is not finite at '
                                         f't = {t[i]:.3f} s (sample {i})')
            object.__setattr__(self, name, arr)

    @property
    def duration_s(self) -> float:
        """Length of the drive [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def fs_hz(self) -> float:
        """Median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t_s)))

    def head(self, n: int) -> Reference:
        """Return the first ``n`` samples (every series cut alike)."""
        def cut(arr: np.ndarray | None) -> np.ndarray | None:
            return None if arr is None else arr[:n]

        return replace(self, t_s=self.t_s[:n], ax_mps2=self.ax_mps2[:n],
                       ay_mps2=self.ay_mps2[:n], v_mps=cut(self.v_mps),
                       yaw_rate_radps=cut(self.yaw_rate_radps),
                       ax_raw_mps2=cut(self.ax_raw_mps2), ay_raw_mps2=cut(self.ay_raw_mps2))


@dataclass(frozen=True)
class StopEvent:
    """A standstill of the reference and the profile to reproduce it.

    :param t_start_s: reference time the car comes to rest [s].
    :param t_end_s: reference time it pulls away [s].
    :param decel_mps2: desired deceleration (positive) from the braking phase [m/s^2].
    :param accel_mps2: desired acceleration from the pulling-away phase [m/s^2].
    """

    t_start_s: float
    t_end_s: float
    decel_mps2: float
    accel_mps2: float

    @property
    def duration_s(self) -> float:
        """Length of the standstill [s]."""
        return self.t_end_s - self.t_start_s


@dataclass(frozen=True)
class EndEvent:
    """How the reference ends, and the speed change that ends the plan the same way.

    :param t_done_s: reference time the plan is to reach ``v_end_mps`` [s] (the time it
        comes to rest, or its last point).
    :param v_end_mps: the speed to end at: 0 if the reference stops, else its final speed
        within the speed bounds [m/s].
    :param decel_mps2: desired rate of a speed change down (positive) [m/s^2].
    :param accel_mps2: desired rate of a speed change up [m/s^2].
    """

    t_done_s: float
    v_end_mps: float
    decel_mps2: float
    accel_mps2: float


def _column(header: list[str], key: str, required: bool, path: Path) -> int | None:
    names = [h.strip().lower() for h in header]
    for alias in ALIASES[key]:
        if alias in names:
            return names.index(alias)
    if required:
        raise ReferenceDataError(f'{path}: no column {key!r} (accepted names: '
                                 f'{", ".join(ALIASES[key])}); the header is {header}')
    return None


def read_csv(path: str | Path) -> Reference:
    """Read a reference CSV (see the module docstring).

    :raises FileNotFoundError: no such file.
    :raises ReferenceDataError: missing columns, non-numeric or non-finite values, bad time.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'no such reference file: {path}')
    lines = (line for _, line in iter_text_lines(path))  # bounded line length, UTF-8 checked
    try:
        rows = [r for r in csv.reader(lines) if r and not r[0].lstrip().startswith('#')]
    except csv.Error as e:
        raise ReferenceDataError(f'{path}: not a CSV file ({e})') from None
    if len(rows) < 3:
        raise ReferenceDataError(f'{path}: expected a header row and at least 2 data rows')
    header = rows[0]
    cols = {k: _column(header, k, k in ('t', 'ax', 'ay'), path) for k in ALIASES}
    data: dict[str, list[float]] = {k: [] for k, c in cols.items() if c is not None}
    for line_no, row in enumerate(rows[1:], start=2):
        for k, c in cols.items():
            if c is None:
                continue
            try:
                data[k].append(float(row[c]))
            except (IndexError, ValueError) as e:
                raise ReferenceDataError(f'{path}: data row {line_no}: column {header[c]!r}: '
                                         f'expected a number, got '
                                         f'{shorten(row[c], 40) if c < len(row) else "nothing"!r}'
                                         ) from e
    return Reference(
        t_s=np.array(data['t']), ax_mps2=np.array(data['ax']), ay_mps2=np.array(data['ay']),
        v_mps=np.array(data['v']) if 'v' in data else None,
        yaw_rate_radps=np.array(data['yaw_rate']) if 'yaw_rate' in data else None,
        sources=(path.name,))


def read_mcap(path: str | Path, topic: str = 'vehicle/state') -> Reference:
    """Read the VehicleState topic of a suite MCAP recording.

    :raises FileNotFoundError: no such file.
    ``speed_mps`` or ``yaw_rate_radps`` NaN in every state (a car that does not report it)
    is absent (``None``), as in a CSV without the column.

    :raises ReferenceDataError: the topic is absent or has fewer than 2 messages; a value that
        is NaN in some states only.
    """
    path = Path(path)
    t, ax, ay, v, r = [], [], [], [], []
    candidates = {topic, '/' + topic.lstrip('/')}
    for _topic, msg, log_ns in read_messages(path, topics=candidates):
        try:
            st = msg.header.stamp
            ts = st.sec + st.nanosec * 1e-9 if (st.sec or st.nanosec) else log_ns * 1e-9
            t.append(ts)
            ax.append(float(msg.ax_mps2))
            ay.append(float(msg.ay_mps2))
            v.append(float(msg.speed_mps))
            r.append(float(msg.yaw_rate_radps))
        except (AttributeError, TypeError, ValueError) as e:
            raise ReferenceDataError(f'{path}: {_topic}: expected VehicleState messages ({e})'
                                     ) from e
    if len(t) < 2:
        raise ReferenceDataError(f'{path}: expected VehicleState messages on {topic!r}, '
                                 f'found {len(t)}')
    t_arr = np.array(t)
    order = np.argsort(t_arr, kind='stable')
    t_arr = t_arr[order]
    keep = np.concatenate([[True], np.diff(t_arr) > 0])  # drop duplicate stamps
    sel = order[keep]
    t_arr = t_arr[keep]
    # a car whose mapping has no speed or yaw rate sends NaN for it in every state: absent, as
    # a CSV without the column (NaN in some states only is an error, named by time)
    optional = {k: None if np.isnan(x).all() else x
                for k, x in (('speed_mps', np.array(v)[sel]),
                             ('yaw_rate_radps', np.array(r)[sel]))}
    return Reference(t_s=t_arr - t_arr[0], ax_mps2=np.array(ax)[sel], ay_mps2=np.array(ay)[sel],
                     v_mps=optional['speed_mps'], yaw_rate_radps=optional['yaw_rate_radps'],
                     sources=(path.name,),
                     notes=tuple(f'{path.name}: {k} is NaN in every state: not used'
                                 for k, x in optional.items() if x is None))


#: Largest magnitude a reference sample may have (no road car exceeds these).
PLAUSIBLE = {'ax_mps2': 50.0, 'ay_mps2': 50.0, 'v_mps': 150.0, 'yaw_rate_radps': 10.0}


def read_reference(path: str | Path) -> Reference:
    """Read a CSV or MCAP reference by its suffix.

    :raises ReferenceDataError: see :func:`read_csv` / :func:`read_mcap`; also a sample beyond
        :data:`PLAUSIBLE` (wrong units, a corrupt value), named by time and index.
    """
    path = Path(path)
    ref = read_mcap(path) if path.suffix.lower() == '.mcap' else read_csv(path)
    for name, limit in PLAUSIBLE.items():
        x = getattr(ref, name)
        if x is not None and np.any(np.abs(x) > limit):
            i = int(np.argmax(np.abs(x) > limit))
            raise ReferenceDataError(f'{path}: {name} = {x[i]:.6g} at t = {ref.t_s[i]:.3f} s '
                                     f'(sample {i}) is beyond {limit:g}; check the units')
    return ref


def _resample(t: np.ndarray, x: np.ndarray, ts: float, t_new: np.ndarray) -> np.ndarray:
    from scipy import signal

    dt = float(np.median(np.diff(t)))
    uniform = np.allclose(np.diff(t), dt, rtol=1e-3, atol=1e-6)
    ratio = ts / dt
    if uniform and abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1:
        q = int(round(ratio))
        if q == 1:
            y = x
        else:
            y = signal.resample_poly(x, 1, q, padtype='line')
        ty = t[0] + np.arange(len(y)) * ts
        return np.interp(t_new, ty, y)
    # irregular or non-integer ratio: average over one output step, then interpolate
    w = max(1, int(round(ts / dt)))
    if w > 1:
        kernel = np.ones(w) / w
        xp = np.pad(x, (w // 2, w - 1 - w // 2), mode='edge')
        x = np.convolve(xp, kernel, mode='valid')
    return np.interp(t_new, t, x)


def preprocess(ref: Reference, ts_s: float = 0.1, lowpass: bool | str = True,
               drift_highpass_hz: float | None = None) -> Reference:
    """Resample ``ref`` to ``ts_s`` (starting at t = 0), low-pass it and remove slow offsets.

    :param lowpass: ``True`` for :data:`motion_sickness.filters.DEFAULT_LOWPASS`, a design name
        (``'equiripple'``, ``'butterworth'``), or ``False`` / ``'none'`` for no low-pass.
    :param drift_highpass_hz: corner of :func:`motion_sickness.filters.remove_drift` [Hz];
        ``None``: the default of :class:`~mpc_planner_node.config.ReferenceSettings`; 0: keep.
    :raises ReferenceDataError: the drive is shorter than 20 steps or sampled slower than ``ts_s``.
    """
    if ref.duration_s < 20 * ts_s:
        raise ReferenceDataError(f'reference {ref.sources}: {ref.duration_s:.2f} s is too short '
                                 f'(expected at least {20 * ts_s:g} s)')
    if ref.fs_hz < 1 / ts_s * 0.99:
        raise ReferenceDataError(f'reference {ref.sources}: sampled at {ref.fs_hz:.2f} Hz, slower '
                                 f'than the planner step ({1 / ts_s:g} Hz)')
    design = DEFAULT_LOWPASS if lowpass is True else (lowpass or 'none')
    if drift_highpass_hz is None:
        drift_highpass_hz = ReferenceSettings().drift_highpass_hz
    t = ref.t_s - ref.t_s[0]
    n = int(math.floor(t[-1] / ts_s + 1e-9)) + 1
    tn = np.arange(n) * ts_s
    ax_raw = _resample(t, ref.ax_mps2, ts_s, tn)
    ay_raw = _resample(t, ref.ay_mps2, ts_s, tn)
    v = _resample(t, ref.v_mps, ts_s, tn) if ref.v_mps is not None else None
    r = _resample(t, ref.yaw_rate_radps, ts_s, tn) if ref.yaw_rate_radps is not None else None
    ax, ay = ax_raw, ay_raw
    if design != 'none':
        ax = paper_lowpass(ax, fs=1.0 / ts_s, design=design)
        ay = paper_lowpass(ay, fs=1.0 / ts_s, design=design)
    if drift_highpass_hz:
        ax = remove_drift(ax, 1.0 / ts_s, drift_highpass_hz)
        ay = remove_drift(ay, 1.0 / ts_s, drift_highpass_hz)
    notes = ref.notes
    if v is None:
        notes = notes + ('the reference has no speed column: standstills cannot be detected',)
    else:
        v = np.maximum(v, 0.0)
    return Reference(t_s=tn, ax_mps2=ax, ay_mps2=ay, v_mps=v, yaw_rate_radps=r,
                     sources=ref.sources, notes=notes, ax_raw_mps2=ax_raw, ay_raw_mps2=ay_raw)


def _xcorr_lag(a: np.ndarray, b: np.ndarray, max_lag: int) -> int:
    """Return the lag ``L`` (samples) maximising ``sum a[i] b[i - L]`` with ``|L| <= max_lag``."""
    from scipy import signal

    a = a - a.mean()
    b = b - b.mean()
    c = signal.correlate(a, b, mode='full', method='fft')
    lags = signal.correlation_lags(len(a), len(b), mode='full')
    sel = np.abs(lags) <= max_lag
    return int(lags[sel][np.argmax(c[sel])])


def average(refs: list[Reference], align: str = 'xcorr', max_lag_s: float = 30.0
            ) -> tuple[Reference, list[float]]:
    """Average preprocessed references (same step) into one; return it and the lags applied.

    :param refs: outputs of :func:`preprocess` with the same time step.
    :param align: ``'xcorr'`` (lag of the best cross-correlation of ``ay``) or ``'time'``.
    :param max_lag_s: largest shift tried [s].
    :returns: the averaged reference and each input's shift [s] (first is 0).
    :raises ReferenceDataError: mixed steps, an unknown ``align`` or no common stretch.
    """
    if not refs:
        raise ReferenceDataError('average: expected at least one reference')
    if align not in ('xcorr', 'time'):
        raise ReferenceDataError(f"average: align must be 'xcorr' or 'time', got {align!r}")
    if len(refs) == 1:
        return refs[0], [0.0]
    ts = float(refs[0].t_s[1] - refs[0].t_s[0])
    for r in refs[1:]:
        if abs((r.t_s[1] - r.t_s[0]) - ts) > 1e-9:
            raise ReferenceDataError('average: the references have different time steps; '
                                     'preprocess them with the same ts_s')
    starts, lo, hi = _common_stretch(refs, align, int(round(max_lag_s / ts)))

    def mean(name: str, *needed: str) -> np.ndarray | None:
        """The field ``name`` averaged over the common stretch (None where one lacks it)."""
        if any(getattr(r, f) is None for r in refs for f in (name, *needed)):
            return None
        return np.mean([getattr(r, name)[lo + s:hi + s]
                        for s, r in zip(starts, refs, strict=True)], axis=0)

    notes: tuple[str, ...] = ()
    for r in refs:
        notes += tuple(n for n in r.notes if n not in notes)
    out = Reference(t_s=np.arange(hi - lo) * ts, ax_mps2=mean('ax_mps2'),
                    ay_mps2=mean('ay_mps2'), v_mps=mean('v_mps'),
                    yaw_rate_radps=mean('yaw_rate_radps'),
                    sources=tuple(s for r in refs for s in r.sources), notes=notes,
                    ax_raw_mps2=mean('ax_raw_mps2', 'ay_raw_mps2'),
                    ay_raw_mps2=mean('ay_raw_mps2', 'ax_raw_mps2'))
    return out, [-s * ts for s in starts]


def _common_stretch(refs: list[Reference], align: str, max_lag: int
                    ) -> tuple[list[int], int, int]:
    """Align the references on the first; return (each one's start shift, lo, hi).

    ``lo:hi`` is the stretch, in the first reference's samples, that all of them cover.

    :raises ReferenceDataError: it is shorter than 20 samples.
    """
    starts = [0]
    for r in refs[1:]:
        lag = _xcorr_lag(refs[0].ay_mps2, r.ay_mps2, max_lag) if align == 'xcorr' else 0
        starts.append(-lag)  # r's sample i corresponds to the first's sample i + lag
    # in the first drive's index: drive j covers [lag_j, lag_j + len_j)
    lo = max(-s for s in starts)
    lo = max(lo, 0)
    hi = min(-s + len(r.t_s) for s, r in zip(starts, refs, strict=True))
    if hi - lo < 20:
        raise ReferenceDataError('average: the aligned references have no common stretch of at '
                                 'least 20 samples')
    return starts, lo, hi


def _phase_mean(ax: np.ndarray, idx: np.ndarray, sign: float, thr: float) -> float | None:
    vals = ax[idx] * sign
    sel = vals > thr
    if not np.any(sel):
        return None
    return float(np.mean(vals[sel]))


def find_stops(ref: Reference, settings: StandstillSettings, decel_max_mps2: float,
               accel_max_mps2: float) -> list[StopEvent]:
    """Return the standstills of a preprocessed reference (see :class:`StandstillSettings`).

    A standstill at the very start or end of the drive is not a stop to reproduce (the plan
    starts moving at ``x_init`` and ends where the reference ends).
    """
    if not settings.enabled or ref.v_mps is None:
        return []
    v, t, ax = ref.v_mps, ref.t_s, ref.ax_mps2
    ts = float(t[1] - t[0])
    still = v < settings.speed_threshold_mps
    events = []
    i, n = 0, len(v)
    while i < n:
        if not still[i]:
            i += 1
            continue
        j = i
        while j < n and still[j]:
            j += 1
        if i > 0 and j < n and (j - i) * ts >= settings.min_duration_s:
            # braking phase: contiguous moving stretch before i where ax < -phase threshold
            b = i - 1
            while b > 0 and not still[b - 1] and ax[b - 1] < -settings.phase_ax_mps2 * 0.5:
                b -= 1
            a = j
            while a < n - 1 and not still[a + 1] and ax[a + 1] > settings.phase_ax_mps2 * 0.5:
                a += 1
            dec = _phase_mean(ax, np.arange(b, i), -1.0, settings.phase_ax_mps2)
            acc = _phase_mean(ax, np.arange(j, a + 1), 1.0, settings.phase_ax_mps2)
            dec = settings.default_decel_mps2 if dec is None else dec
            acc = settings.default_accel_mps2 if acc is None else acc
            dec = float(np.clip(dec, settings.min_rate_mps2, decel_max_mps2))
            acc = float(np.clip(acc, settings.min_rate_mps2, accel_max_mps2))
            events.append(StopEvent(float(t[i]), float(t[j]), dec, acc))
        i = j
    return events


def find_end(ref: Reference, settings: StandstillSettings, v_bounds: tuple[float, float],
             decel_max_mps2: float, accel_max_mps2: float) -> EndEvent | None:
    """Return how the plan of ``ref`` is to end (``settings.end_as_road``), or None.

    A reference that comes to rest before its end (speed below ``speed_threshold_mps`` from
    some point on) ends in a standstill at the time it came to rest, reached at its final
    braking phase's mean deceleration (as a stop of :func:`find_stops`); any other ends at its
    final speed, limited to ``v_bounds``, reached on its last point at the road's mean ``|a_x|``
    over its last 10 s, within ``[min_rate_mps2, default_decel_mps2]`` (``default_accel_mps2``
    up).  None without speeds or when disabled.
    """
    if not (settings.enabled and settings.end_as_road) or ref.v_mps is None:
        return None
    v, t, ax = ref.v_mps, ref.t_s, ref.ax_mps2
    still = v < settings.speed_threshold_mps
    if not still[-1]:
        # the road's own rate over its last 10 s (gentle: the car's follower lags a hard one)
        tail = np.abs(ax[t >= t[-1] - 10.0])
        rate = float(np.mean(tail)) if tail.size else settings.default_decel_mps2
        rate = max(settings.min_rate_mps2, rate)
        return EndEvent(float(t[-1]), float(np.clip(v[-1], *v_bounds)),
                        min(rate, settings.default_decel_mps2, decel_max_mps2),
                        min(rate, settings.default_accel_mps2, accel_max_mps2))
    accel = float(min(settings.default_accel_mps2, accel_max_mps2))
    i = len(v) - 1
    while i > 0 and still[i - 1]:
        i -= 1
    b = i - 1
    while b > 0 and not still[b - 1] and ax[b - 1] < -settings.phase_ax_mps2 * 0.5:
        b -= 1
    dec = _phase_mean(ax, np.arange(max(b, 0), i), -1.0, settings.phase_ax_mps2)
    dec = settings.default_decel_mps2 if dec is None else dec
    return EndEvent(float(t[i]), 0.0,
                    float(np.clip(dec, settings.min_rate_mps2, decel_max_mps2)), accel)
