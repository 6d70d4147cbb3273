"""ISO 2631-1:1997 frequency weightings, analog definition and digital realisation.

Analog definition (ISO 2631-1:1997 Annex A, the constants of ISO 8041-1 Table 3), with
``w_i = 2 pi f_i`` and ``s`` the Laplace variable:

* band-limiting high-pass ``H_h = s^2 / (s^2 + w1 s / Q1 + w1^2)``, ``Q1 = 1/sqrt(2)``
* band-limiting low-pass ``H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2)``, ``Q2 = 1/sqrt(2)``
* a-v transition ``H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)`` (``f3 = inf``: the
  numerator is 1)
* upward step ``H_s = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)`` (unit gain at high
  frequency; gain ``(f5/f6)^2`` at DC); ``f5 = f6 = inf``: no step.

``W = H_h H_l H_t H_s``.  The weightings in :data:`WEIGHTINGS`:

======  =====  =====  =====  =====  =====  =====  =====  =====  ==============================
name    f1     f2     f3     f4     Q4     f5     Q5     f6     Q6, use
======  =====  =====  =====  =====  =====  =====  =====  =====  ==============================
wf      0.08   0.63   inf    0.25   0.86   0.0625 0.80   0.1    0.80, motion sickness (z)
wd      0.4    100    2      2      0.63   inf    -      inf    -, comfort/health x, y
wk      0.4    100    12.5   12.5   0.63   2.37   0.91   3.35   0.91, comfort/health z
wc      0.4    100    8      8      0.63   inf    -      inf    -, seat-back x
we      0.4    100    1      1      0.63   inf    -      inf    -, rotational comfort
======  =====  =====  =====  =====  =====  =====  =====  =====  ==============================

``none`` is no weighting (identity).

Rotational inputs are angular *rates*; the suite weights the angular *acceleration*, so for a
rotational axis the weighting is ``s W(s)`` (differentiation folded into the filter, exact in the
analog domain, no separate numerical derivative).

Digital realisation (:func:`design_sos`), for any sample rate from 10 Hz to 1 kHz, section by
section (each analog second-order section becomes one digital biquad):

* poles: matched z-transform, ``z = exp(p T)`` -- the section's own dynamics, exactly;
* zeros of a section whose frequencies are all below ``fs/100`` (the high-pass at f1, the upward
  step): matched too (``s = 0`` maps to ``z = 1`` exactly, so DC is still rejected), with the gain
  fitted in log magnitude;
* zeros of the other sections (low-pass, a-v transition, the derivative): a magnitude fit.  With
  the poles fixed, ``|N(e^jwT)|^2`` is a cosine polynomial, linear in its coefficients; it is
  fitted by least squares to ``|W_analog|^2 |D|^2`` (relative error, exact at DC, zeros of the
  analog section at ``s = 0`` kept as zeros at ``z = 1``) on ``0 .. 0.3 fs`` and spectrally
  factored into a minimum-phase numerator.  The fit is tried with the section's own two zeros
  and with two more (an extra FIR biquad, poles at ``z = 0``); the one with the smaller error
  is kept.

Why not the bilinear transform: its frequency warping is a *multiplicative* error in the steep
roll-off above f2, and pre-warping a section only moves the exact point.  Measured worst |Wf|
error over the one-third-octave bands 0.02-2 Hz (``benchmarks/bench_msdv.py`` prints the table):

=======  ============  ===========  ===========================
fs [Hz]  this design   rotational   bilinear, pre-warped/section
=======  ============  ===========  ===========================
10       1.3e-4        1.8e-4       0.42
50       1.0e-5        1.8e-5       0.020
100      3.0e-6        4.9e-6       0.0049
1000     3e-8          5e-8         4.9e-5
=======  ============  ===========  ===========================

The price is phase: the digital filter has the analog magnitude with minimum phase, and its
output runs a constant ~1.5 samples *ahead* of the analog-weighted signal (30 ms at 50 Hz,
0.15 s at 10 Hz) -- a pure time shift.  MSDV, rms and amplitude spectra depend on the magnitude
only.  Wd, Wk, Wc, We: worst error 3e-4 over 0.5 Hz to min(80 Hz, 0.3 fs) for every rate
(see ``test/test_weighting.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math

import numpy as np

from motion_sickness.errors import SampleRateError, SettingsError

#: Supported sample rates [Hz] of the digital weightings.
FS_MIN_HZ = 10.0
FS_MAX_HZ = 1000.0

_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_FIT_UPPER = 0.3       # magnitude fit on 0 .. 0.3 fs
_MATCHED_BELOW = 0.01  # sections with as many zeros as poles, all below fs/100, are matched
_N_LOG = 300           # log-spaced fit points (resolve slow sections), besides 1500 linear ones
_EXTRA_ZEROS = 2       # extra fitted zeros tried for every fitted section


@dataclass(frozen=True)
class WeightingSpec:
    """The ISO 2631-1 / ISO 8041-1 Table 3 constants of one weighting (None = infinity).

    :param name: short name, e.g. ``'wf'``.
    :param f1_hz: band-limiting high-pass corner.
    :param f2_hz: band-limiting low-pass corner.
    :param f3_hz: a-v transition zero (None: no zero).
    :param f4_hz: a-v transition pole pair (None: no transition).
    :param q4: quality factor of the transition.
    :param f5_hz: upward-step zero pair (None: no step).
    :param q5: quality factor of the step zeros.
    :param f6_hz: upward-step pole pair.
    :param q6: quality factor of the step poles.
    :param description: where the standard uses it.
    """

    name: str
    f1_hz: float
    f2_hz: float
    f3_hz: float | None
    f4_hz: float | None
    q4: float | None
    f5_hz: float | None
    q5: float | None
    f6_hz: float | None
    q6: float | None
    description: str = ''


#: The weightings the suite knows, by lower-case name.
WEIGHTINGS: dict[str, WeightingSpec] = {
    'wf': WeightingSpec('wf', 0.08, 0.63, None, 0.25, 0.86, 0.0625, 0.80, 0.1, 0.80,
                        'motion sickness, vertical (ISO 2631-1 clause 9)'),
    'wd': WeightingSpec('wd', 0.4, 100.0, 2.0, 2.0, 0.63, None, None, None, None,
                        'comfort and health, horizontal x and y'),
    'wk': WeightingSpec('wk', 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91,
                        'comfort and health, vertical z'),
    'wc': WeightingSpec('wc', 0.4, 100.0, 8.0, 8.0, 0.63, None, None, None, None,
                        'comfort, seat-back x'),
    'we': WeightingSpec('we', 0.4, 100.0, 1.0, 1.0, 0.63, None, None, None, None,
                        'comfort, rotational (roll, pitch, yaw)'),
}

#: Every accepted weighting name (``none`` = unweighted).
WEIGHTING_NAMES = (*WEIGHTINGS, 'none')


def check_weighting(name: str) -> str:
    """Return the normalised (lower-case) weighting name.

    :raises SettingsError: unknown name.
    """
    key = str(name).strip().lower()
    if key not in WEIGHTING_NAMES:
        raise SettingsError(
            f'weighting: expected one of {", ".join(WEIGHTING_NAMES)}, got {name!r}')
    return key


def check_fs(fs_hz: float) -> float:
    """Return ``fs_hz`` as float if it is a supported sample rate.

    :raises SampleRateError: not finite or outside 10 Hz .. 1 kHz.
    """
    fs = float(fs_hz)
    if not math.isfinite(fs) or fs < FS_MIN_HZ * (1 - 1e-9) or fs > FS_MAX_HZ * (1 + 1e-9):
        raise SampleRateError(
            f'sample rate: expected {FS_MIN_HZ:g} Hz to {FS_MAX_HZ:g} Hz (the range the digital '
            f'weightings are designed for), got {float(fs_hz):g} Hz')
    return fs


# --- analog definition --------------------------------------------------------------------

def analog_sections(name: str, rotational: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """Return the weighting as analog second-order sections ``[(num, den), ...]``.

    Polynomials in ``s``, highest power first, each of length 3 (``den`` monic).  For
    ``rotational=True`` one factor ``s`` (rate to acceleration) is folded into the low-pass
    section (for ``none``: a section ``s / 1``).

    :raises SettingsError: unknown weighting.
    """
    key = check_weighting(name)
    secs: list[tuple[np.ndarray, np.ndarray]] = []
    if key == 'none':
        if rotational:
            secs.append((np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])))
        else:
            secs.append((np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0])))
        return secs
    spec = WEIGHTINGS[key]
    w1 = 2 * math.pi * spec.f1_hz
    secs.append((np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / _INV_SQRT2, w1 * w1])))
    w2 = 2 * math.pi * spec.f2_hz
    lp_num = np.array([0.0, w2 * w2, 0.0]) if rotational else np.array([0.0, 0.0, w2 * w2])
    secs.append((lp_num, np.array([1.0, w2 / _INV_SQRT2, w2 * w2])))
    if spec.f4_hz is not None:
        w4 = 2 * math.pi * spec.f4_hz
        if spec.f3_hz is None:
            num = np.array([0.0, 0.0, w4 * w4])
        else:
            w3 = 2 * math.pi * spec.f3_hz
            num = np.array([0.0, w4 * w4 / w3, w4 * w4])
        secs.append((num, np.array([1.0, w4 / spec.q4, w4 * w4])))
    if spec.f5_hz is not None:
        w5 = 2 * math.pi * spec.f5_hz
        w6 = 2 * math.pi * spec.f6_hz
        secs.append((np.array([1.0, w5 / spec.q5, w5 * w5]),
                     np.array([1.0, w6 / spec.q6, w6 * w6])))
    return secs


def analog_response(name: str, f_hz: np.ndarray | float, rotational: bool = False) -> np.ndarray:
    """Return the complex analog frequency response ``W(j 2 pi f)`` at ``f_hz``."""
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    h = np.ones_like(s)
    for num, den in analog_sections(name, rotational):
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return h


# --- digital realisation ------------------------------------------------------------------

def _zeros_at_origin(num: np.ndarray) -> tuple[np.ndarray, int]:
    """Strip leading zeros and zeros at s = 0 of ``num``; return (reduced poly, count)."""
    poly = np.trim_zeros(np.asarray(num, dtype=float), 'f')
    m = 0
    while len(poly) > 1 and poly[-1] == 0.0:
        poly = poly[:-1]
        m += 1
    return poly, m


def _section_resp(num: np.ndarray, den: np.ndarray, f_hz: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * f_hz
    return np.polyval(num, s) / np.polyval(den, s)


def _digital_resp(b: np.ndarray, a: np.ndarray, f_hz: np.ndarray, fs: float) -> np.ndarray:
    zi = np.exp(-2j * np.pi * f_hz / fs)
    return np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi)


def _matched_den(den: np.ndarray, fs: float) -> np.ndarray:
    den = np.trim_zeros(np.asarray(den, dtype=float), 'f')
    a = np.array([1.0, 0.0, 0.0])
    if len(den) > 1:
        poly = np.real(np.poly(np.exp(np.roots(den) / fs)))
        a[:len(poly)] = poly
    return a


def _fit_gain(b: np.ndarray, a: np.ndarray, num: np.ndarray, den: np.ndarray, fs: float,
              f_lo: float) -> float:
    f = np.geomspace(max(f_lo, 1e-4), _FIT_UPPER * fs, 400)
    ratio = np.abs(_section_resp(num, den, f)) / np.abs(_digital_resp(b, a, f, fs))
    return float(np.exp(np.mean(np.log(ratio))))


def _matched_section(num: np.ndarray, den: np.ndarray, fs: float) -> tuple[np.ndarray, ...]:
    a = _matched_den(den, fs)
    poly, m = _zeros_at_origin(num)
    b = np.array([1.0])
    for _ in range(m):
        b = np.convolve(b, [1.0, -1.0])
    if len(poly) > 1:
        b = np.convolve(b, np.real(np.poly(np.exp(np.roots(poly) / fs))))
    b = np.pad(b, (0, 3 - len(b)))
    f_char = np.abs(np.concatenate([np.roots(den), np.roots(poly)])) / (2 * np.pi)
    f_lo = float(np.min(f_char[f_char > 0])) / 10 if np.any(f_char > 0) else 1e-3
    b = b * _fit_gain(b, a, num, den, fs, f_lo)
    sign = np.sign(np.real(_section_resp(num, den, np.array([f_lo]))[0])
                   / np.real(_digital_resp(b, a, np.array([f_lo]), fs)[0]))
    return b * sign, a


def _fit_section(num: np.ndarray, den: np.ndarray, fs: float, extra: int = 0
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Matched poles, least-squares magnitude-fitted minimum-phase zeros (see module doc).

    ``extra`` more zeros (and as many poles at z = 0) are allowed; they come back as FIR
    sections after the main biquad.
    """
    a = _matched_den(den, fs)
    poly, m = _zeros_at_origin(num)
    deg = 2 + extra - m
    f, w, target, dc = _fit_target(num, den, fs, a, poly, m)
    r = _fit_magnitude(w, target, deg, dc, fs)
    r_dc = float(r[0] + 2 * np.sum(r[1:]))
    inside = _min_phase_roots(r, deg, fs)
    core = np.real(np.poly(inside)) if deg else np.array([1.0])
    core = core * math.sqrt(r_dc) / abs(np.sum(core))
    b = core
    for _ in range(m):
        b = np.convolve(b, [1.0, -1.0])
    # sign: match the analog response at a low in-band frequency
    f_ref = np.array([min(f[0] * 10, 0.05 * fs)])
    a_full = np.concatenate([a, np.zeros(extra)])
    ratio = _section_resp(num, den, f_ref)[0] / _digital_resp(b, a_full, f_ref, fs)[0]
    if np.real(ratio) < 0:
        b = -b
    if extra == 0:
        return [(b, a)]
    out = _split_sections(list(inside), m, core[0], a)
    # the sign check above was done on b; apply it to the split too
    h_split = np.prod([_digital_resp(bb, aa, f_ref, fs) for bb, aa in out], axis=0)[0]
    if np.real(_digital_resp(b, a_full, f_ref, fs)[0] / h_split) < 0:
        out[0] = (-out[0][0], a)
    return out


def _fit_target(num: np.ndarray, den: np.ndarray, fs: float, a: np.ndarray, poly: np.ndarray,
                m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Return the fit grid ``f`` [Hz], ``w`` [rad/sample], the target |zeros|^2 and its DC."""
    f_char = np.abs(np.concatenate([np.roots(np.trim_zeros(den, 'f')), np.roots(poly)]))
    f_char = f_char[f_char > 0] / (2 * np.pi)
    f_lo = min(float(np.min(f_char)) / 20 if len(f_char) else 1e-3, 1e-3 * fs)
    f = np.union1d(np.geomspace(f_lo, _FIT_UPPER * fs, _N_LOG),
                   np.linspace(0.0, _FIT_UPPER * fs, 1500)[1:])
    w = 2 * np.pi * f / fs
    dmag = np.abs(np.polyval(a[::-1], np.exp(-1j * w)))
    target = (np.abs(_section_resp(num, den, f)) * dmag) ** 2 / (2 - 2 * np.cos(w)) ** m
    # the limit of target at DC: (fs^m P(0) / den(0) D(1))^2 with num = s^m P(s)
    dc = (fs ** m * poly[-1] / den[-1] * np.sum(a)) ** 2
    return f, w, target, dc


def _fit_magnitude(w: np.ndarray, target: np.ndarray, deg: int, dc: float, fs: float
                   ) -> np.ndarray:
    """Return the cosine coefficients of |zeros|^2 fitted to ``target`` with the DC fixed.

    :raises SettingsError: the fit is negative at DC (no section realises it).
    """
    if deg == 0:
        r = np.array([dc])
    else:
        basis = np.stack([np.ones_like(w)] + [2 * np.cos(k * w) for k in range(1, deg + 1)], 1)
        rows = basis / target[:, None]
        rhs = np.ones_like(w)
        c_eq = np.array([1.0] + [2.0] * deg)
        kkt = np.block([[2 * rows.T @ rows, c_eq[:, None]], [c_eq[None, :], np.zeros((1, 1))]])
        r = np.linalg.solve(kkt, np.concatenate([2 * rows.T @ rhs, [dc]]))[:-1]
    if float(r[0] + 2 * np.sum(r[1:])) <= 0:
        raise SettingsError(f'cannot realise a weighting section at fs = {fs:g} Hz '
                          f'(magnitude fit negative at DC)')
    return r


def _min_phase_roots(r: np.ndarray, deg: int, fs: float) -> np.ndarray:
    """Return the ``deg`` roots inside the unit circle of the fitted |zeros|^2.

    :raises SettingsError: the fit does not factor into a minimum-phase polynomial.
    """
    if deg == 0:
        return np.array([], dtype=complex)
    roots = np.roots(np.concatenate([r[::-1], r[1:]]))
    inside = roots[np.abs(roots) < 1.0]
    if len(inside) != deg:
        raise SettingsError(f'cannot realise a weighting section at fs = {fs:g} Hz '
                          f'(magnitude fit not factorable)')
    return inside


def _split_sections(rest: list[complex], m: int, gain: float, a: np.ndarray
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split the zeros into the main biquad and FIR sections.

    The main biquad keeps the ``m`` zeros at z = 1 and, to fill two zeros, real roots (or one
    conjugate pair); the other roots (closed under conjugation) become FIR sections.
    """
    main = [1.0] * m
    reals = sorted((r for r in rest if abs(r.imag) < 1e-12), key=lambda r: -abs(r))
    pairs = [r for r in rest if r.imag > 1e-12]
    while len(main) < 2 and (reals or pairs):
        if 2 - len(main) == 1 or not pairs:
            main.append(reals.pop(0).real)
        else:
            r = pairs.pop(0)
            main.extend([r, np.conj(r)])
    fir_groups: list[list[complex]] = [[p, np.conj(p)] for p in pairs]
    while reals:
        fir_groups.append([reals.pop(0).real] + ([reals.pop(0).real] if reals else []))
    out = [(np.pad(np.real(np.poly(main)) * gain, (0, 3 - len(main) - 1)), a)]
    for g in fir_groups:
        out.append((np.pad(np.real(np.poly(g)), (0, 3 - len(g) - 1)), np.array([1.0, 0.0, 0.0])))
    return out


def _best_fit(num: np.ndarray, den: np.ndarray, fs: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Fit with 0 and with :data:`_EXTRA_ZEROS` extra zeros; keep the one with less error."""
    poly, _ = _zeros_at_origin(num)
    f_char = np.abs(np.concatenate([np.roots(np.trim_zeros(den, 'f')), np.roots(poly)]))
    f_char = f_char[f_char > 0] / (2 * np.pi)
    f_lo = min(float(np.min(f_char)) / 20 if len(f_char) else 1e-3, 1e-3 * fs)
    f = np.geomspace(f_lo, _FIT_UPPER * fs, 400)
    ha = np.abs(_section_resp(num, den, f))
    best, best_err = None, math.inf
    for extra in (0, _EXTRA_ZEROS):
        try:
            sections = _fit_section(num, den, fs, extra)
        except SettingsError:
            continue
        hd = np.ones(len(f), dtype=complex)
        for b, a in sections:
            hd = hd * _digital_resp(b, a, f, fs)
        err = float(np.max(np.abs(np.abs(hd) / ha - 1)))
        if err < best_err:
            best, best_err = sections, err
    if best is None:
        raise SettingsError(f'cannot realise a weighting section at fs = {fs:g} Hz')
    return best


@lru_cache(maxsize=256)
def _design_cached(name: str, fs: float, rotational: bool) -> tuple[tuple[float, ...], ...]:
    rows = []
    for num, den in analog_sections(name, rotational):
        poly_num, m = _zeros_at_origin(num)
        den_t = np.trim_zeros(den, 'f')
        n_zeros = m + len(poly_num) - 1
        n_poles = len(den_t) - 1
        f_char = np.abs(np.concatenate([np.roots(den_t), np.roots(poly_num)])) / (2 * np.pi)
        if n_poles == 0 and n_zeros == 0:
            sections = [(np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))]
        elif n_zeros == n_poles and np.max(f_char) < _MATCHED_BELOW * fs:
            sections = [_matched_section(num, den, fs)]
        else:
            sections = _best_fit(num, den, fs)
        for b, a in sections:
            rows.append(tuple(float(v) for v in (*b, *a)))
    return tuple(rows)


def design_sos(name: str, fs_hz: float, rotational: bool = False) -> np.ndarray:
    """Return the digital weighting as second-order sections (scipy ``sos`` layout).

    :param name: weighting name (``wf``, ``wd``, ``wk``, ``wc``, ``we``, ``none``).
    :param fs_hz: sample rate, 10 Hz to 1 kHz.
    :param rotational: the input is an angular rate; the filter includes ``s`` (see module doc).
    :returns: array of shape ``(n_sections, 6)``, rows ``b0 b1 b2 a0 a1 a2`` with ``a0 = 1``.
    :raises SettingsError: unknown weighting.
    :raises SampleRateError: unsupported sample rate.
    """
    key = check_weighting(name)
    # rates from time stamps carry float noise (49.99999999997 Hz): one design per rate
    fs = float(f'{check_fs(fs_hz):.9g}')
    return np.array(_design_cached(key, fs, bool(rotational)), dtype=float)


def digital_response(sos: np.ndarray, f_hz: np.ndarray | float, fs_hz: float) -> np.ndarray:
    """Return the complex frequency response of ``sos`` at ``f_hz`` for sample rate ``fs_hz``."""
    f = np.asarray(f_hz, dtype=float)
    h = np.ones(f.shape, dtype=complex)
    for row in np.asarray(sos, dtype=float):
        h = h * _digital_resp(row[:3], row[3:], f, float(fs_hz))
    return h


def third_octave_bands(f_lo_hz: float = 0.02, f_hi_hz: float = 2.0) -> np.ndarray:
    """Return the exact one-third-octave band centres ``10^(n/10)`` Hz within the limits.

    The limits are nominal band names (0.02 Hz is the band at 10^-1.7 = 0.01995 Hz), so bands
    within 2 % of a limit are included.
    """
    n_lo = math.ceil(10 * math.log10(f_lo_hz * 0.98))
    n_hi = math.floor(10 * math.log10(f_hi_hz * 1.02))
    return 10.0 ** (np.arange(n_lo, n_hi + 1) / 10.0)
