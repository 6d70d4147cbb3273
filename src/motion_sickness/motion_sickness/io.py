"""Signals from CSV files, and resampling of non-uniform records onto a uniform grid.

CSV: a header row naming ``t`` [s] and any of ``ax, ay, az`` [m/s^2] and
``roll_rate, pitch_rate, yaw_rate`` [rad/s] (``#`` starts a comment line); other columns are an
error unless they are known non-signal columns (``v``, ``speed``), so a column in other units
(``ax_g``) is refused rather than read wrongly.
"""

from __future__ import annotations

from array import array
import csv
import math
import os
from pathlib import Path

import numpy as np

from motion_sickness.errors import InputError
from road2track_core import shorten

#: CSV column -> MSDV axis.
CSV_COLUMNS = {'ax': 'x', 'ay': 'y', 'az': 'z', 'roll_rate': 'roll', 'pitch_rate': 'pitch',
               'yaw_rate': 'yaw'}
#: Columns that may be present and are ignored.
IGNORED_COLUMNS = frozenset({'v', 'speed', 'v_mps', 'speed_mps'})


#: Longest CSV line read [bytes]; a longer one (or a binary file) is refused, not buffered.
MAX_LINE_BYTES = 1 << 20


def _text_lines(path: Path, max_line_bytes: int = MAX_LINE_BYTES):
    """Yield the decoded lines of ``path``; memory stays bounded by ``max_line_bytes``.

    :raises InputError: a line is too long, holds NUL bytes or is not UTF-8 (file and line named).
    """
    with open(path, 'rb') as f:
        for lineno, raw in enumerate(iter(lambda: f.readline(max_line_bytes + 1), b''), 1):
            if len(raw) > max_line_bytes:
                raise InputError(f'{path}: line {lineno} is longer than {max_line_bytes >> 20} '
                                 'MB; expected a CSV text file')
            if b'\0' in raw:
                raise InputError(f'{path}: line {lineno} holds NUL bytes; expected a CSV text '
                                 'file')
            try:
                yield raw.decode('utf-8-sig' if lineno == 1 else 'utf-8')
            except UnicodeDecodeError as e:
                raise InputError(f'{path}: line {lineno}, byte {e.start + 1}: not UTF-8 text '
                                 f'({raw[e.start:e.start + 4]!r})') from None


def load_csv(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Return ``(t, {axis: samples})`` from a CSV file (see the module doc for the columns).

    The file is read line by line (bounded memory; a binary or non-UTF-8 file is refused at its
    first bad line).

    :raises FileNotFoundError: no such file.
    :raises InputError: no header, no ``t``, unknown column, a non-number (named by line).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'no such CSV file: {path}')
    reader = csv.reader(_text_lines(path))
    header = None
    data: dict[str, array] = {}
    try:
        for row in reader:
            if not row or row[0].lstrip().startswith('#'):
                continue
            lineno = reader.line_num
            if header is None:
                header = _check_header(path, row)
                data = {name: array('d') for name in header if name == 't' or name in CSV_COLUMNS}
                continue
            if len(row) != len(header):
                raise InputError(f'{path}: line {lineno}: expected {len(header)} fields, got '
                                 f'{len(row)}')
            for name, field in zip(header, row, strict=True):
                if name in data:
                    try:
                        data[name].append(float(field))
                    except ValueError as error:
                        raise InputError(f'{path}: line {lineno}, column {name!r}: expected a '
                                         f'number, got {shorten(field, 40, quote=True)}'
                                         ) from error
    except csv.Error as error:
        raise InputError(f'{path}: line {reader.line_num}: not CSV ({error})') from None
    if header is None:
        raise InputError(f'{path}: empty file, expected a header with t and signal columns')
    times = np.array(data.pop('t'))
    return times, {CSV_COLUMNS[name]: np.array(values) for name, values in data.items()}


def _check_header(path: Path, row: list[str]) -> list[str]:
    header = [name.strip().lower() for name in row]
    shown = header if sum(len(name) for name in header) < 200 else \
        shorten(','.join(header), 80, quote=True)
    if 't' not in header:
        raise InputError(f'{path}: expected a column "t" (time in s), got header {shown}')
    for name in header:
        if name != 't' and name not in CSV_COLUMNS and name not in IGNORED_COLUMNS:
            raise InputError(
                f'{path}: unknown column {shorten(name, 40, quote=True)}; expected t [s] and '
                'any of ax, ay, az [m/s^2], roll_rate, pitch_rate, yaw_rate [rad/s] (convert '
                'other units first)')
    if len(set(header)) != len(header):
        raise InputError(f'{path}: repeated column in header {shown}')
    columns = [name for name in header if name == 't' or name in CSV_COLUMNS]
    if len(columns) < 2:
        raise InputError(f'{path}: expected at least one signal column besides t, got {shown}')
    return header


def resample_uniform(t: np.ndarray, signals: dict[str, np.ndarray], fs: float | None = None,
                     max_gap_s: float = 0.5) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Return the record linearly interpolated onto a uniform grid from ``t[0]``.

    :param fs: grid rate [Hz]; default the mean rate of ``t``, rounded to a whole Hz if within
        1 % of one (else to 0.1 Hz).
    :param max_gap_s: refuse intervals longer than this (a gap cannot be interpolated honestly).
    :raises InputError: fewer than 2 samples, non-finite or non-increasing stamps, a gap.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise InputError(f'time stamps: expected at least 2, got shape {t.shape}')
    if not np.all(np.isfinite(t)):
        i = int(np.argmax(~np.isfinite(t)))
        raise InputError(f'time stamps: expected finite values, got t[{i}] = {t[i]}')
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        raise InputError(f'time stamps: expected strictly increasing, got t[{i}] = '
                         f'{float(t[i])!r} after t[{i - 1}] = {float(t[i - 1])!r}')
    if np.any(dt > max_gap_s):
        i = int(np.argmax(dt > max_gap_s))
        raise InputError(f'time stamps: a gap of {dt[i]:.3g} s after t = {t[i]:.6g} s is longer '
                         f'than {max_gap_s:g} s; split the record there')
    for a, x in signals.items():
        x = np.asarray(x, dtype=float)
        if x.shape != t.shape:
            raise InputError(f'signal {a!r}: expected {len(t)} samples, got shape {x.shape}')
        if not np.all(np.isfinite(x)):
            i = int(np.argmax(~np.isfinite(x)))
            raise InputError(f'signal {a!r}: expected finite samples, got {x[i]} at t = '
                             f'{t[i]:.6g} s')
    if fs is None:
        rate = (len(t) - 1) / float(t[-1] - t[0])
        fs = float(round(rate)) if abs(rate - round(rate)) < 0.01 * rate else round(rate, 1)
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f'fs: expected a positive rate, got {fs!r}')
    n = int(math.floor((t[-1] - t[0]) * fs + 1e-9)) + 1
    grid = t[0] + np.arange(n) / fs
    return grid, {a: np.interp(grid, t, np.asarray(x, dtype=float)) for a, x in signals.items()}


def is_uniform(t: np.ndarray, max_jitter: float = 0.1) -> bool:
    """Return True if every interval of ``t`` is within ``max_jitter`` of the mean interval."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return False
    dt = np.diff(t)
    period = (t[-1] - t[0]) / (len(t) - 1)
    return bool(period > 0 and np.all(np.abs(dt - period) <= max_jitter * period))
