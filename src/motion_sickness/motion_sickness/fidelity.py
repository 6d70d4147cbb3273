"""Fidelity beyond the total dose: how closely a *ride* reproduces the *road*'s motion.

Per axis, per frequency band and over time.  A total MSDV can match while
the motion does not (dose matching makes the total agree almost by construction).
:func:`compare` measures, for each axis the two records share (by default ``x``, ``y`` and
``yaw``), with the weighting of :class:`~motion_sickness.msdv.MsdvConfig` (ISO 2631-1 Wf by
default; ``yaw`` is a yaw *rate*, weighted as yaw acceleration, ``s Wf``, the
paper's "MSDV based on the yaw accelerations"):

**Dose per octave band.**  The weighted signal ``a_w`` of the whole record is split by its
periodogram (FFT of the record, no window, no zero padding) into the octave bands
:data:`OCTAVE_CENTRES_HZ` (0.0625, 0.125, 0.25, 0.5 and 1 Hz; edges ``f_c / sqrt 2`` and
``f_c sqrt 2``, so 0.0442-1.414 Hz in all) plus what lies ``below`` and ``above`` them.
``MSDV_b^2 = T sum_{k in b} w_k |A_k|^2 / N`` (``w_k = 2`` except at DC and Nyquist); by
Parseval the band doses add up, as squares, to the record's ``MSDV^2`` exactly (doses add as
squares: ``MSDV^2`` is the energy).  A band's *share* is ``MSDV_b^2 / MSDV^2`` of its own
record; the band *ratio* is ride / road of ``MSDV_b``.

**Running MSDV.**  ``MSDV(t) = (integral_0^t a_w^2)^(1/2)`` of each record on a common time base:
the time elapsed since each record's first sample, every ``running_step_s`` over the shorter
record.  A sample stands for its interval (the rectangle rule of
:func:`~motion_sickness.msdv.compute_msdv`), so at the record's end ``MSDV(t)`` is its MSDV.
The deviation is ``ride(t) / road(t) - 1``; the *worst* is the largest in magnitude from
``running_from_s`` (default the third minute, 180 s) on.

**Correlation at the best lag.**  The Pearson correlation of the two weighted signals (on a
common grid at the lower of the two rates, over the time both cover), maximised over lags of at
most ``max_lag_s`` (default 5 s) either way, each lag over the samples the shifted signals
share.  A positive lag means the ride comes later than the road.  The search is bounded on
purpose: over a whole drive a large lag would pair unrelated events.

**MSDV_total** of the translational axes named in ``total_axes`` (``x`` and ``y``, the paper's
47-participant analysis), with the config's k factors.

Plain numpy and scipy, no ROS; import it in a notebook::

    from motion_sickness.fidelity import compare, check_targets
    fid = compare(t_road, {'x': ax, 'y': ay, 'yaw': r}, t_ride, {'x': ax2, 'y': ay2, 'yaw': r2})
    fid.axes['y'].bands[2].ratio, fid.axes['y'].correlation, fid.axes['y'].running_worst_pct
    [c.text for c in check_targets(fid)]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
from types import MappingProxyType
from typing import Any

import numpy as np

from motion_sickness.errors import InputError, SettingsError
from motion_sickness.filters import weight
from motion_sickness.msdv import AXES, ROTATIONAL_AXES, MsdvConfig, _prepare
from road2track_core import Param, check_fields

#: Centres of the octave bands of the motion-sickness range [Hz] (0.0625-1 Hz).
OCTAVE_CENTRES_HZ = (0.0625, 0.125, 0.25, 0.5, 1.0)
#: Axes compared by default.
DEFAULT_AXES = ('x', 'y', 'yaw')


#: The limits of :class:`FidelitySettings`' times (no node declares them; the defaults are the
#: dataclass's: ``test_fidelity.py`` checks it). ``running_step_s`` must also be > 0.
FIDELITY_PARAMS = (
    Param('max_lag_s', 5.0, 'The correlation\'s lag search covers [-max_lag_s, max_lag_s] [s].',
          min_value=0.0, field='max_lag_s'),
    Param('running_from_s', 180.0, 'The worst running-MSDV deviation counts from this time '
          'on [s].', min_value=0.0, field='running_from_s'),
    Param('running_step_s', 1.0, 'Step of the running-MSDV time base [s] (> 0).',
          min_value=0.0, field='running_step_s'),
)


@dataclass(frozen=True)
class FidelitySettings:
    """What :func:`compare` measures and how.

    :param axes: axes to compare (those present in both records are used).
    :param band_centres_hz: octave band centres [Hz], increasing, each at least twice the last.
    :param max_lag_s: the correlation's lag search covers ``[-max_lag_s, max_lag_s]`` [s].
    :param running_from_s: the worst running-MSDV deviation counts from this time on [s].
    :param running_step_s: step of the running-MSDV time base [s].
    :param total_axes: translational axes of MSDV_total.
    :param msdv: weightings, k factors and filter start (default: Wf, k = 1, steady start).
    """

    axes: tuple[str, ...] = DEFAULT_AXES
    band_centres_hz: tuple[float, ...] = OCTAVE_CENTRES_HZ
    max_lag_s: float = 5.0
    running_from_s: float = 180.0
    running_step_s: float = 1.0
    total_axes: tuple[str, ...] = ('x', 'y')
    msdv: MsdvConfig = field(default_factory=MsdvConfig)

    def __post_init__(self) -> None:
        for name in ('axes', 'total_axes'):
            vals = tuple(getattr(self, name))
            bad = [a for a in vals if a not in AXES]
            if bad or not vals:
                raise SettingsError(f'{name}: expected some of {", ".join(AXES)}, got {vals!r}')
            object.__setattr__(self, name, vals)
        c = tuple(float(v) for v in self.band_centres_hz)
        octaves = all(b >= 2 * a * (1 - 1e-9) for a, b in zip(c, c[1:], strict=False))
        if not c or c[0] <= 0 or not octaves:
            raise SettingsError(f'band_centres_hz: expected positive, increasing octave centres '
                              f'(each at least twice the last), got {self.band_centres_hz!r}')
        object.__setattr__(self, 'band_centres_hz', c)
        check_fields(self, FIDELITY_PARAMS, SettingsError)
        if self.running_step_s <= 0:
            raise SettingsError(f'running_step_s: expected a step > 0 s, got '
                                f'{self.running_step_s!r}')

    def band_edges_hz(self) -> np.ndarray:
        """Return the ``n + 1`` band edges [Hz]: ``f_c / sqrt 2`` and the last ``f_c sqrt 2``."""
        c = np.asarray(self.band_centres_hz)
        return np.append(c / math.sqrt(2.0), c[-1] * math.sqrt(2.0))


@dataclass(frozen=True)
class BandDose:
    """The dose of one frequency band in the road and the ride.

    :param label: ``'0.0625 Hz'``, ..., ``'below'`` or ``'above'`` the octave bands.
    :param centre_hz: band centre [Hz] (``None`` for ``below`` / ``above``).
    :param lo_hz: lower edge [Hz] (inclusive); ``0`` for ``below``.
    :param hi_hz: upper edge [Hz] (exclusive); Nyquist of the faster record for ``above``.
    :param road: the road's MSDV in the band [m/s^1.5 or rad/s^1.5].
    :param ride: the ride's MSDV in the band.
    :param road_share: the band's share of the road's ``MSDV^2`` (0-1).
    :param ride_share: the band's share of the ride's ``MSDV^2`` (0-1).
    :param ratio: ``ride / road`` (``None`` when the road has no dose in the band).
    """

    label: str
    centre_hz: float | None
    lo_hz: float
    hi_hz: float
    road: float
    ride: float
    road_share: float
    ride_share: float
    ratio: float | None

    @property
    def difference_pct(self) -> float | None:
        """``(ride - road) / road * 100`` (``None`` when the road has no dose in the band)."""
        return None if self.ratio is None else (self.ratio - 1.0) * 100.0


@dataclass(frozen=True)
class AxisFidelity:
    """How well the ride reproduces the road on one axis (see the module docstring).

    :param axis: the axis (``x``, ``y``, ``yaw``, ...).
    :param road_msdv: the road's MSDV over its whole record.
    :param ride_msdv: the ride's MSDV over its whole record.
    :param bands: the octave bands, lowest first.
    :param below: the dose below the lowest band edge.
    :param above: the dose above the highest band edge.
    :param correlation: Pearson correlation of the weighted signals at ``lag_s``.
    :param lag_s: the best lag [s] (positive: the ride comes later).
    :param running_t_s: the common time base of the running MSDV [s].
    :param running_road: the road's MSDV(t).
    :param running_ride: the ride's MSDV(t).
    :param running_worst_pct: the signed largest ``(ride / road - 1) * 100`` from
        ``running_from_s`` on (``None`` when the records are shorter).
    :param running_worst_at_s: where it is [s].
    """

    axis: str
    road_msdv: float
    ride_msdv: float
    bands: tuple[BandDose, ...]
    below: BandDose
    above: BandDose
    correlation: float | None
    lag_s: float | None
    running_t_s: np.ndarray
    running_road: np.ndarray
    running_ride: np.ndarray
    running_worst_pct: float | None
    running_worst_at_s: float | None

    @property
    def ratio(self) -> float | None:
        """Ride / road MSDV (``None`` when the road has no dose)."""
        return self.ride_msdv / self.road_msdv if self.road_msdv > 0 else None

    @property
    def difference_pct(self) -> float | None:
        """``(ride - road) / road * 100`` of the MSDV."""
        r = self.ratio
        return None if r is None else (r - 1.0) * 100.0

    @property
    def unit(self) -> str:
        """Unit of the MSDV values."""
        return 'rad/s^1.5' if self.axis in ROTATIONAL_AXES else 'm/s^1.5'

    def running_deviation_pct(self) -> np.ndarray:
        """Return ``(ride(t) / road(t) - 1) * 100`` on the time base (NaN where road is 0)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            d = (self.running_ride / self.running_road - 1.0) * 100.0
        return np.where(self.running_road > 0, d, np.nan)

    def to_dict(self, series: bool = False) -> dict[str, Any]:
        """Return the numbers as JSON-able dicts (``series``: with the running MSDV arrays)."""
        out = {
            'road_msdv': self.road_msdv, 'ride_msdv': self.ride_msdv, 'ratio': self.ratio,
            'difference_pct': self.difference_pct, 'unit': self.unit,
            'bands': [_band_dict(b) for b in (*self.bands, self.below, self.above)],
            'correlation': self.correlation, 'lag_s': self.lag_s,
            'running_worst_pct': self.running_worst_pct,
            'running_worst_at_s': self.running_worst_at_s,
        }
        if series:
            out['running'] = {'t_s': self.running_t_s.tolist(),
                              'road': self.running_road.tolist(),
                              'ride': self.running_ride.tolist()}
        return out


def _band_dict(b: BandDose) -> dict[str, Any]:
    return {'label': b.label, 'centre_hz': b.centre_hz, 'lo_hz': b.lo_hz, 'hi_hz': b.hi_hz,
            'road': b.road, 'ride': b.ride, 'road_share': b.road_share,
            'ride_share': b.ride_share, 'ratio': b.ratio, 'difference_pct': b.difference_pct}


@dataclass(frozen=True)
class Fidelity:
    """The result of :func:`compare`: per axis, and MSDV_total of ``settings.total_axes``.

    :param axes: axis -> :class:`AxisFidelity`, in the suite's axis order.
    :param road_total: the road's MSDV_total (``None`` when no total axis is compared).
    :param ride_total: the ride's MSDV_total.
    :param road_duration_s: length of the road record [s].
    :param ride_duration_s: length of the ride record [s].
    :param missing_axes: asked-for axes that one of the records does not have.
    :param settings: how it was measured.
    """

    axes: Mapping[str, AxisFidelity]
    road_total: float | None
    ride_total: float | None
    road_duration_s: float
    ride_duration_s: float
    missing_axes: tuple[str, ...]
    settings: FidelitySettings

    @property
    def total_difference_pct(self) -> float | None:
        """``(ride - road) / road * 100`` of MSDV_total."""
        if not self.road_total or self.ride_total is None:
            return None
        return (self.ride_total / self.road_total - 1.0) * 100.0

    def to_dict(self, series: bool = False) -> dict[str, Any]:
        """Return a JSON-able dict (``series``: with the running MSDV arrays)."""
        s = self.settings
        return {
            'axes': {a: r.to_dict(series) for a, r in self.axes.items()},
            'total': {'axes': list(s.total_axes), 'road': self.road_total,
                      'ride': self.ride_total, 'difference_pct': self.total_difference_pct},
            'road_duration_s': self.road_duration_s, 'ride_duration_s': self.ride_duration_s,
            'missing_axes': list(self.missing_axes),
            'settings': {'band_centres_hz': list(s.band_centres_hz), 'max_lag_s': s.max_lag_s,
                         'running_from_s': s.running_from_s,
                         'running_step_s': s.running_step_s,
                         'weighting': {a: s.msdv.weighting[a] for a in self.axes}},
        }


@dataclass(frozen=True)
class Weighted:
    """A record's weighted signals: ``fs_hz``, ``duration_s`` and axis -> ``a_w`` samples."""

    fs_hz: float
    duration_s: float
    signals: Mapping[str, np.ndarray]


def weighted_signals(t: np.ndarray, signals: Mapping[str, Any],
                     config: MsdvConfig | None = None) -> Weighted:
    """Return the weighted signals of a uniform record, the same filter as the MSDV.

    :param t: time stamps [s], uniform (:func:`motion_sickness.msdv.check_uniform`).
    :param signals: axis -> samples (accelerations [m/s^2], angular rates [rad/s]).
    :param config: weightings and filter start (default Wf, steady start).
    :raises InputError: bad samples or time stamps (named).
    :raises SettingsError: an unknown axis.
    """
    config = config or MsdvConfig()
    t, fs, arrays = _prepare(t, signals, config)
    out = {a: weight(x, fs, config.weighting[a], a in ROTATIONAL_AXES, config.initial_state)
           for a, x in arrays.items()}
    return Weighted(fs, len(t) / fs, MappingProxyType(out))


def band_energy(y: np.ndarray, fs: float, edges_hz: np.ndarray) -> np.ndarray:
    """Return ``T sum a_w^2`` of ``y`` split at ``edges_hz``: below, each band, above.

    The periodogram of the whole record (Parseval): the ``len(edges) + 1`` values add up to
    ``T sum y^2``, the record's ``MSDV^2``, to rounding.  A bin at ``f`` belongs to the band with
    ``lo <= f < hi``.
    """
    y = np.asarray(y, dtype=float)
    n = len(y)
    spec = np.abs(np.fft.rfft(y)) ** 2 / n
    spec[1:] *= 2.0
    if n % 2 == 0:
        spec[-1] /= 2.0  # the Nyquist bin appears once
    f = np.fft.rfftfreq(n, d=1.0 / fs)
    idx = np.searchsorted(np.asarray(edges_hz, dtype=float), f, side='right')
    return np.bincount(idx, weights=spec, minlength=len(edges_hz) + 1) / fs


def running_msdv(y: np.ndarray, fs: float, t_s: np.ndarray) -> np.ndarray:
    """Return MSDV(t) of the weighted signal ``y`` at the elapsed times ``t_s`` [s].

    Sample ``n`` stands for ``[n T, (n + 1) T)``; the cumulative energy is interpolated
    linearly in between, so ``MSDV(N T)`` is the record's MSDV.  Times past the end hold it.
    """
    y = np.asarray(y, dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(y * y) / fs])
    tc = np.arange(len(cum)) / fs
    return np.sqrt(np.interp(t_s, tc, cum))


def best_lag_correlation(a: np.ndarray, b: np.ndarray, fs: float, max_lag_s: float
                         ) -> tuple[float | None, float | None]:
    """Return ``(r, lag_s)``: the largest Pearson correlation of ``a`` and ``b`` over lags.

    Lag ``L`` samples pairs ``a[i]`` with ``b[i + L]`` over the samples both shifted signals
    have; ``|L| <= max_lag_s fs`` and at most half the length.  Positive: ``b`` comes later.
    Exact per lag (FFT cross-correlation with running sums), ``O(n log n)``.  ``(None, None)``
    when a signal is constant over every lag's overlap.

    :raises InputError: the signals differ in length or have fewer than 4 samples.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = len(a)
    if b.shape != a.shape or a.ndim != 1 or n < 4:
        raise InputError(f'correlation: expected two 1-D signals of the same length >= 4, got '
                         f'shapes {a.shape} and {b.shape}')
    max_lag = min(int(math.floor(max_lag_s * fs + 1e-9)), n // 2)
    lags = np.arange(-max_lag, max_lag + 1)
    m = 1 << int(math.ceil(math.log2(2 * n)))
    xc = np.fft.irfft(np.conj(np.fft.rfft(a, m)) * np.fft.rfft(b, m), m)
    sxy = xc[lags % m]  # sum_i a[i] b[i + L]
    ca = np.concatenate([[0.0], np.cumsum(a)])
    cb = np.concatenate([[0.0], np.cumsum(b)])
    ca2 = np.concatenate([[0.0], np.cumsum(a * a)])
    cb2 = np.concatenate([[0.0], np.cumsum(b * b)])
    a0 = np.maximum(0, -lags)
    a1 = n - np.maximum(0, lags)  # a's overlap [a0, a1), b's [a0 + L, a1 + L)
    cnt = (a1 - a0).astype(float)
    sa, sb = ca[a1] - ca[a0], cb[a1 + lags] - cb[a0 + lags]
    saa, sbb = ca2[a1] - ca2[a0], cb2[a1 + lags] - cb2[a0 + lags]
    cov = sxy - sa * sb / cnt
    var = np.maximum(saa - sa * sa / cnt, 0.0) * np.maximum(sbb - sb * sb / cnt, 0.0)
    scale = max(float(np.max(saa)), float(np.max(sbb)), 1e-300)
    ok = var > (1e-12 * scale) ** 2
    if not np.any(ok):
        return None, None
    r = np.full(len(lags), -np.inf)
    r[ok] = cov[ok] / np.sqrt(var[ok])
    i = int(np.argmax(r))
    return float(min(1.0, max(-1.0, r[i]))), float(lags[i] / fs)


def _common_grid(road: Weighted, ride: Weighted, axis: str) -> tuple[np.ndarray, np.ndarray,
                                                                       float]:
    """Both weighted signals of ``axis`` on one grid: the lower rate, over the common time."""
    fs = min(road.fs_hz, ride.fs_hz)
    dur = min(road.duration_s, ride.duration_s)
    n = int(math.floor(dur * fs + 1e-9))
    t = np.arange(n) / fs

    def on_grid(w: Weighted) -> np.ndarray:
        y = w.signals[axis]
        if abs(w.fs_hz - fs) < 1e-9 * fs:
            return y[:n]
        return np.interp(t, np.arange(len(y)) / w.fs_hz, y)

    return on_grid(road), on_grid(ride), fs


def _bands(road_e: np.ndarray, ride_e: np.ndarray, s: FidelitySettings, nyquist: float
           ) -> list[BandDose]:
    """BandDose rows (below, octave bands, above) from the two records' band energies."""
    edges = s.band_edges_hz()
    tot_road, tot_ride = float(road_e.sum()), float(ride_e.sum())
    labels = ['below', *(f'{c:g} Hz' for c in s.band_centres_hz), 'above']
    centres = [None, *s.band_centres_hz, None]
    los = [0.0, *edges]
    his = [*edges, max(nyquist, float(edges[-1]))]
    out = []
    for i, label in enumerate(labels):
        er, eg = float(road_e[i]), float(ride_e[i])
        out.append(BandDose(label, centres[i], float(los[i]), float(his[i]), math.sqrt(er),
                            math.sqrt(eg), er / tot_road if tot_road > 0 else 0.0,
                            eg / tot_ride if tot_ride > 0 else 0.0,
                            math.sqrt(eg / er) if er > 0 else None))
    return out


def _running(yr: np.ndarray, yg: np.ndarray, road: Weighted, ride: Weighted,
             s: FidelitySettings) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                           float | None, float | None]:
    """The running MSDV of both on the common time base and its worst deviation."""
    dur = min(road.duration_s, ride.duration_s)
    t = np.arange(0.0, dur + 1e-9, s.running_step_s)
    if t[-1] < dur - 1e-9:
        t = np.append(t, dur)
    mr = running_msdv(yr, road.fs_hz, t)
    mg = running_msdv(yg, ride.fs_hz, t)
    sel = (t >= s.running_from_s - 1e-9) & (mr > 0)
    if not np.any(sel):
        return t, mr, mg, None, None
    dev = mg[sel] / mr[sel] - 1.0
    i = int(np.argmax(np.abs(dev)))
    return t, mr, mg, float(dev[i] * 100.0), float(t[sel][i])


def compare_axis(road: Weighted, ride: Weighted, axis: str,
                 settings: FidelitySettings | None = None) -> AxisFidelity:
    """Return the fidelity of one ``axis`` both weighted records have (module docstring)."""
    s = settings or FidelitySettings()
    yr, yg = road.signals[axis], ride.signals[axis]
    edges = s.band_edges_hz()
    er, eg = band_energy(yr, road.fs_hz, edges), band_energy(yg, ride.fs_hz, edges)
    bands = _bands(er, eg, s, max(road.fs_hz, ride.fs_hz) / 2)
    a, b, fs = _common_grid(road, ride, axis)
    corr, lag = best_lag_correlation(a, b, fs, s.max_lag_s) if len(a) >= 4 else (None, None)
    t, mr, mg, worst, at = _running(yr, yg, road, ride, s)
    return AxisFidelity(axis, math.sqrt(float(np.dot(yr, yr)) / road.fs_hz),
                        math.sqrt(float(np.dot(yg, yg)) / ride.fs_hz), tuple(bands[1:-1]),
                        bands[0], bands[-1], corr, lag, t, mr, mg, worst, at)


def compare(t_road: np.ndarray, road: Mapping[str, Any], t_ride: np.ndarray,
            ride: Mapping[str, Any], settings: FidelitySettings | None = None) -> Fidelity:
    """Return how closely ``ride`` reproduces ``road`` (see the module docstring).

    :param t_road: the road's time stamps [s], uniform, 10 Hz to 1 kHz.
    :param road: axis -> samples (``x``, ``y`` [m/s^2]; ``yaw`` [rad/s]; ...).
    :param t_ride: the ride's time stamps [s] (its own rate and length).
    :param ride: axis -> samples.
    :param settings: axes, bands, lag bound, running-MSDV start (defaults: see
        :class:`FidelitySettings`).
    :raises InputError: bad samples or time stamps (named, with ``road:`` or ``ride:``), or no
        axis of ``settings.axes`` in both records.
    :raises SettingsError: an unknown axis.
    """
    s = settings or FidelitySettings()
    present = [a for a in AXES if a in s.axes and a in road and a in ride]
    missing = tuple(a for a in s.axes if a not in present)
    if not present:
        raise InputError(f'fidelity: no axis of {", ".join(s.axes)} is in both records (road '
                         f'has {", ".join(road) or "none"}, ride {", ".join(ride) or "none"})')
    recs = []
    for name, t, sig in (('road', t_road, road), ('ride', t_ride, ride)):
        try:
            recs.append(weighted_signals(t, {a: sig[a] for a in present}, s.msdv))
        except InputError as e:
            raise type(e)(f'{name}: {e}') from e
    wr, wg = recs
    axes = {a: compare_axis(wr, wg, a, s) for a in present}
    tot = [a for a in s.total_axes if a in axes]

    def total(attr: str) -> float | None:
        if not tot:
            return None
        return math.sqrt(sum((s.msdv.k[a] * getattr(axes[a], attr)) ** 2 for a in tot))

    return Fidelity(MappingProxyType(axes), total('road_msdv'), total('ride_msdv'),
                    wr.duration_s, wg.duration_s, missing, s)


@dataclass(frozen=True)
class FidelityTargets:
    """Targets on a :class:`Fidelity` (defaults: the open-loop targets of the plan).

    :param msdv_pct: MSDV of each of ``msdv_axes`` within this many % of the road.
    :param msdv_axes: axes of the MSDV target.
    :param min_correlation: axis -> lowest accepted correlation at the best lag.
    :param band_min_share: bands holding at least this share of the road's ``MSDV^2`` ...
    :param band_pct: ... within this many % of the road's band MSDV.
    :param running_pct: running MSDV within this many % from ``running_from_s`` on.
    :param band_axes: axes of the band and running targets.
    """

    msdv_pct: float = 10.0
    msdv_axes: tuple[str, ...] = ('x', 'y')
    min_correlation: Mapping[str, float] = field(
        default_factory=lambda: MappingProxyType({'x': 0.7, 'y': 0.85}))
    band_min_share: float = 0.10
    band_pct: float = 20.0
    running_pct: float = 15.0
    band_axes: tuple[str, ...] = ('x', 'y')


#: The open-loop targets (issue 25): the plan against the raw road.
OPEN_LOOP_TARGETS = FidelityTargets()


@dataclass(frozen=True)
class TargetCheck:
    """One target: ``name``, the measured ``value``, the ``limit``, ``met``, and a ``text``."""

    name: str
    value: float | None
    limit: float
    met: bool
    text: str


def check_targets(fid: Fidelity, targets: FidelityTargets | None = None) -> list[TargetCheck]:
    """Return every target of ``targets`` checked on ``fid`` (an absent value is not met)."""
    tg = targets or OPEN_LOOP_TARGETS
    out: list[TargetCheck] = []

    def add(name: str, value: float | None, limit: float, ok: bool, what: str) -> None:
        shown = '-' if value is None else f'{value:+.1f}' if '%' in what else f'{value:.3f}'
        out.append(TargetCheck(name, value, limit, bool(ok and value is not None),
                               f'{name} {shown} {what}'))

    for a in tg.msdv_axes:
        r = fid.axes.get(a)
        d = None if r is None else r.difference_pct
        add(f'MSDV_{a}', d, tg.msdv_pct, d is not None and abs(d) <= tg.msdv_pct,
            f'% (within +-{tg.msdv_pct:g} %)')
    for a, lim in tg.min_correlation.items():
        r = fid.axes.get(a)
        c = None if r is None else r.correlation
        add(f'correlation_{a}', c, lim, c is not None and c >= lim, f'(>= {lim:g})')
    for a in tg.band_axes:
        r = fid.axes.get(a)
        for b in () if r is None else r.bands:
            if b.road_share >= tg.band_min_share:
                d = b.difference_pct
                add(f'band_{a}_{b.label.replace(" ", "")}', d, tg.band_pct,
                    d is not None and abs(d) <= tg.band_pct,
                    f'% ({b.road_share:.0%} of the road; within +-{tg.band_pct:g} %)')
        w = None if r is None else r.running_worst_pct
        add(f'running_{a}', w, tg.running_pct, w is not None and abs(w) <= tg.running_pct,
            f'% worst from {fid.settings.running_from_s:g} s (within +-{tg.running_pct:g} %)')
    return out
