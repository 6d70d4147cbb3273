"""The paper's zero-phase low-pass and time-domain frequency weighting of signals.

The paper filters every reference, on-road and test-track signal with a zero-phase low-pass
(its Table "Zero-phase low-pass filter settings"):

==========================  =======
sampling rate               10 Hz
passband edge frequency     0.05 Hz
stopband edge frequency     2 Hz
passband ripple             0.01 dB
stopband attenuation        160 dB
==========================  =======

These are the arguments of MATLAB's ``designfilt('lowpassiir', ...)``, whose default design
method is Butterworth of minimum order with the stopband matched exactly, applied with
``filtfilt``.  :func:`paper_lowpass` does the same: order from :func:`scipy.signal.buttord`
(6 for the table), corner chosen so the attenuation at the stopband edge is exactly 160 dB
(0.107 Hz at 10 Hz; ``match='passband'`` puts exactly 0.01 dB at 0.05 Hz instead, corner
0.083 Hz, scipy's choice), second-order sections, applied forward and backward
(:func:`scipy.signal.sosfiltfilt`, odd extension at both ends).  The specification holds for one
pass; the zero-phase result has twice the ripple and attenuation in dB.
"""

from __future__ import annotations

from functools import lru_cache
import math

import numpy as np
from scipy import signal

from motion_sickness import weighting as _w
from motion_sickness.errors import ConfigError, InputError, SampleRateError

#: The paper's filter table.
PAPER_LOWPASS = {
    'fs_hz': 10.0,
    'passband_hz': 0.05,
    'stopband_hz': 2.0,
    'passband_ripple_db': 0.01,
    'stopband_attenuation_db': 160.0,
}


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


def paper_lowpass_sos(fs: float = 10.0, passband_hz: float = 0.05, stopband_hz: float = 2.0,
                      ripple_db: float = 0.01, attenuation_db: float = 160.0,
                      match: str = 'stopband') -> np.ndarray:
    """Return the paper's low-pass as second-order sections (one pass, see module doc).

    :param fs: sample rate [Hz]; the stopband edge must be below Nyquist.
    :param passband_hz: passband edge [Hz].
    :param stopband_hz: stopband edge [Hz].
    :param ripple_db: passband ripple [dB].
    :param attenuation_db: stopband attenuation [dB].
    :param match: ``'stopband'`` (MATLAB designfilt default) or ``'passband'`` (scipy).
    :raises ConfigError: inconsistent edges or unknown ``match``.
    :raises SampleRateError: the stopband edge is not below Nyquist.
    """
    fs = float(fs)
    if not math.isfinite(fs) or fs <= 0:
        raise SampleRateError(f'paper_lowpass: fs must be a positive number of Hz, got {fs!r}')
    if not 0 < passband_hz < stopband_hz:
        raise ConfigError(f'paper_lowpass: expected 0 < passband edge < stopband edge, got '
                          f'{passband_hz!r} Hz and {stopband_hz!r} Hz')
    if stopband_hz >= fs / 2:
        raise SampleRateError(f'paper_lowpass: the stopband edge {stopband_hz:g} Hz must be below '
                              f'the Nyquist frequency {fs / 2:g} Hz (fs = {fs:g} Hz)')
    if ripple_db <= 0 or attenuation_db <= ripple_db:
        raise ConfigError(f'paper_lowpass: expected 0 < ripple < attenuation, got '
                          f'{ripple_db!r} dB and {attenuation_db!r} dB')
    if match not in ('stopband', 'passband'):
        raise ConfigError(f"paper_lowpass: match must be 'stopband' or 'passband', got {match!r}")
    return np.array(_lowpass_sos(fs, float(passband_hz), float(stopband_hz), float(ripple_db),
                                 float(attenuation_db), match))


def paper_lowpass(x: np.ndarray, fs: float = 10.0, axis: int = -1, match: str = 'stopband'
                  ) -> np.ndarray:
    """Apply the paper's zero-phase low-pass to ``x`` along ``axis``.

    :param x: samples, uniformly spaced at ``fs``; finite.
    :param fs: sample rate [Hz] (the paper: 10 Hz).
    :param axis: axis of ``x`` along which time runs.
    :param match: see :func:`paper_lowpass_sos`.
    :returns: filtered array of the same shape (float).
    :raises InputError: non-finite samples or fewer samples than the filter needs.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        raise InputError('paper_lowpass: expected an array of samples, got a scalar')
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f'paper_lowpass: expected finite samples, got {arr[tuple(bad)]} at '
                         f'index {tuple(int(i) for i in bad)}')
    sos = paper_lowpass_sos(fs, match=match)
    n = arr.shape[axis]
    padlen = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    if n <= padlen:
        raise InputError(f'paper_lowpass: expected more than {padlen} samples along axis {axis}, '
                         f'got {n}')
    return signal.sosfiltfilt(sos, arr, axis=axis)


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
        raise ConfigError(f"initial: expected 'steady' or 'zero', got {initial!r}")
    y, _ = signal.sosfilt(sos, arr, zi=zi)
    return y
