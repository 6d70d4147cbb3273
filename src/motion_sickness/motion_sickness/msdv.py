"""Motion sickness dose value (ISO 2631-1:1997 clause 9, Annex D), offline and streaming.

Per axis ``i``, with ``a_wi`` the frequency-weighted acceleration
(:mod:`motion_sickness.weighting`) sampled at ``T = 1/fs``::

    MSDV_i   = (integral a_wi^2 dt)^(1/2)  ~  (T * sum_n a_wi[n]^2)^(1/2)      [m/s^1.5]
    rms_i    = (sum_n a_wi[n]^2 / N)^(1/2)                                     [m/s^2]
    duration = N * T
    MSDV_total = (sum_i k_i^2 MSDV_i^2)^(1/2)

The integral is the rectangle rule (each sample stands for one sample interval), the same in
:func:`compute_msdv`, :func:`msdv_over_time` and :class:`StreamingMsdv`, which therefore agree to
rounding (measured 6e-15 relative over 25 min of six axes; the suite promises 1e-9).

Axes: ``x``, ``y``, ``z`` are translational accelerations [m/s^2]; ``roll``, ``pitch``, ``yaw``
are angular **rates** [rad/s], differentiated to angular acceleration inside the weighting
filter (``s W(s)``), giving MSDV in rad/s^1.5.  Defaults: Wf on every axis and ``k_i = 1``, the
combination that reproduces the paper's MSDV table (its MSDV_t equals the root sum of squares
of all listed axes).

Filter start: by default every filter starts in steady state for the first sample
(``initial_state='steady'``), as if the signal had been constant before the record, so an offset
(gravity in ``az``, a sensor bias, a constant yaw rate) causes no start-up transient; ``'zero'``
starts from rest like MATLAB's ``filter``.

Vomiting incidence (ISO 2631-1 Annex D): ``VI = K_m * MSDV_z`` [%], ``K_m = 1/3`` for a mixed
population of adult men and women; only for the vertical axis ``z``.

Bad input, offline (:func:`compute_msdv`): NaN/inf samples, time stamps not strictly increasing,
non-uniform spacing (any interval off by more than ``max_jitter`` of the mean), gaps, and sample
rates outside 10 Hz to 1 kHz raise :class:`~motion_sickness.errors.InputError` (or its subclass
:class:`~motion_sickness.errors.SampleRateError`) naming the sample.  Resample first
(:func:`motion_sickness.io.resample_uniform`) if the record is not uniform.

Bad input, streaming (:class:`StreamingMsdv`), the documented policy -- never a silent wrong
number:

* a sample with NaN/inf in any configured axis is **rejected and counted**
  (``rejected_nonfinite``); the interval it leaves is bridged like a missing sample;
* a time stamp not after the last accepted one is **rejected and counted**
  (``rejected_backwards``); one less than half a sample interval after it is **rejected and
  counted** (``rejected_early``); a jump *back* by more than ``gap_s`` is a clock reset (bridge
  restart, replay from the start) and **restarts** the filters there (``restarts``,
  ``back_jumps``) instead of rejecting everything until the old time is reached again;
* an interval from 1.5 sample intervals up to ``gap_s`` seconds (lost frames) is bridged by
  **linear interpolation** of the missing samples (``filled``); they count as exposure time;
* an interval longer than ``gap_s`` is a **gap**: the filters **restart** in steady state at the
  next sample (``restarts``, ``gap_time_s``); the dose accumulated so far is kept, the gap adds no
  exposure time;
* a **sample-rate mismatch** -- the median interval over ``rate_window_s`` of input differs from
  ``1/fs`` by more than ``rate_tolerance`` -- raises :class:`SampleRateError`; the stream stays
  failed (every later :meth:`StreamingMsdv.push` raises) until :meth:`StreamingMsdv.reset`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
import math
from types import MappingProxyType
from typing import Any

import numpy as np
from scipy import signal

from motion_sickness.errors import InputError, SampleRateError, SettingsError
import motion_sickness.weighting as _w
from road2track_core import Param, check_fields

#: Every axis, in the suite's order.
AXES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
#: Axes whose input is an angular rate [rad/s].
ROTATIONAL_AXES = frozenset({'roll', 'pitch', 'yaw'})
#: ISO 2631-1 Annex D constant for a mixed population of adult men and women.
KM_MIXED = 1.0 / 3.0

#: The streaming input policy of :class:`MsdvConfig` as parameter rows: the one place of their
#: names, defaults, ranges and descriptions (the MSDV monitor declares them, the config checks
#: its fields against them).
INPUT_PARAMS = (
    Param('input.gap_s', 1.0, 'An input interval longer than this restarts the filters (the '
          'dose is kept) [s]; shorter dropouts are interpolated.', read_only=True,
          min_value=0.05, max_value=3600.0, field='gap_s'),
    Param('input.rate_tolerance', 0.2, 'Largest relative error of the median input interval '
          'before the rate counts as mismatched.', read_only=True, min_value=0.01,
          max_value=0.49, field='rate_tolerance'),
    Param('input.rate_window_s', 10.0, 'Input time over which the input rate is checked [s].',
          read_only=True, min_value=1.0, max_value=600.0, field='rate_window_s'),
)


def _check_axis(axis: str) -> str:
    if axis not in AXES:
        raise SettingsError(f'axis: expected one of {", ".join(AXES)}, got {axis!r}')
    return axis


@dataclass(frozen=True)
class MsdvConfig:
    """Weightings, k factors and bad-input policy of an MSDV computation (validated).

    Mappings may name only some axes; the others keep the defaults (Wf, k = 1).

    :param weighting: axis -> weighting name (``wf``, ``wd``, ``wk``, ``wc``, ``we``, ``none``).
    :param k: axis -> multiplying factor k_i in MSDV_total (finite, >= 0).
    :param initial_state: ``'steady'`` or ``'zero'`` (see module doc).
    :param max_jitter: offline: largest accepted ``|dt - T| / T`` of a time stamp interval.
    :param gap_s: streaming: an interval longer than this restarts the filters [s].
    :param rate_tolerance: streaming: largest accepted relative error of the median interval.
    :param rate_window_s: streaming: input time over which the rate is checked [s].
    :param km: vomiting incidence constant K_m (ISO 2631-1 Annex D) [% per m/s^1.5].
    """

    weighting: Mapping[str, str] = field(default_factory=dict)
    k: Mapping[str, float] = field(default_factory=dict)
    initial_state: str = 'steady'
    max_jitter: float = 0.1
    gap_s: float = 1.0
    rate_tolerance: float = 0.2
    rate_window_s: float = 10.0
    km: float = KM_MIXED

    def __post_init__(self) -> None:
        weighting = {axis: 'wf' for axis in AXES}
        for axis, name in dict(self.weighting).items():
            weighting[_check_axis(axis)] = _w.check_weighting(name)
        factors = {axis: 1.0 for axis in AXES}
        for axis, value in dict(self.k).items():
            try:
                factor = float(value)
            except (TypeError, ValueError) as error:
                raise SettingsError(f'k[{axis!r}]: expected a number, got {value!r}') from error
            if not math.isfinite(factor) or factor < 0:
                raise SettingsError(f'k[{axis!r}]: expected a finite number >= 0, got {value!r}')
            factors[_check_axis(axis)] = factor
        object.__setattr__(self, 'weighting', MappingProxyType(weighting))
        object.__setattr__(self, 'k', MappingProxyType(factors))
        if self.initial_state not in ('steady', 'zero'):
            raise SettingsError(
                f"initial_state: expected 'steady' or 'zero', got {self.initial_state!r}")
        jitter = self.max_jitter
        if not (isinstance(jitter, (int, float)) and 0.0 < jitter < 0.5):
            raise SettingsError(f'max_jitter: expected a fraction between 0.0 and 0.5, got '
                              f'{jitter!r}')
        check_fields(self, INPUT_PARAMS, SettingsError)
        if not (isinstance(self.km, (int, float)) and math.isfinite(self.km) and self.km >= 0):
            raise SettingsError(f'km: expected a finite number >= 0, got {self.km!r}')

    def __hash__(self) -> int:
        return hash((tuple(self.weighting.items()), tuple(self.k.items()), self.initial_state,
                     self.max_jitter, self.gap_s, self.rate_tolerance, self.rate_window_s,
                     self.km))

    def sos(self, axis: str, fs_hz: float) -> np.ndarray:
        """Return the digital weighting filter of ``axis`` at ``fs_hz`` (sos rows)."""
        return _w.design_sos(self.weighting[_check_axis(axis)], fs_hz, axis in ROTATIONAL_AXES)


@dataclass(frozen=True)
class AxisResult:
    """MSDV of one axis: ``msdv`` [m/s^1.5 or rad/s^1.5], weighted ``rms`` [m/s^2, rad/s^2]."""

    axis: str
    weighting: str
    k: float
    msdv: float
    rms: float


@dataclass(frozen=True)
class MsdvResult:
    """The MSDV of a record (or of a stream so far)."""

    duration_s: float
    fs_hz: float
    axes: Mapping[str, AxisResult]
    msdv_total: float
    vomiting_incidence_pct: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return ``{"duration_s", "axes": {axis: {"msdv", "rms"}}, "msdv_total"}``."""
        return {
            'duration_s': self.duration_s,
            'axes': {a: {'msdv': r.msdv, 'rms': r.rms} for a, r in self.axes.items()},
            'msdv_total': self.msdv_total,
        }


@dataclass(frozen=True)
class MsdvSeries:
    """Cumulative MSDV on the sample grid: ``axes[axis][n]`` is MSDV over samples 0..n."""

    t: np.ndarray
    axes: Mapping[str, np.ndarray]
    total: np.ndarray


def _total(per_axis: Mapping[str, float], config: MsdvConfig) -> float:
    return math.sqrt(sum((config.k[a] * m) ** 2 for a, m in per_axis.items()))


def _vi(per_axis: Mapping[str, float], config: MsdvConfig) -> float | None:
    return config.km * per_axis['z'] if 'z' in per_axis else None


def check_uniform(t: np.ndarray, max_jitter: float = 0.1) -> float:
    """Return the sample rate [Hz] of the time stamps ``t``; raise if they are not uniform.

    :raises InputError: fewer than 2 stamps, non-finite, not strictly increasing, a gap, or an
        interval off the mean by more than ``max_jitter``.
    :raises SampleRateError: the rate is outside 10 Hz to 1 kHz.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise InputError(f'time stamps: expected a 1-D array of at least 2, got shape {t.shape}')
    if not np.all(np.isfinite(t)):
        i = int(np.argmax(~np.isfinite(t)))
        raise InputError(f'time stamps: expected finite values, got t[{i}] = {t[i]}')
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        raise InputError(f'time stamps: expected strictly increasing, got t[{i}] = {t[i]!r} after '
                         f't[{i - 1}] = {t[i - 1]!r}')
    period = (t[-1] - t[0]) / (len(t) - 1)
    dev = np.abs(dt - period) / period
    if np.any(dev > max_jitter):
        i = int(np.argmax(dev))
        kind = 'a gap' if dt[i] > period else 'an interval'
        raise InputError(
            f'time stamps: expected uniform sampling (every interval within {max_jitter:.0%} of '
            f'the mean {period:.6g} s), got {kind} of {dt[i]:.6g} s between t[{i}] = {t[i]:.6g} '
            f'and t[{i + 1}] = {t[i + 1]:.6g}; resample (motion_sickness.io.resample_uniform) '
            f'or split the record at the gap')
    return float(_w.check_fs(1.0 / period))


def _prepare(t: np.ndarray, signals: Mapping[str, Any], config: MsdvConfig
             ) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    if not isinstance(signals, Mapping) or not signals:
        raise InputError('signals: expected a mapping axis -> samples with at least one axis')
    t = np.asarray(t, dtype=float)
    arrays = {}
    for axis in AXES:  # the suite's order, whatever the caller's
        if axis not in signals:
            continue
        x = np.asarray(signals[axis], dtype=float)
        if x.shape != t.shape:
            raise InputError(f'signal {axis!r}: expected {t.shape[0] if t.ndim else 0} samples '
                             f'(as many as time stamps), got shape {x.shape}')
        if not np.all(np.isfinite(x)):
            i = int(np.argmax(~np.isfinite(x)))
            raise InputError(f'signal {axis!r}: expected finite samples, got {x[i]} at index {i} '
                             f'(t = {t[i]:.6g} s)')
        arrays[axis] = x
    unknown = [a for a in signals if a not in AXES]
    if unknown:
        raise SettingsError(f'signals: unknown axis {unknown[0]!r}; expected {", ".join(AXES)}')
    fs = check_uniform(t, config.max_jitter)
    return t, fs, arrays


def _weighted(x: np.ndarray, sos: np.ndarray, config: MsdvConfig) -> np.ndarray:
    """Filter ``x`` (1-D, or 2-D with time along the last axis) from the configured state."""
    zi = signal.sosfilt_zi(sos)
    if x.ndim == 1:
        zi = zi * x[0] if config.initial_state == 'steady' else np.zeros_like(zi)
    else:
        x0 = x[:, 0] if config.initial_state == 'steady' else np.zeros(x.shape[0])
        zi = zi[:, None, :] * x0[None, :, None]
    y, _ = signal.sosfilt(sos, x, axis=-1, zi=zi)
    return y


def _weighted_all(arrays: Mapping[str, np.ndarray], fs: float, config: MsdvConfig
                  ) -> dict[str, np.ndarray]:
    """Weight every axis; axes that share a filter are filtered together (one 2-D call)."""
    groups: dict[tuple[str, bool], list[str]] = {}
    for axis in arrays:
        groups.setdefault((config.weighting[axis], axis in ROTATIONAL_AXES), []).append(axis)
    out: dict[str, np.ndarray] = {}
    for (name, rot), axes in groups.items():
        sos = _w.design_sos(name, fs, rot)
        y = _weighted(np.stack([arrays[a] for a in axes]), sos, config)
        for i, a in enumerate(axes):
            out[a] = y[i]
    return {a: out[a] for a in arrays}


def compute_msdv(t: np.ndarray, signals: Mapping[str, Any], config: MsdvConfig | None = None
                 ) -> MsdvResult:
    """Return MSDV and weighted rms per axis, MSDV_total, duration of a uniform record.

    :param t: time stamps [s], uniform (see :func:`check_uniform`).
    :param signals: axis -> samples: ``x``, ``y``, ``z`` [m/s^2]; ``roll``, ``pitch``, ``yaw``
        angular rates [rad/s].
    :param config: weightings, k factors; default Wf and k = 1 everywhere.
    :raises InputError: bad samples or time stamps (message names the sample).
    :raises SampleRateError: sample rate outside 10 Hz to 1 kHz.
    :raises SettingsError: unknown axis.
    """
    config = config or MsdvConfig()
    t, fs, arrays = _prepare(t, signals, config)
    period = 1.0 / fs
    n = len(t)
    axes: dict[str, AxisResult] = {}
    msdvs: dict[str, float] = {}
    for axis, y in _weighted_all(arrays, fs, config).items():
        ss = float(np.dot(y, y))
        msdvs[axis] = math.sqrt(ss * period)
        axes[axis] = AxisResult(axis, config.weighting[axis], config.k[axis], msdvs[axis],
                                math.sqrt(ss / n))
    return MsdvResult(n * period, fs, MappingProxyType(axes), _total(msdvs, config),
                      _vi(msdvs, config))


def msdv_over_time(t: np.ndarray, signals: Mapping[str, Any], config: MsdvConfig | None = None
                   ) -> MsdvSeries:
    """Return the cumulative MSDV per axis and total at every sample (same rules as above)."""
    config = config or MsdvConfig()
    t, fs, arrays = _prepare(t, signals, config)
    period = 1.0 / fs
    out: dict[str, np.ndarray] = {}
    total_sq = np.zeros(len(t))
    for axis, y in _weighted_all(arrays, fs, config).items():
        cum = np.cumsum(y * y) * period
        out[axis] = np.sqrt(cum)
        total_sq += config.k[axis] ** 2 * cum
    return MsdvSeries(t, MappingProxyType(out), np.sqrt(total_sq))


def vomiting_incidence(msdv_z: float, km: float = KM_MIXED) -> float:
    """Return the ISO 2631-1 Annex D vomiting incidence ``K_m * MSDV_z`` [%]."""
    if not math.isfinite(msdv_z) or msdv_z < 0:
        raise InputError(f'MSDV_z: expected a finite number >= 0, got {msdv_z!r}')
    return km * msdv_z


@dataclass(frozen=True)
class StreamStats:
    """Counters of a :class:`StreamingMsdv` (see the module doc for the policy)."""

    samples: int              # samples filtered (accepted + filled)
    accepted: int             # input samples accepted
    filled: int               # missing samples bridged by interpolation
    rejected_nonfinite: int
    rejected_backwards: int
    rejected_early: int
    restarts: int             # filter restarts (gaps and clock jumps back)
    back_jumps: int           # restarts because time jumped back by more than gap_s
    gap_time_s: float
    input_rate_hz: float      # median input rate over the last rate window (0 before)
    failed: str               # '' or the sample-rate error message

    @property
    def rejected(self) -> int:
        """All rejected samples."""
        return self.rejected_nonfinite + self.rejected_backwards + self.rejected_early


class StreamingMsdv:
    """Sample-by-sample MSDV with the same filters and integral as :func:`compute_msdv`.

    :param fs_hz: the input's nominal sample rate [Hz], 10 Hz to 1 kHz.
    :param axes: the axes pushed, in the order :meth:`push` takes values.
    :param config: weightings, k factors, bad-input policy.
    :raises SettingsError: unknown or repeated axis, bad config.
    :raises SampleRateError: unsupported rate.
    """

    def __init__(self, fs_hz: float, axes: Iterable[str] = ('x', 'y'),
                 config: MsdvConfig | None = None) -> None:
        self.config = config or MsdvConfig()
        self.fs_hz = _w.check_fs(fs_hz)
        self.axes = tuple(_check_axis(a) for a in axes)
        if not self.axes:
            raise SettingsError('axes: expected at least one axis')
        if len(set(self.axes)) != len(self.axes):
            raise SettingsError(f'axes: expected each axis once, got {list(self.axes)}')
        self.period_s = 1.0 / self.fs_hz
        self._coef: list[list[tuple[float, float, float, float, float]]] = []
        self._zi: list[list[tuple[float, float]]] = []
        for axis in self.axes:
            sos = self.config.sos(axis, self.fs_hz)
            self._coef.append([(float(r[0]), float(r[1]), float(r[2]), float(r[4]), float(r[5]))
                               for r in sos])
            zi = signal.sosfilt_zi(sos) if self.config.initial_state == 'steady' \
                else np.zeros((len(sos), 2))
            self._zi.append([(float(a), float(b)) for a, b in zi])
        self._gap_s = float(self.config.gap_s)
        self._fill_max = max(1, int(math.floor(self._gap_s * self.fs_hz + 0.5)))
        self.reset()

    def reset(self) -> None:
        """Forget everything: start of a new run."""
        n = len(self.axes)
        self._state: list[list[float]] = [[] for _ in range(n)]
        self._ss = [0.0] * n
        self._n = 0
        self._last_t: float | None = None
        self._last_x: list[float] | None = None
        self._accepted = 0
        self._filled = 0
        self._rej_nonfinite = 0
        self._rej_back = 0
        self._rej_early = 0
        self._restarts = 0
        self._back_jumps = 0
        self._gap_time = 0.0
        self._last_offered: float | None = None
        self._win_start = 0.0
        self._win_dts: list[float] = []
        self._rate = 0.0
        self._failed = ''

    # --- the per-sample path (lean: Python floats, direct form II transposed) -------------

    def _init_state(self, x: Sequence[float]) -> None:
        steady = self.config.initial_state == 'steady'
        for i, zi in enumerate(self._zi):
            x0 = x[i] if steady else 0.0
            st = self._state[i]
            st.clear()
            for z1, z2 in zi:
                st.append(z1 * x0)
                st.append(z2 * x0)

    def _filter(self, x: Sequence[float]) -> None:
        ss = self._ss
        for i, coef in enumerate(self._coef):
            st = self._state[i]
            v = x[i]
            j = 0
            for b0, b1, b2, a1, a2 in coef:
                s1 = st[j]
                y = b0 * v + s1
                st[j] = b1 * v - a1 * y + st[j + 1]
                st[j + 1] = b2 * v - a2 * y
                v = y
                j += 2
            ss[i] += v * v
        self._n += 1

    def push(self, t: float, values: Sequence[float] | Mapping[str, float]) -> bool:
        """Feed one sample; return True if accepted, False if rejected (and counted).

        :param t: time stamp [s].
        :param values: one value per axis in :attr:`axes` order, or a mapping axis -> value.
        :raises SampleRateError: the input rate does not match ``fs_hz`` (the stream stays
            failed until :meth:`reset`).
        :raises InputError: ``values`` has the wrong length or misses an axis.
        """
        if self._failed:
            raise SampleRateError(self._failed)
        x = self._sample(values)
        t = float(t)
        if not math.isfinite(t):
            self._rej_nonfinite += 1
            return False
        self._observe(t)
        for v in x:
            if not math.isfinite(v):
                self._rej_nonfinite += 1
                return False
        last = self._last_t
        dt = 0.0 if last is None else t - last
        if last is None or dt < -self._gap_s:  # the first sample, or the clock was reset
            if last is not None:  # (bridge restart, replay): restart
                self._restarts += 1
                self._back_jumps += 1
            self._init_state(x)
        elif dt <= 0.0:
            self._rej_back += 1
            return False
        elif dt < 0.5 * self.period_s:
            self._rej_early += 1
            return False
        elif dt > self._gap_s:
            self._restarts += 1
            self._gap_time += dt
            self._init_state(x)
        else:
            self._fill(x, int(dt * self.fs_hz + 0.5))
        self._filter(x)
        self._accept(t, x)
        return True

    def _sample(self, values: Sequence[float] | Mapping[str, float]) -> list[float]:
        """Return ``values`` as floats in :attr:`axes` order (InputError if it does not fit)."""
        if isinstance(values, Mapping):
            try:
                return [float(values[a]) for a in self.axes]
            except KeyError as e:
                raise InputError(f'sample: missing axis {e.args[0]!r}; expected values for '
                                 f'{", ".join(self.axes)}') from e
        x = [float(v) for v in values]
        if len(x) != len(self.axes):
            raise InputError(f'sample: expected {len(self.axes)} values '
                             f'({", ".join(self.axes)}), got {len(x)}')
        return x

    def _fill(self, x: list[float], steps: int) -> None:
        """Filter ``steps - 1`` samples interpolated between the last sample and ``x``."""
        if steps < 2:
            return
        x0 = self._last_x
        for j in range(1, steps):
            f = j / steps
            self._filter([a + (b - a) * f for a, b in zip(x0, x, strict=True)])
        self._filled += steps - 1

    def _accept(self, t: float, x: list[float]) -> None:
        self._last_t = t
        self._last_x = x
        self._accepted += 1

    def _observe(self, t: float) -> None:
        """Track the arrival rate over every offered time stamp (rejected ones too)."""
        last = self._last_offered
        if last is None:
            self._last_offered = self._win_start = t
            return
        if t <= last:
            if t < last - self._gap_s:  # clock reset: measure afresh
                self._last_offered = self._win_start = t
                self._win_dts = []
            return
        dt = t - last
        self._last_offered = t
        if dt <= self._gap_s:
            self._win_dts.append(dt)
        else:
            self._win_start, self._win_dts = t, []  # a gap starts a new window
            return
        if t - self._win_start < self.config.rate_window_s:
            return
        dts = self._win_dts
        self._win_start = t
        self._win_dts = []
        if len(dts) < 5:
            return
        dts.sort()
        median = dts[len(dts) // 2]
        self._rate = 1.0 / median
        if abs(median * self.fs_hz - 1.0) > self.config.rate_tolerance:
            self._failed = (
                f'sample-rate mismatch: the input arrives at {self._rate:.4g} Hz (median interval '
                f'{median * 1e3:.4g} ms over {self.config.rate_window_s:g} s), the MSDV filters '
                f'are designed for {self.fs_hz:g} Hz; set the configured rate to the input rate')
            raise SampleRateError(self._failed)

    # --- results -------------------------------------------------------------------------

    @property
    def duration_s(self) -> float:
        """Exposure time integrated so far [s] (filtered samples x T)."""
        return self._n * self.period_s

    def stats(self) -> StreamStats:
        """Return the bad-input counters."""
        return StreamStats(self._n, self._accepted, self._filled, self._rej_nonfinite,
                           self._rej_back, self._rej_early, self._restarts, self._back_jumps,
                           self._gap_time,
                           self._rate, self._failed)

    def msdv(self) -> dict[str, float]:
        """Return MSDV per axis so far."""
        p = self.period_s
        return {a: math.sqrt(s * p) for a, s in zip(self.axes, self._ss, strict=True)}

    def result(self) -> MsdvResult:
        """Return the MSDV so far as an :class:`MsdvResult` (zeros before the first sample)."""
        msdvs = self.msdv()
        n = self._n
        axes = {}
        for a, s in zip(self.axes, self._ss, strict=True):
            rms = math.sqrt(s / n) if n else 0.0
            axes[a] = AxisResult(a, self.config.weighting[a], self.config.k[a], msdvs[a], rms)
        return MsdvResult(self.duration_s, self.fs_hz, MappingProxyType(axes),
                          _total(msdvs, self.config), _vi(msdvs, self.config))
