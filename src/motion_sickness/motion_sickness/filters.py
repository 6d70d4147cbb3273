"""The paper's zero-phase low-pass and time-domain frequency weighting of signals.

The paper filters every reference, on-road and test-track signal with a zero-phase low-pass
(its Table "Zero-phase low-pass filter settings") that, in its words, "maintains the frequencies
relevant to MS and removes the noise":

==========================  =======
sampling rate               10 Hz
passband edge frequency     0.05 Hz
stopband edge frequency     2 Hz
passband ripple             0.01 dB
stopband attenuation        160 dB
==========================  =======

The table does not name the design.  Two designs meet it; :data:`LOWPASS_DESIGNS` names them and
:func:`paper_lowpass` applies either (``design=``):

``'equiripple'`` (:data:`DEFAULT_LOWPASS`)
    A linear-phase equiripple FIR (Parks-McClellan, :func:`scipy.signal.remez`), the default
    design of MATLAB's ``designfilt('lowpassfir', ...)``: the smallest order that meets the
    table on a dense frequency grid, starting from the Herrmann estimate of ``firpmord``
    (36 taps at 10 Hz).  Applied forward and backward, its response is -0.16 dB at 0.16 Hz
    (where Wf peaks), -2 dB at 0.4 Hz and -7.7 dB at 0.63 Hz: it keeps the motion-sickness band
    (Wf: 0.08-0.63 Hz), as the paper says its filter does, and about 99 % of the MSDV of real
    drives.
``'butterworth'``
    A Butterworth of minimum order (:func:`scipy.signal.buttord`, order 6) with the stopband
    matched exactly (MATLAB ``designfilt('lowpassiir', ...)``'s default), corner 0.107 Hz
    (``match='passband'``: 0.083 Hz).  Applied zero-phase it is -9 dB at 0.16 Hz and removes
    roughly half of the MSDV of a drive (44 % of MSDV_x and 60 % of MSDV_y of real urban
    drives), which contradicts the paper's own description and its on-road MSDV_y of
    20.70 m/s^1.5 over 25 min (a weighted rms of 0.53 m/s^2, what unfiltered urban driving
    gives).  Kept as an option for comparison.

Both are applied with :func:`scipy.signal.sosfiltfilt` / :func:`scipy.signal.filtfilt` (odd
extension at both ends).  The table holds for one pass; the zero-phase result has twice the
ripple and attenuation in dB.  A signal at another rate gets the same specification designed at
its own rate.  :func:`lowpass_response` gives the zero-phase response of a design and
:func:`kept_share` how much of a raw MSDV a filtered signal keeps.
"""

from __future__ import annotations

from functools import lru_cache
import math

import numpy as np
from scipy import signal

from motion_sickness.errors import InputError, SampleRateError, SettingsError
import motion_sickness.weighting as _w

#: The paper's filter table.
PAPER_LOWPASS = {
    'fs_hz': 10.0,
    'passband_hz': 0.05,
    'stopband_hz': 2.0,
    'passband_ripple_db': 0.01,
    'stopband_attenuation_db': 160.0,
}

#: The designs that meet the paper's table (see the module docstring).
LOWPASS_DESIGNS = ('equiripple', 'butterworth')
#: The design used wherever none is named: the one that keeps the motion-sickness band.
DEFAULT_LOWPASS = 'equiripple'
#: Highest sample rate a low-pass is designed for [Hz] (the FIR grows with the rate).
MAX_LOWPASS_FS_HZ = 200.0


@lru_cache(maxsize=32)
def _lowpass_sos(fs: float, fp: float, fst: float, rp: float, rs: float, match: str
                 ) -> tuple[tuple[float, ...], ...]:
    order, wn = signal.buttord(fp, fst, rp, rs, fs=fs)
    if match == 'stopband':
        # Butterworth |H|^2 = 1 / (1 + (W/Wc)^2N) on the pre-warped axis; -rs dB at fst
        ws = math.tan(math.pi * fst / fs)
        wc = ws / (10 ** (rs / 10) - 1) ** (1 / (2 * order))
        wn = math.atan(wc) * fs / math.pi
    sos = signal.butter(order, wn, btype='low', fs=fs, output='sos')
    return tuple(tuple(float(v) for v in row) for row in sos)


def _firpmord_order(fp: float, fst: float, dp: float, ds: float, fs: float) -> int:
    """Return MATLAB ``firpmord``'s (Herrmann's) order estimate of an equiripple low-pass."""
    width = (fst - fp) / fs
    l1, l2 = math.log10(dp), math.log10(ds)
    d = ((5.309e-3 * l1 * l1 + 7.114e-2 * l1 - 4.761e-1) * l2
         + (-2.66e-3 * l1 * l1 - 5.941e-1 * l1 - 4.278e-1))
    fk = 11.01217 + 0.51244 * (l1 - l2)
    return max(2, int(math.ceil(d / width - fk * width + 1)) - 1)


def _fir_meets(h: np.ndarray, fs: float, fp: float, fst: float, rp: float, rs: float) -> bool:
    w, resp = signal.freqz(h, worN=np.linspace(0.0, fs / 2, 20001), fs=fs)
    mag = np.abs(resp)
    passband = mag[w <= fp]
    ripple = 20 * math.log10(passband.max() / passband.min())
    attenuation = -20 * math.log10(max(mag[w >= fst].max(), 1e-300))
    return ripple <= rp and attenuation >= rs


@lru_cache(maxsize=32)
def _lowpass_fir(fs: float, fp: float, fst: float, rp: float, rs: float) -> tuple[float, ...]:
    dp = (10 ** (rp / 20) - 1) / (10 ** (rp / 20) + 1)
    ds = 10 ** (-rs / 20)
    first = _firpmord_order(fp, fst, dp, ds, fs)
    for order in range(max(2, first - 2), first + 60):
        try:
            h = signal.remez(order + 1, [0.0, fp, fst, fs / 2], [1.0, 0.0],
                             weight=[1.0, dp / ds], fs=fs, maxiter=100)
        except ValueError:  # remez did not converge at this order; try the next
            continue
        if _fir_meets(h, fs, fp, fst, rp, rs):
            return tuple(float(v) for v in h)
    raise SettingsError(f'paper_lowpass: no equiripple FIR up to order {first + 59} meets '
                      f'{fp:g}/{fst:g} Hz, {rp:g} dB / {rs:g} dB at {fs:g} Hz')


def _check_spec(fs: float, passband_hz: float, stopband_hz: float, ripple_db: float,
                attenuation_db: float) -> float:
    fs = float(fs)
    if not math.isfinite(fs) or fs <= 0:
        raise SampleRateError(f'paper_lowpass: fs must be a positive number of Hz, got {fs!r}')
    if fs > MAX_LOWPASS_FS_HZ:
        raise SampleRateError(f'paper_lowpass: fs must be at most {MAX_LOWPASS_FS_HZ:g} Hz '
                              f'(resample first), got {fs:g} Hz')
    if not 0 < passband_hz < stopband_hz:
        raise SettingsError(f'paper_lowpass: expected 0 < passband edge < stopband edge, got '
                          f'{passband_hz!r} Hz and {stopband_hz!r} Hz')
    if stopband_hz >= fs / 2:
        raise SampleRateError(f'paper_lowpass: the stopband edge {stopband_hz:g} Hz must be below '
                              f'the Nyquist frequency {fs / 2:g} Hz (fs = {fs:g} Hz)')
    if ripple_db <= 0 or attenuation_db <= ripple_db:
        raise SettingsError(f'paper_lowpass: expected 0 < ripple < attenuation, got '
                          f'{ripple_db!r} dB and {attenuation_db!r} dB')
    return fs


def _check_design(design: str) -> str:
    if design not in LOWPASS_DESIGNS:
        raise SettingsError(f'paper_lowpass: design must be one of {", ".join(LOWPASS_DESIGNS)}, '
                          f'got {design!r}')
    return design


def paper_lowpass_sos(fs: float = 10.0, passband_hz: float = 0.05, stopband_hz: float = 2.0,
                      ripple_db: float = 0.01, attenuation_db: float = 160.0,
                      match: str = 'stopband') -> np.ndarray:
    """Return the Butterworth reading of the paper's low-pass as second-order sections.

    One pass, see the module docstring.

    :param fs: sample rate [Hz]; the stopband edge must be below Nyquist.
    :param passband_hz: passband edge [Hz].
    :param stopband_hz: stopband edge [Hz].
    :param ripple_db: passband ripple [dB].
    :param attenuation_db: stopband attenuation [dB].
    :param match: ``'stopband'`` (MATLAB designfilt default) or ``'passband'`` (scipy).
    :raises SettingsError: inconsistent edges or unknown ``match``.
    :raises SampleRateError: the stopband edge is not below Nyquist.
    """
    fs = _check_spec(fs, passband_hz, stopband_hz, ripple_db, attenuation_db)
    if match not in ('stopband', 'passband'):
        raise SettingsError(
            f"paper_lowpass: match must be 'stopband' or 'passband', got {match!r}")
    return np.array(_lowpass_sos(fs, float(passband_hz), float(stopband_hz), float(ripple_db),
                                 float(attenuation_db), match))


def paper_lowpass_fir(fs: float = 10.0, passband_hz: float = 0.05, stopband_hz: float = 2.0,
                      ripple_db: float = 0.01, attenuation_db: float = 160.0) -> np.ndarray:
    """Return the equiripple FIR reading of the paper's low-pass (taps, one pass).

    Same parameters and errors as :func:`paper_lowpass_sos`.
    """
    fs = _check_spec(fs, passband_hz, stopband_hz, ripple_db, attenuation_db)
    return np.array(_lowpass_fir(fs, float(passband_hz), float(stopband_hz), float(ripple_db),
                                 float(attenuation_db)))


def lowpass_response(freqs_hz: np.ndarray, fs: float = 10.0, design: str = DEFAULT_LOWPASS,
                     match: str = 'stopband') -> np.ndarray:
    """Return the zero-phase (forward-backward) magnitude response of a design at ``freqs_hz``.

    :returns: ``|H(f)|^2`` of the one-pass filter, i.e. the gain applied by :func:`paper_lowpass`.
    """
    f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    if _check_design(design) == 'equiripple':
        _, h = signal.freqz(paper_lowpass_fir(fs), worN=f, fs=fs)
    else:
        _, h = signal.sosfreqz(paper_lowpass_sos(fs, match=match), worN=f, fs=fs)
    return np.abs(h) ** 2


def paper_lowpass(x: np.ndarray, fs: float = 10.0, axis: int = -1, match: str = 'stopband',
                  design: str = DEFAULT_LOWPASS) -> np.ndarray:
    """Apply the paper's zero-phase low-pass to ``x`` along ``axis``.

    :param x: samples, uniformly spaced at ``fs``; finite.
    :param fs: sample rate [Hz] (the paper: 10 Hz).
    :param axis: axis of ``x`` along which time runs.
    :param match: Butterworth only, see :func:`paper_lowpass_sos`.
    :param design: one of :data:`LOWPASS_DESIGNS` (default :data:`DEFAULT_LOWPASS`).
    :returns: filtered array of the same shape (float).
    :raises InputError: non-finite samples or fewer samples than the filter needs.
    """
    _check_design(design)
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        raise InputError('paper_lowpass: expected an array of samples, got a scalar')
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f'paper_lowpass: expected finite samples, got {arr[tuple(bad)]} at '
                         f'index {tuple(int(i) for i in bad)}')
    n = arr.shape[axis]
    if design == 'equiripple':
        taps = paper_lowpass_fir(fs)
        padlen = 3 * len(taps)
        if n <= padlen:
            raise InputError(f'paper_lowpass: expected more than {padlen} samples along axis '
                             f'{axis}, got {n}')
        return signal.filtfilt(taps, [1.0], arr, axis=axis, padlen=padlen)
    sos = paper_lowpass_sos(fs, match=match)
    padlen = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    if n <= padlen:
        raise InputError(f'paper_lowpass: expected more than {padlen} samples along axis {axis}, '
                         f'got {n}')
    return signal.sosfiltfilt(sos, arr, axis=axis)


#: Default corner of :func:`remove_drift` [Hz]: a quarter of Wf's 0.08 Hz high-pass corner.
DRIFT_CORNER_HZ = 0.02


def remove_drift(x: np.ndarray, fs: float, corner_hz: float = DRIFT_CORNER_HZ,
                 axis: int = -1) -> np.ndarray:
    """Remove slow offsets (sensor tilt, road grade) below the motion-sickness band.

    A zero-phase second-order Butterworth high-pass at ``corner_hz`` (forward and backward, so
    ``|H|^2 = (f/fc)^4 / (1 + (f/fc)^4)``): -0.02 dB at Wf's 0.08 Hz corner for the default
    0.02 Hz, so the MSDV is kept, while a constant or minutes-long offset (a phone's gravity
    component, a hill) is removed.  No car on a track can follow such an offset for long: a
    constant ax of -0.3 m/s^2 asks it to lose 0.3 m/s every second.

    :param x: finite samples at ``fs``.
    :param fs: sample rate [Hz].
    :param corner_hz: -3 dB (one pass) corner [Hz]; ``0`` returns ``x`` unchanged.
    :raises SettingsError: a negative corner or one at or above Nyquist.
    :raises InputError: non-finite samples or too few of them.
    """
    arr = np.asarray(x, dtype=float)
    if corner_hz == 0:
        return arr.copy()
    if not (math.isfinite(corner_hz) and 0 < corner_hz < fs / 2):
        raise SettingsError(
            f'remove_drift: corner must be in (0, {fs / 2:g}) Hz, got {corner_hz!r}')
    if not np.all(np.isfinite(arr)):
        raise InputError('remove_drift: expected finite samples')
    sos = signal.butter(2, corner_hz, btype='high', fs=fs, output='sos')
    if arr.shape[axis] <= 15:
        raise InputError(f'remove_drift: expected more than 15 samples, got {arr.shape[axis]}')
    return signal.sosfiltfilt(sos, arr, axis=axis)


def kept_share(raw_msdv: float, filtered_msdv: float) -> float | None:
    """Return ``filtered / raw``: the share of a raw MSDV a filtered signal keeps (None if 0)."""
    if not raw_msdv or not math.isfinite(raw_msdv) or not math.isfinite(filtered_msdv):
        return None
    return float(filtered_msdv / raw_msdv)


def weighting_state(sos: np.ndarray, x0: float = 1.0) -> np.ndarray:
    """Return the filter state of ``sos`` in steady state for a constant input ``x0``.

    Shape ``(n_sections, 2)``, direct form II transposed (scipy's ``zi``).
    """
    return signal.sosfilt_zi(sos) * float(x0)


def weight(x: np.ndarray, fs: float, weighting: str = 'wf', rotational: bool = False,
           initial: str = 'steady') -> np.ndarray:
    """Return ``x`` frequency-weighted in the time domain (causal, the MSDV filter).

    :param x: 1-D samples at ``fs`` (acceleration, or angular rate if ``rotational``).
    :param fs: sample rate [Hz], 10 Hz to 1 kHz.
    :param weighting: ``wf``, ``wd``, ``wk``, ``wc``, ``we`` or ``none``.
    :param rotational: ``x`` is an angular rate; the result is weighted angular acceleration.
    :param initial: ``'steady'``: the filter starts as if ``x`` had been constant at ``x[0]``
        (no start-up transient from an offset such as gravity or a sensor bias); ``'zero'``:
        zero state (MATLAB ``filter`` default).
    :raises InputError: non-finite samples.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise InputError(f'weight: expected a 1-D array, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        i = int(np.argmax(~np.isfinite(arr)))
        raise InputError(f'weight: expected finite samples, got {arr[i]} at index {i}')
    sos = _w.design_sos(weighting, fs, rotational)
    if len(arr) == 0:
        return arr.copy()
    if initial == 'steady':
        zi = weighting_state(sos, arr[0])
    elif initial == 'zero':
        zi = np.zeros((len(sos), 2))
    else:
        raise SettingsError(f"initial: expected 'steady' or 'zero', got {initial!r}")
    y, _ = signal.sosfilt(sos, arr, zi=zi)
    return y
