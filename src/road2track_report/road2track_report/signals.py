"""Signal helpers of the report: uniform resampling, standstills, synchronisation on standstills.

Everything here is plain numpy on ``(t, value)`` arrays in SI units.

Resampling is a *block average*: every output sample at ``t0 + k / fs`` is the mean of the input
samples within half a period of it (at 50 Hz in and 10 Hz out, a moving average over five
samples followed by decimation, the "moving average filter" the paper applies before its
unweighted spectra).  Empty output bins are interpolated linearly from their neighbours; runs of
empty bins longer than ``max_gap_s`` are reported as gaps.

Synchronisation follows the paper's event-based comparison: the path follower on the track holds
standstills a little longer than planned and the on-road drive meets traffic, so delays
accumulate along a run.  Each signal is therefore shifted in time so that the departure from a
standstill it shares with the reference (on-road) run coincides with the reference's departure.
A coarse shift is found first by cross-correlating the lateral acceleration (the best replicated
signal) over the event window; the standstill departure nearest to that coarse alignment is then
used for the exact shift.  Without a standstill near enough, the cross-correlation shift is used
and the method says so; without either, the signal is not shifted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from road2track_report.errors import AnalysisError, InputError


@dataclass(frozen=True)
class Resampled:
    """Signals on a uniform time grid.

    :param t: the grid [s], ``t[0] + k / fs``.
    :param fs: the grid rate [Hz].
    :param values: signal name -> samples on the grid (channels with no finite input are
        left out).
    :param gaps: ``(start_s, length_s)`` of every stretch longer than ``max_gap_s`` without an
        input sample.
    """

    t: np.ndarray
    fs: float
    values: dict[str, np.ndarray]
    gaps: list[tuple[float, float]] = field(default_factory=list)


def resample_block_average(t: np.ndarray, values: dict[str, np.ndarray], fs: float,
                           max_gap_s: float = 1.0) -> Resampled:
    """Block-average irregular samples onto a uniform grid starting at ``t[0]``.

    :param t: sample times [s], non-decreasing.
    :param values: name -> samples (NaN where a sample is missing).
    :param fs: output rate [Hz].
    :param max_gap_s: stretches without samples longer than this are reported in ``gaps``.
    :raises InputError: fewer than two samples, times not finite or going backwards, ``fs``
        not positive, or a channel whose length differs from ``t``.
    """
    t = np.asarray(t, dtype=float)
    if not np.isfinite(fs) or fs <= 0:
        raise InputError(f'resampling rate: expected a positive rate in Hz, got {fs!r}')
    if t.ndim != 1 or t.size < 2:
        raise InputError(f'resampling: expected at least two samples, got {t.size}')
    if not np.all(np.isfinite(t)):
        raise InputError('resampling: sample times contain NaN or inf')
    if np.any(np.diff(t) < 0):
        raise InputError('resampling: sample times go backwards; sort the samples first')
    n_out = int(np.floor((t[-1] - t[0]) * fs + 0.5)) + 1
    idx = np.clip(np.floor((t - t[0]) * fs + 0.5).astype(np.int64), 0, n_out - 1)
    grid = t[0] + np.arange(n_out) / fs
    out: dict[str, np.ndarray] = {}
    any_filled = np.zeros(n_out, dtype=bool)
    for name, raw in values.items():
        x = np.asarray(raw, dtype=float)
        if x.shape != t.shape:
            raise InputError(f'resampling: channel {name!r} has {x.size} samples, times have '
                             f'{t.size}')
        ok = np.isfinite(x)
        if not ok.any():
            continue
        counts = np.bincount(idx[ok], minlength=n_out)
        sums = np.bincount(idx[ok], weights=x[ok], minlength=n_out)
        filled = counts > 0
        any_filled |= filled
        y = np.empty(n_out)
        y[filled] = sums[filled] / counts[filled]
        if not filled.all():
            y[~filled] = np.interp(grid[~filled], grid[filled], y[filled])
        out[name] = y
    gaps = _gaps(grid, any_filled if out else np.bincount(idx, minlength=n_out) > 0,
                 max_gap_s, fs)
    return Resampled(t=grid, fs=float(fs), values=out, gaps=gaps)


def _gaps(grid: np.ndarray, filled: np.ndarray, max_gap_s: float,
          fs: float) -> list[tuple[float, float]]:
    empty = ~filled
    if not empty.any():
        return []
    edges = np.diff(np.concatenate([[0], empty.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    out = []
    for s, e in zip(starts, ends, strict=True):
        length = (e - s + 1) / fs  # from the last sample before to the first after
        if length > max_gap_s:
            out.append((float(grid[s] - 1.0 / fs), float(length)))
    return out


def find_standstills(t: np.ndarray, speed: np.ndarray, v_stop_mps: float = 0.3,
                     min_duration_s: float = 1.0) -> list[tuple[float, float]]:
    """Return ``(start_s, departure_s)`` of every standstill (speed below ``v_stop_mps``).

    The departure is the moment the vehicle starts to move: the last sample at or below the
    standstill's speed floor (its lowest speed plus ``0.03 v_stop_mps``) before the speed
    reaches ``v_stop_mps`` again, so that it does not depend on how fast the vehicle then
    accelerates (the track is driven at a third of the road's speed).  A signal ending at a
    standstill gives its last sample.

    :raises InputError: arrays of different length or a threshold that is not positive.
    """
    t = np.asarray(t, dtype=float)
    v = np.abs(np.asarray(speed, dtype=float))
    if t.shape != v.shape:
        raise InputError(f'standstills: {t.size} times but {v.size} speeds')
    if not v_stop_mps > 0 or not min_duration_s >= 0:
        raise InputError('standstills: expected v_stop_mps > 0 and min_duration_s >= 0, got '
                         f'{v_stop_mps!r}, {min_duration_s!r}')
    if t.size == 0:
        return []
    still = np.nan_to_num(v, nan=np.inf) < v_stop_mps
    edges = np.diff(np.concatenate([[0], still.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)  # index of the first moving sample after the stop
    out = []
    for s, e in zip(starts, ends, strict=True):
        floor = float(np.nanmin(v[s:e])) + 0.03 * v_stop_mps
        low = np.flatnonzero(v[s:e] <= floor)
        t_start = t[s + low[0]]
        t_go = t[s + low[-1]] if e < t.size else t[-1]
        if t_go - t_start >= min_duration_s:
            out.append((float(t_start), float(t_go)))
    return out


@dataclass(frozen=True)
class Alignment:
    """How one signal was shifted onto the reference.

    :param shift_s: subtract from the signal's time to put it on the reference's time.
    :param method: ``'standstill'``, ``'ay-xcorr'`` or ``'none'``.
    :param reference_departure_s: the reference's departure used (reference time), or NaN.
    :param departure_s: the signal's matching departure (its own time), or NaN.
    :param detail: one sentence for the report.
    :param reference_stop_start_s: start of the reference standstill (the shift changes
        linearly over the standstill, where the vehicle does not move), or NaN.
    """

    shift_s: float
    method: str
    reference_departure_s: float
    departure_s: float
    detail: str
    reference_stop_start_s: float = float('nan')


def xcorr_lag(t_ref: np.ndarray, x_ref: np.ndarray, t_other: np.ndarray, x_other: np.ndarray,
              window: tuple[float, float], max_lag_s: float, fs: float = 10.0) -> float | None:
    """Lag [s] that best lays ``x_other(t + lag)`` over ``x_ref(t)`` within ``window``.

    Both signals are interpolated onto a ``fs`` grid; the lag maximising the normalised
    cross-correlation over ``[-max_lag_s, max_lag_s]`` is returned, or None where either signal
    is flat or does not cover the window.
    """
    t0, t1 = window
    grid = np.arange(t0, t1, 1.0 / fs)
    if grid.size < 4 or t_ref.size < 2 or t_other.size < 2:
        return None
    ref = np.interp(grid, t_ref, x_ref, left=np.nan, right=np.nan)
    ok = np.isfinite(ref)
    if ok.sum() < 4 or np.std(ref[ok]) == 0:
        return None
    ref = np.where(ok, ref - np.mean(ref[ok]), 0.0)
    best, best_lag = -np.inf, None
    n_lag = int(round(max_lag_s * fs))
    # Other signal on a grid covering every lag at once.
    big = np.arange(t0 - n_lag / fs, t1 + n_lag / fs + 0.5 / fs, 1.0 / fs)
    oth = np.interp(big, t_other, x_other, left=np.nan, right=np.nan)
    oth_ok = np.isfinite(oth)
    oth = np.where(oth_ok, oth, 0.0)
    for k in range(-n_lag, n_lag + 1):
        seg = oth[k + n_lag:k + n_lag + grid.size]
        seg_ok = oth_ok[k + n_lag:k + n_lag + grid.size]
        if seg.size < grid.size or seg_ok.sum() < 0.5 * grid.size:
            continue
        s = np.where(seg_ok, seg - seg[seg_ok].mean(), 0.0)
        den = np.sqrt(np.sum(s * s) * np.sum(ref * ref))
        if den == 0:
            continue
        c = float(np.sum(s * ref) / den)
        if c > best:
            best, best_lag = c, k / fs
    return best_lag


def align_on_standstills(ref_t: np.ndarray, ref_ay: np.ndarray,
                         ref_stops: list[tuple[float, float]], anchor_s: float,
                         other_t: np.ndarray, other_ay: np.ndarray,
                         other_stops: list[tuple[float, float]], window_s: float,
                         max_offset_s: float = 60.0, snap_s: float = 10.0) -> Alignment:
    """Find the time shift of another signal onto the reference around ``anchor_s``.

    :param ref_t, ref_ay: the reference's time [s] and lateral acceleration [m/s^2].
    :param ref_stops: the reference's standstills (:func:`find_standstills`).
    :param anchor_s: the reference departure to synchronise on (reference time) [s].
    :param other_t, other_ay, other_stops: the same for the signal to shift.
    :param window_s: length of the event window after the anchor, used for the coarse
        cross-correlation [s].
    :param max_offset_s: largest shift searched by the cross-correlation [s].
    :param snap_s: a departure of the other signal within this distance of the coarse
        alignment is taken as the same standstill [s].
    """
    coarse = xcorr_lag(ref_t, ref_ay, other_t, other_ay,
                       (anchor_s, anchor_s + window_s), max_offset_s)
    guess = anchor_s + (coarse if coarse is not None else 0.0)
    departures = np.array([end for _, end in other_stops], dtype=float)
    if departures.size:
        j = int(np.argmin(np.abs(departures - guess)))
        if abs(departures[j] - guess) <= snap_s:
            shift = float(departures[j] - anchor_s)
            return Alignment(shift, 'standstill', float(anchor_s), float(departures[j]),
                             f'departure at {departures[j]:.1f} s aligned on the reference '
                             f'departure at {anchor_s:.1f} s (shift {shift:+.1f} s)')
    if coarse is not None:
        return Alignment(float(coarse), 'ay-xcorr', float(anchor_s), float('nan'),
                         f'no standstill within {snap_s:g} s of the reference departure at '
                         f'{anchor_s:.1f} s; shifted {coarse:+.1f} s by ay cross-correlation')
    return Alignment(0.0, 'none', float(anchor_s), float('nan'),
                     'no common standstill and no lateral acceleration to correlate; '
                     'not shifted')


def align_piecewise(ref_t: np.ndarray, ref_ay: np.ndarray, ref_stops: list[tuple[float, float]],
                    anchor_s: float, other_t: np.ndarray, other_ay: np.ndarray,
                    other_stops: list[tuple[float, float]], window_s: float,
                    max_offset_s: float = 60.0, snap_s: float = 10.0) -> list[Alignment]:
    """Synchronise on every standstill of the event window, one shift per departure.

    The first shift comes from :func:`align_on_standstills` at ``anchor_s``; each later
    reference departure within ``[anchor_s, anchor_s + window_s]`` is matched to the other
    signal's departure nearest to it under the previous shift (within ``snap_s``), so delays
    that accumulate along the run (the track holding standstills longer, traffic on the road)
    are taken out at every stop.  A departure without a match keeps the previous shift
    (method ``'carried'``).

    :returns: one :class:`Alignment` per reference departure in the window, in time order.
    """
    first = align_on_standstills(ref_t, ref_ay, ref_stops, anchor_s, other_t, other_ay,
                                 other_stops, window_s, max_offset_s, snap_s)
    out = [first]
    departures = np.array([end for _, end in other_stops], dtype=float)
    shift = first.shift_s
    for ref_start, ref_dep in ref_stops:
        if ref_dep <= anchor_s + 1e-9 or ref_dep > anchor_s + window_s:
            continue
        guess = ref_dep + shift
        j = int(np.argmin(np.abs(departures - guess))) if departures.size else -1
        if j >= 0 and abs(departures[j] - guess) <= snap_s:
            shift = float(departures[j] - ref_dep)
            out.append(Alignment(shift, 'standstill', float(ref_dep), float(departures[j]),
                                 f'departure at {departures[j]:.1f} s aligned on the reference '
                                 f'departure at {ref_dep:.1f} s (shift {shift:+.1f} s)',
                                 float(ref_start)))
        else:
            out.append(Alignment(shift, 'carried', float(ref_dep), float('nan'),
                                 f'no departure within {snap_s:g} s of the reference departure '
                                 f'at {ref_dep:.1f} s; previous shift {shift:+.1f} s kept',
                                 float(ref_start)))
    return out


def shift_at(t_ref: np.ndarray, alignments: list[Alignment]) -> np.ndarray:
    """The shift [s] at each reference time (the other signal's time is ``t_ref + shift``).

    Before the first departure the first shift holds; at every later standstill the shift
    moves linearly from the previous to the new value while the reference stands still, so the
    mapping is continuous and the moving parts are shifted rigidly.
    """
    t_ref = np.asarray(t_ref, dtype=float)
    knots_t = [alignments[0].reference_departure_s]
    knots_s = [alignments[0].shift_s]
    for al in alignments[1:]:
        start = al.reference_stop_start_s
        if not np.isfinite(start) or start <= knots_t[-1]:
            start = max(knots_t[-1], al.reference_departure_s - 1e-6)
        knots_t += [start, al.reference_departure_s]
        knots_s += [knots_s[-1], al.shift_s]
    return np.interp(t_ref, knots_t, knots_s)


def pick_anchor(ref_stops: list[tuple[float, float]], event_start_s: float | None) -> float:
    """Return the reference departure to synchronise on.

    With ``event_start_s`` given, the departure nearest to it; otherwise the first departure.

    :raises AnalysisError: the reference has no standstill at all.
    """
    if not ref_stops:
        raise AnalysisError('the reference run has no standstill to synchronise on')
    departures = np.array([end for _, end in ref_stops])
    if event_start_s is None:
        return float(departures[0])
    return float(departures[int(np.argmin(np.abs(departures - event_start_s)))])
