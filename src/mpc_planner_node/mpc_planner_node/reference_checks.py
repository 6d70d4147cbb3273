"""Input checks of reference drives, before anything is planned (no rclpy).

A reference the planner cannot honestly turn into a plan is refused with one line that names
the file and what is wrong, before the MPC runs:

* **gaps** (:func:`find_gaps`, :func:`check_gaps`): an interval between two samples longer
  than ``max_gap_s`` (default :data:`MAX_GAP_S`, the same 0.5 s as ``road2track msdv``).  The
  resampling would bridge it with a straight line, a drive the car never made, and the road
  MSDV of the report would include it.  The error names every gap (up to
  :data:`MAX_LISTED`) by its time; a user who decides otherwise passes a larger ``max_gap_s``
  (``road2track plan --max-gap S``).
* **no motion** (:func:`has_motion`, :func:`check_motion`): a parked car or a dead logger.
  With a speed column, the speed never exceeds :data:`STILL_SPEED_MPS`; without one, ``ax``
  and ``ay`` vary by less than :data:`STILL_ACCEL_MPS2` (standard deviation).  Planning it
  would invent a drive.
* **too short** (:func:`min_samples`, :func:`min_duration_s`, :func:`check_length`): the
  paper's zero-phase low-pass (and the drift high-pass) need a minimum number of samples at
  the planner step; for the paper's design at Ts = 0.1 s that is 109 samples, 10.8 s.  The
  check runs on every reference, on the common stretch of several averaged ones and on a
  ``--duration`` cut, so it never fails after planning.

:func:`check_references` runs the first three on raw references as read from files.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from motion_sickness import DEFAULT_LOWPASS, paper_lowpass_fir, paper_lowpass_sos
from mpc_planner_node.config import ReferenceSettings
from mpc_planner_node.reference import Reference, ReferenceDataError

#: Longest interval between two reference samples planned by default [s] (``road2track msdv``'s)
MAX_GAP_S = 0.5
#: A reference whose speed never exceeds this has no motion [m/s]
STILL_SPEED_MPS = 0.5
#: Without a speed column: ax and ay both vary less than this (standard deviation) [m/s^2]
STILL_ACCEL_MPS2 = 0.05
#: Gaps named in an error at most (the count says how many there are)
MAX_LISTED = 5
#: Samples the drift high-pass needs at least (:func:`motion_sickness.filters.remove_drift`)
DRIFT_MIN_SAMPLES = 16


class ReferenceGapError(ReferenceDataError):
    """A reference has a gap longer than the largest one the planner interpolates."""


class NoMotionError(ReferenceDataError):
    """A reference holds no motion (a parked car, a dead logger)."""


class ShortReferenceError(ReferenceDataError):
    """A reference is shorter than the low-pass filters need."""


def _name(ref: Reference) -> str:
    return ', '.join(ref.sources) or 'the reference'


def find_gaps(ref: Reference, max_gap_s: float = MAX_GAP_S) -> list[tuple[float, float]]:
    """Return ``(time before the gap [s], gap length [s])`` of every interval > ``max_gap_s``."""
    dt = np.diff(ref.t_s)
    idx = np.flatnonzero(dt > max_gap_s)
    return [(float(ref.t_s[i]), float(dt[i])) for i in idx]


def check_gaps(ref: Reference, max_gap_s: float = MAX_GAP_S) -> None:
    """Refuse a reference with gaps longer than ``max_gap_s`` (see the module docstring).

    :raises ReferenceGapError: naming the reference, how many gaps there are and where.
    """
    if not max_gap_s > 0:
        raise ReferenceDataError(f'max_gap_s: expected > 0 s, got {max_gap_s!r}')
    gaps = find_gaps(ref, max_gap_s)
    if not gaps:
        return
    where = ', '.join(f'{length:.3g} s after t = {t:.3f} s' for t, length in gaps[:MAX_LISTED])
    more = f' and {len(gaps) - MAX_LISTED} more' if len(gaps) > MAX_LISTED else ''
    n = f'{len(gaps)} gap{"s" if len(gaps) > 1 else ""}'
    raise ReferenceGapError(
        f'{_name(ref)}: {n} in the samples longer than {max_gap_s:g} s ({where}{more}); the '
        f'plan would bridge them with a drive the car never made. Split the reference there, '
        f'or pass --max-gap S (max_gap_s) to interpolate gaps up to S seconds')


def has_motion(ref: Reference) -> bool:
    """True if the reference moves (see the module docstring for the thresholds)."""
    if ref.v_mps is not None:
        return bool(np.max(ref.v_mps) > STILL_SPEED_MPS)
    return bool(max(np.std(ref.ax_mps2), np.std(ref.ay_mps2)) >= STILL_ACCEL_MPS2)


def check_motion(ref: Reference) -> None:
    """Refuse a reference without motion.

    :raises NoMotionError: naming the reference and what it holds.
    """
    if has_motion(ref):
        return
    accel_sd = max(float(np.std(ref.ax_mps2)), float(np.std(ref.ay_mps2)))
    if ref.v_mps is not None and accel_sd >= STILL_ACCEL_MPS2:
        raise NoMotionError(
            f'{_name(ref)}: its speed never exceeds {STILL_SPEED_MPS:g} m/s (at most '
            f'{float(np.max(ref.v_mps)):.3g} m/s) while ax and ay vary (up to '
            f'{accel_sd:.3g} m/s^2 standard deviation): a dead speed signal? Remove the speed '
            f'column to plan without standstills')
    if ref.v_mps is not None:
        what = (f'its speed never exceeds {STILL_SPEED_MPS:g} m/s (at most '
                f'{float(np.max(ref.v_mps)):.3g} m/s)')
    else:
        what = (f'ax and ay vary by less than {STILL_ACCEL_MPS2:g} m/s^2 (standard deviations '
                f'{float(np.std(ref.ax_mps2)):.3g} and {float(np.std(ref.ay_mps2)):.3g} m/s^2) '
                f'and it has no speed column')
    raise NoMotionError(f'{_name(ref)}: no motion over {ref.duration_s:.1f} s: {what}; a '
                        f'parked car or a dead logger? Nothing to plan')


def min_samples(ts_s: float = 0.1, lowpass: bool | str = True,
                drift_highpass_hz: float | None = None) -> int:
    """Return the fewest samples at step ``ts_s`` that the preprocessing filters accept.

    :param lowpass: as :func:`mpc_planner_node.reference.preprocess`.
    :param drift_highpass_hz: as :func:`~mpc_planner_node.reference.preprocess` (None: the
        default, 0: no drift high-pass).
    """
    design = DEFAULT_LOWPASS if lowpass is True else (lowpass or 'none')
    if drift_highpass_hz is None:
        drift_highpass_hz = ReferenceSettings().drift_highpass_hz
    need = 20  # preprocess's own floor (20 steps)
    fs = 1.0 / ts_s
    if design == 'equiripple':
        need = max(need, 3 * len(paper_lowpass_fir(fs)) + 1)
    elif design != 'none':
        sos = paper_lowpass_sos(fs)
        zeros = min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())
        need = max(need, 3 * (2 * len(sos) + 1 - int(zeros)) + 1)
    if drift_highpass_hz:
        need = max(need, DRIFT_MIN_SAMPLES)
    return need


def min_duration_s(ts_s: float = 0.1, lowpass: bool | str = True,
                   drift_highpass_hz: float | None = None) -> float:
    """Return the shortest reference [s] the preprocessing accepts (:func:`min_samples`)."""
    return (min_samples(ts_s, lowpass, drift_highpass_hz) - 1) * ts_s


def check_length(ref: Reference, ts_s: float = 0.1, lowpass: bool | str = True,
                 drift_highpass_hz: float | None = None, what: str = '') -> None:
    """Refuse a reference too short for the filters, naming the minimum length.

    :param what: how the reference came about (``'the common stretch of the aligned
        references'``), for the message; default its file names.
    :raises ShortReferenceError: it covers fewer than :func:`min_samples` planner steps.
    """
    need_s = min_duration_s(ts_s, lowpass, drift_highpass_hz)
    if ref.duration_s + 1e-9 * max(1.0, need_s) >= need_s:
        return
    raise ShortReferenceError(
        f'{what or _name(ref)}: {ref.duration_s:.2f} s is too short to plan: the paper\'s '
        f'low-pass needs at least {need_s:.1f} s ({min_samples(ts_s, lowpass, drift_highpass_hz)} '
        f'samples at Ts = {ts_s:g} s); record a longer drive')


def check_references(refs: Sequence[Reference], ts_s: float = 0.1, lowpass: bool | str = True,
                     drift_highpass_hz: float | None = None,
                     max_gap_s: float = MAX_GAP_S) -> None:
    """Run every input check on raw references (gaps, motion, length), each named.

    :raises ReferenceDataError: the first problem found (a subclass naming it).
    """
    for ref in refs:
        check_gaps(ref, max_gap_s)
        check_length(ref, ts_s, lowpass, drift_highpass_hz)
        check_motion(ref)
