"""``road2track msdv FILE``: MSDV per axis and total of a CSV or MCAP record (ISO 2631-1).

FILE is a CSV (header ``t`` [s] and any of ``ax, ay, az`` [m/s^2], ``roll_rate, pitch_rate,
yaw_rate`` [rad/s]) or an MCAP recorded by the suite (topic ``vehicle/state``, any namespace; the
time base is ``header.stamp``).  A record whose time stamps are not uniform (CAN time stamps
jitter) is linearly interpolated onto a uniform grid at its mean rate (``--fs`` to choose);
a gap longer than ``--max-gap`` seconds is refused.  MCAP axes the vehicle does not report (all
NaN) are left out.  A sample with NaN/inf in a used axis is dropped and bridged by linear
interpolation, as the live monitor does.  The recorder's ``road2track.session`` metadata is
printed.  ``--lowpass`` applies the paper's zero-phase low-pass to every signal first;
``--series FILE`` writes the cumulative MSDV once per second (never onto the input, through a
temporary file).  A recording cut short by a crash is read up to the damage (a note on stderr
says so); a file that is not MCAP, an MSDV that overflows (a sample of 1e308) and a CSV that is
not text are one-line errors with exit status 2.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import math
from pathlib import Path
import sys

from motion_sickness import (
    AXES,
    Error,
    InputError,
    MsdvConfig,
    check_fs,
    compute_msdv,
    is_uniform,
    load_csv,
    msdv_over_time,
    paper_lowpass,
    resample_uniform,
)
from road2track.commands._options import add_lowpass_option, finite_float
from road2track_core import FIELD_AXES
from road2track_core import io as mcap_io
from road2track_core.io import read_metadata, topic_types
from road2track_core.io.files import atomic_write_text, check_input, check_outputs

NAME = 'msdv'
HELP = 'MSDV per axis (ISO 2631-1, Wf) and MSDV_total of a CSV or MCAP record'

UNITS = {'x': 'm/s^1.5', 'y': 'm/s^1.5', 'z': 'm/s^1.5', 'roll': 'rad/s^1.5',
         'pitch': 'rad/s^1.5', 'yaw': 'rad/s^1.5'}
#: Largest CSV record read (a 10-hour drive at 50 Hz is about 100 MB).
MAX_CSV_BYTES = 512 * 10**6
#: Most values (samples x axes) a record is resampled to (400 MB of float64).
MAX_RESAMPLED_VALUES = 5e7
RMS_UNITS = {'x': 'm/s^2', 'y': 'm/s^2', 'z': 'm/s^2', 'roll': 'rad/s^2', 'pitch': 'rad/s^2',
             'yaw': 'rad/s^2'}


@dataclass
class Record:
    """A loaded record: uniform time stamps, signals by axis, and how it was obtained."""

    t: object
    signals: dict
    source: str
    resampled: bool
    omitted: list
    session: dict
    dropped: int = 0
    path: str = ''


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument('file', metavar='FILE', help='CSV or MCAP (.mcap) record')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object {"duration_s", "axes", "msdv_total"}')
    parser.add_argument('--axes', default='',
                        help='comma-separated axes to use (x,y,z,roll,pitch,yaw); default: all '
                             'in the file')
    parser.add_argument('--weighting', action='append', default=[], metavar='AXIS=NAME',
                        help='weighting of an axis (wf, wd, wk, wc, we, none); default wf; '
                             'repeatable')
    parser.add_argument('-k', action='append', default=[], metavar='AXIS=VALUE',
                        help='k factor of an axis in MSDV_total; default 1; repeatable')
    parser.add_argument('--fs', type=finite_float(0, lo_open=True), default=None,
                        help='rate [Hz] to resample a non-uniform record to (default: its mean; '
                             'linear interpolation, not an anti-aliased decimation)')
    parser.add_argument('--max-gap', type=finite_float(0, lo_open=True), default=0.5,
                        metavar='S',
                        help='refuse time gaps longer than this when resampling [s] (0.5)')
    parser.add_argument('--topic', default='vehicle/state',
                        help='MCAP topic with VehicleState (default vehicle/state, any namespace)')
    add_lowpass_option(parser, "apply the paper's zero-phase low-pass (0.05/2 Hz, 0.01/160 dB) to "
                       'every signal first: equiripple (the default design, keeps the '
                       'motion-sickness band) or butterworth; the share of the unfiltered '
                       'MSDV kept is printed beside')
    parser.add_argument('--series', metavar='CSV', default=None,
                        help='also write the cumulative MSDV per axis and total over time '
                             '(one row per second) to this CSV file (an existing file is '
                             'replaced whole; never an input)')


def _pairs(items: list[str], what: str) -> dict[str, str]:
    out = {}
    for item in items:
        if '=' not in item:
            raise ValueError(f'{what}: expected AXIS=VALUE, got {item[:40]!r}')
        key, value = item.split('=', 1)
        out[key.strip()] = value.strip()
    return out


def _mcap_topics(path: Path) -> list[str]:

    return sorted(topic_types(path))


def load_mcap(path: Path, topic: str = 'vehicle/state', on_damage=None
              ) -> tuple[object, dict, list]:
    """Return ``(t, signals, omitted_axes)`` from the VehicleState messages of an MCAP file.

    :param on_damage: called with a description if the file ends early (a crashed recording:
        the messages before the damage are used); without it that is an error.
    """
    import numpy as np

    want = topic.strip('/')
    topics = [tp for tp in _mcap_topics(path)
              if tp.strip('/') == want or tp.endswith('/' + want)]
    if not topics and not mcap_io.is_complete(path):
        raise InputError(f'{path}: not closed cleanly and no {topic!r} messages are readable '
                         f'before the damage; road2track record --recover {path} keeps what '
                         'can be saved')
    if not topics:
        raise InputError(f'{path}: no topic {topic!r} in the file (topics: '
                         f'{", ".join(_mcap_topics(path)) or "none"})')
    if len(topics) > 1:
        raise InputError(f'{path}: several topics match {topic!r}: {", ".join(topics)}; '
                         f'choose one with --topic')
    # the suite's reader: vectorised, tolerant, one-line errors naming the file
    got = mcap_io.read_file(path, {topics[0]: 'state'}.get, states=['state'],
                            on_damage=on_damage)
    cols = got.states.get('state')
    n = 0 if cols is None else cols.stamp_s.size
    if n < 2:
        raise InputError(f'{path}: expected VehicleState messages on {topics[0]}, got {n}')
    t_arr = np.where(cols.stamp_s > 0, cols.stamp_s, cols.log_time_ns * 1e-9)
    if np.any(np.diff(t_arr) < 0):
        raise InputError(f'{path}: VehicleState header stamps are not in recording order '
                         f'(time going backwards); the record needs checking')
    signals, omitted = {}, []
    for f, axis in FIELD_AXES.items():
        x = np.asarray(cols.fields[f], dtype=float)
        bad = ~np.isfinite(x)
        if bad.all():
            omitted.append(axis)
        else:
            signals[axis] = x  # isolated NaN/inf samples are handled by load_record
    return t_arr, signals, omitted


def load_record(path: str | Path, fs: float | None = None, max_gap_s: float = 0.5,
                topic: str = 'vehicle/state', axes: list[str] | None = None,
                on_damage=None) -> Record:
    """Load a CSV or MCAP record and make it uniform (see the module doc).

    :param axes: keep only these axes (default: all in the file).
    :param on_damage: see :func:`load_mcap`.
    :raises ValueError: an axis asked for is unknown or not in the file.

    Samples with NaN/inf in a kept axis are dropped and bridged by linear interpolation, the
    live monitor's policy, so the offline number is the one the experimenter saw.
    """
    if fs is not None:
        check_fs(fs)  # before any reading: a wild --fs must not cost the resampling
    path = Path(path)
    t, signals, omitted, source, session = _read_record(path, topic, on_damage)
    if axes:
        signals = _select_axes(signals, axes, path)
    t, signals, dropped = _drop_non_finite(t, signals, path)
    resampled = False
    if fs is not None or dropped or not is_uniform(t):
        if fs is not None:
            _check_resampled_size(t, fs, len(signals), path)
        t, signals = resample_uniform(t, signals, fs=fs, max_gap_s=max_gap_s)
        resampled = True
    return Record(t, signals, source, resampled, omitted, session, dropped, str(path))


def _read_record(path: Path, topic: str, on_damage) -> tuple[object, dict, list, str, dict]:
    """``(t, signals, omitted axes, 'mcap' or 'csv', session metadata)`` of the file."""
    if not path.exists():
        raise FileNotFoundError(f'no such file: {path}')
    if not path.is_file():
        raise InputError(f'{path}: is a folder, expected a CSV or MCAP file')
    with open(path, 'rb') as f:
        magic = f.read(8)
    if path.suffix.lower() == '.mcap' or magic.startswith(b'\x89MCAP'):
        t, signals, omitted = load_mcap(path, topic, on_damage)
        return t, signals, omitted, 'mcap', read_metadata(path).get('road2track.session', {})

    check_input(path, 'CSV', max_bytes=MAX_CSV_BYTES)
    t, signals = load_csv(path)
    return t, signals, [], 'csv', {}


def _select_axes(signals: dict, axes: list[str], path: Path) -> dict:
    """``signals`` of ``axes`` only; ValueError naming an unknown or missing axis."""
    for a in axes:
        if a not in AXES:
            raise ValueError(f'--axes: expected names from {", ".join(AXES)}, got {a!r}')
        if a not in signals:
            raise ValueError(f'--axes: {a!r} is not in {path} (it has '
                             f'{", ".join(signals) or "no axes"})')
    return {a: signals[a] for a in axes}


def _drop_non_finite(t, signals: dict, path: Path) -> tuple[object, dict, int]:
    """Drop the samples with NaN/inf in any of ``signals``; return (t, signals, dropped)."""
    import numpy as np

    good = np.ones(len(t), dtype=bool)
    for x in signals.values():
        good &= np.isfinite(x)
    dropped = int((~good).sum())
    if dropped and good.sum() < 2:
        raise ValueError(f'{path}: {dropped} of {len(good)} samples have NaN/inf in '
                         f'{", ".join(signals)}; fewer than 2 usable samples are left')
    if dropped:
        t = np.asarray(t)[good]
        signals = {a: np.asarray(x)[good] for a, x in signals.items()}
    return t, signals, dropped


def _check_resampled_size(t, fs: float, n_axes: int, path: Path) -> None:
    """Refuse an ``fs`` that would resample the record to more than MAX_RESAMPLED_VALUES."""
    if len(t) < 2:
        return
    n_new = (float(t[-1]) - float(t[0])) * fs * max(1, n_axes)
    if n_new > MAX_RESAMPLED_VALUES:
        raise InputError(f'{path}: resampling {float(t[-1]) - float(t[0]):.6g} s to '
                         f'{fs:g} Hz makes {n_new:.3g} values, more than the '
                         f'{MAX_RESAMPLED_VALUES:.0e} handled; choose a lower --fs')


def _write_series(path: str, series) -> None:
    """Write the cumulative MSDV once per second (and at the last sample) to ``path``."""
    import numpy as np

    t = series.t - series.t[0]
    fs = (len(t) - 1) / t[-1] if t[-1] > 0 else 1.0
    step = max(1, int(round(fs)))
    idx = np.unique(np.concatenate([np.arange(step - 1, len(t), step), [len(t) - 1]]))

    axes = list(series.axes)
    lines = [','.join(['t_s'] + [f'msdv_{a}' for a in axes] + ['msdv_total'])]
    for i in idx:
        vals = [t[i] + 1.0 / fs] + [series.axes[a][i] for a in axes] + [series.total[i]]
        lines.append(','.join(f'{v:.6g}' for v in vals))
    atomic_write_text(path, '\n'.join(lines) + '\n')


def _check_finite(result, record: Record, signals: dict) -> None:
    """Raise if an MSDV is not finite (samples so large that their squares overflow)."""
    import numpy as np

    for a, r in result.axes.items():
        if math.isfinite(r.msdv) and math.isfinite(r.rms):
            continue
        x = np.asarray(signals[a], dtype=float)
        i = int(np.argmax(np.abs(x)))
        raise InputError(f'{record.path}: the MSDV of axis {a} is not finite: the samples are '
                         f'too large to weight and square, e.g. {a} = {x[i]:.6g} at t = '
                         f'{float(record.t[i]):.6g} s (resampled sample {i}); check the units '
                         'and the record')
    if not math.isfinite(result.msdv_total):
        raise InputError(f'{record.path}: MSDV_total is not finite (the axes\' MSDV overflow '
                         'when combined); check the units, or the -k factors')


def _json_safe(value):
    """Return ``value`` with non-finite floats as None (valid JSON: null)."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fmt(v: float) -> str:
    return f'{v:.4g}' if math.isfinite(v) else str(v)


def run(args: argparse.Namespace) -> int:
    """Compute and print the MSDV of ``args.file``; 0 on success, 2 on bad input."""

    def damaged(text: str) -> None:
        print(f'road2track msdv: note: {text}', file=sys.stderr)

    try:
        check_outputs([('--series', args.series)], inputs=[args.file])
        wanted = [a.strip() for a in args.axes.split(',') if a.strip()] or None
        record = load_record(args.file, args.fs, args.max_gap, args.topic, wanted,
                             on_damage=damaged)
        if not record.signals:
            raise ValueError(f'{args.file}: no signal columns to evaluate')
        config = MsdvConfig(weighting=_pairs(args.weighting, '--weighting'),
                            k=_k_factors(args.k))
        result, raw = _compute(record, config, args.lowpass, args.series)
    except (Error, ValueError, OSError) as e:
        print(f'road2track msdv: {e}', file=sys.stderr)
        return 2
    kept = _kept_pct(result, raw) if raw is not None else {}
    if args.json:
        out = result.to_dict()
        if raw is not None:
            out['lowpass'] = {'design': args.lowpass, 'kept_pct': kept,
                              'unfiltered_msdv': {a: r.msdv for a, r in raw.axes.items()}
                              | {'total': raw.msdv_total}}
        print(json.dumps(_json_safe(out), allow_nan=False))
        return 0
    _print_result(args, record, result, kept, config)
    return 0


def _k_factors(items: list[str]) -> dict[str, float]:
    """The ``-k AXIS=VALUE`` options as numbers; ValueError naming one that is not finite."""
    k = {}
    for a, v in _pairs(items, '-k').items():
        try:
            k[a] = float(v)
        except ValueError as e:
            raise ValueError(f'-k {a}: expected a number, got {v[:40]!r}') from e
        if not math.isfinite(k[a]):
            raise ValueError(f'-k {a}: expected a finite number, got {v!r}')
    return k


def _compute(record: Record, config, lowpass: str | None, series: str | None):
    """The record's MSDV (of the low-passed signals with ``lowpass``); return (result, raw).

    ``raw`` is the MSDV of the unfiltered signals with ``lowpass``, else None. ``series``: the
    CSV to write the cumulative MSDV to.
    """
    signals = record.signals
    raw = None
    if lowpass:
        fs = 1.0 / ((record.t[-1] - record.t[0]) / (len(record.t) - 1))
        raw = compute_msdv(record.t, signals, config)
        signals = {a: paper_lowpass(x, fs, design=lowpass) for a, x in signals.items()}
    result = compute_msdv(record.t, signals, config)
    _check_finite(result, record, signals)
    if series:
        _write_series(series, msdv_over_time(record.t, signals, config))
    return result, raw


def _kept_pct(result, raw) -> dict[str, float]:
    """The share of the unfiltered MSDV the low-pass kept, per axis and ``total`` [%]."""
    kept = {a: (r.msdv / raw.axes[a].msdv * 100 if raw.axes[a].msdv else math.nan)
            for a, r in result.axes.items()}
    kept['total'] = (result.msdv_total / raw.msdv_total * 100 if raw.msdv_total
                     else math.nan)
    return kept


def _print_result(args: argparse.Namespace, record: Record, result, kept: dict[str, float],
                  config) -> None:
    """Print the record's description and the table of MSDV per axis."""
    note = ' (resampled to a uniform grid)' if record.resampled else ''
    if args.lowpass:
        note += f", paper's zero-phase low-pass ({args.lowpass}) applied"
    print(f'{args.file}: {record.source}, {result.duration_s:.2f} s at {result.fs_hz:g} Hz{note}')
    if record.session:
        print('session: ' + ', '.join(f'{k} {record.session[k]}' for k in (
            'participant_id', 'condition', 'session_number', 'run_id') if k in record.session))
    if record.dropped:
        print(f'{record.dropped} samples with NaN/inf dropped and bridged by interpolation '
              f'(the live monitor\'s policy)')
    if record.omitted:
        print(f'not reported in the record: {", ".join(record.omitted)}')
    head = ' kept %' if kept else ''
    print(f'{"axis":<6} {"weighting":<9} {"k":>5} {"MSDV":>10} {"unit":<10} '
          f'{"rms":>10} unit{head}')
    for a, r in result.axes.items():
        tail = f'{"":<9}{kept[a]:>6.1f}' if kept else ''
        print(f'{a:<6} {r.weighting:<9} {r.k:>5g} {_fmt(r.msdv):>10} {UNITS[a]:<10} '
              f'{_fmt(r.rms):>10} {RMS_UNITS[a]}{tail}')
    tail = f'{"":<25}{kept["total"]:>6.1f}' if kept else ''
    print(f'{"total":<6} {"":<9} {"":>5} {_fmt(result.msdv_total):>10}{tail}')
    if kept:
        print('kept %: the share of the unfiltered MSDV (ISO 2631-1) the low-pass kept')
    if result.vomiting_incidence_pct is not None:
        print(f'vomiting incidence (ISO 2631-1 Annex D, Km = {config.km:.3g}): '
              f'{result.vomiting_incidence_pct:.3g} %')
