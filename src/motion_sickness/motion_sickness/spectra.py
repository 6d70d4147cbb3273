"""Single-sided amplitude spectra, raw and motion-sickness weighted, as the paper plots them.

``A(f_k) = |X_k| / N`` at DC (and at Nyquist for even ``N``), ``2 |X_k| / N`` elsewhere, with
``X = FFT(x)``, ``f_k = k fs / N``, ``k = 0 .. floor(N/2)`` (MATLAB's ``P1`` recipe): a sine of
amplitude ``A0`` on a bin gives ``A0`` at its frequency.  No window, no detrending (as in the
paper).
"""

from __future__ import annotations

import numpy as np

from motion_sickness.errors import InputError
from motion_sickness.filters import weight


def _check(x: np.ndarray, fs: float) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or len(arr) < 2:
        raise InputError(f'spectrum: expected a 1-D array of at least 2 samples, got shape '
                         f'{arr.shape}')
    if not np.all(np.isfinite(arr)):
        i = int(np.argmax(~np.isfinite(arr)))
        raise InputError(f'spectrum: expected finite samples, got {arr[i]} at index {i}')
    if not (np.isfinite(fs) and fs > 0):
        raise InputError(f'spectrum: expected a positive sample rate, got {fs!r} Hz')
    return arr


def amplitude_spectrum(x: np.ndarray, fs: float, differentiate: bool = False
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(f, A)``: frequencies [Hz] and the single-sided amplitude spectrum of ``x``.

    :param x: uniformly sampled signal.
    :param fs: sample rate [Hz].
    :param differentiate: ``x`` is an angular rate; return the spectrum of its derivative
        (angular acceleration), ``2 pi f A``.
    :raises InputError: fewer than 2 samples, non-finite samples, bad ``fs``.
    """
    arr = _check(x, fs)
    n = len(arr)
    spec = np.abs(np.fft.rfft(arr)) / n
    if n % 2 == 0:
        spec[1:-1] *= 2
    else:
        spec[1:] *= 2
    f = np.fft.rfftfreq(n, d=1.0 / fs)
    if differentiate:
        spec = spec * 2 * np.pi * f
    return f, spec


def weighted_amplitude_spectrum(x: np.ndarray, fs: float, weighting: str = 'wf',
                                rotational: bool = False, initial: str = 'steady'
                                ) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(f, A)`` of ``x`` weighted in the time domain with the MSDV filter.

    The same digital filter as :func:`motion_sickness.msdv.compute_msdv`, so the spectrum and the
    MSDV agree (Parseval).  ``rotational``: ``x`` is an angular rate, the spectrum is that of the
    weighted angular acceleration.
    """
    arr = _check(x, fs)
    return amplitude_spectrum(weight(arr, fs, weighting, rotational, initial), fs)
