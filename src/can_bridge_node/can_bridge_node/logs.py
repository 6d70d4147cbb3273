"""CAN log files: read candump / python-can logs, decode them offline into vehicle states.

Formats: ``candump -L`` (``(1700000000.123456) can0 123#11223344``, also python-can's ``.log``),
candump's screen format with absolute time stamps (``candump -ta``:
``(1700000000.123456)  can0  123   [8]  11 22 33 44 55 66 77 88``), and every format
python-can's ``LogReader`` reads by file extension (``.asc``, ``.blf``, ``.csv``, ``.trc``,
``.mf4``, ``.db``), each also gzip-compressed (``drive.asc.gz``, ``drive.log.gz``).  Error
frames (candump flags the CAN id with 0x20000000) are kept as error frames.

Input is checked before it costs memory: text lines longer than :data:`MAX_LINE` characters,
NUL bytes, odd-length or non-hex data, and CAN ids that do not fit (a standard id above 0x7FF,
an id above 0x1FFFFFFF, which carries flag bits) are errors naming ``file:line``.  A 3-digit id
is a standard id, a longer one an extended id; the two are never mixed up.  A BLF file that
holds fewer frames than its header counts (cut short) is an error (:class:`TruncatedLogError`).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator
import csv
from dataclasses import dataclass, field
import gzip
import math
import os
from pathlib import Path
import re
from typing import Any
import zlib

import can
import numpy as np

from can_bridge_node.decoder import BusDecoder, DecodedState, KeypadEvent
from can_bridge_node.errors import ConfigError, Error
from can_bridge_node.mapping import FIELDS, VehicleMapping

CAN_ERR_FLAG = 0x20000000
CAN_EFF_MASK = 0x1FFFFFFF
#: longest text line of a log accepted [characters]
MAX_LINE = 4096
#: python-can's readers, by file extension
PYTHON_CAN_FORMATS = ('.asc', '.blf', '.csv', '.trc', '.mf4', '.db')


class TruncatedLogError(Error, ConfigError):
    """A log file holds fewer frames than its header says (cut short)."""

    def __init__(self, message: str, frames_read: int, frames_expected: int) -> None:
        super().__init__(message)
        self.frames_read = frames_read
        self.frames_expected = frames_expected


class _LineError(ValueError):
    pass
_L = re.compile(r'^\((?P<ts>\d+(?:\.\d+)?)\)\s+(?P<ch>\S+)\s+(?P<id>[0-9A-Fa-f]+)'
                r'(?P<sep>##?)(?P<rest>\S*)(?:\s+\S+)?\s*$')
_SCREEN = re.compile(r'^\s*\((?P<ts>\d+(?:\.\d+)?)\)\s+(?P<ch>\S+)\s+(?P<id>[0-9A-Fa-f]+)\s+'
                     r'\[(?P<dlc>\d+)\]\s*(?P<data>(?:[0-9A-Fa-f]{2}\s*)*)$')


def _can_id(text: str, err_allowed: bool) -> tuple[int, bool, bool]:
    """Return ``(id, is_extended, is_error_frame)`` of a candump id field."""
    cid = int(text, 16)
    if len(text) <= 3:
        if cid > 0x7FF:
            raise _LineError(f'standard CAN id 0x{cid:X} is above 0x7FF (a 3-digit id is a '
                             f'standard id; write an extended id with 8 digits)')
        return cid, False, False
    if err_allowed and cid & CAN_ERR_FLAG and not cid & ~(CAN_ERR_FLAG | CAN_EFF_MASK):
        return cid & CAN_EFF_MASK, False, True
    if cid > CAN_EFF_MASK:
        raise _LineError(f'CAN id 0x{cid:X} is above 0x1FFFFFFF: it carries flag bits '
                         f'(candump writes RTR as "R" in the data and error frames with '
                         f'0x20000000), not a 29-bit id')
    return cid, True, False


def _hex(text: str) -> bytes:
    if len(text) % 2:
        raise _LineError(f'data {text[:40]!r} has an odd number of hex digits')
    try:
        return bytes.fromhex(text)
    except ValueError:
        raise _LineError(f'data {text[:40]!r} is not hex') from None


def _from_l(m: re.Match) -> can.Message:
    rest = m['rest']
    fd = m['sep'] == '##'
    if fd:
        if not rest or rest[0] not in '0123456789abcdefABCDEF':
            raise _LineError('CAN FD frame without its flags digit after "##"')
        rest = rest[1:]  # the FD flags nibble
    remote = rest.startswith('R')
    cid, ext, err = _can_id(m['id'], True)
    if remote and not re.fullmatch(r'R\d?', rest):
        raise _LineError(f'remote frame data {rest[:20]!r}: expected R or R<dlc>')
    data = b'' if remote else _hex(rest)
    if len(data) > (64 if fd else 8):
        raise _LineError(f'{len(data)} data bytes, at most {64 if fd else 8} for '
                         f'{"CAN FD" if fd else "classic CAN"}')
    return can.Message(timestamp=float(m['ts']), arbitration_id=cid, is_extended_id=ext,
                       is_error_frame=err, is_remote_frame=remote, is_fd=fd, data=data,
                       channel=m['ch'], dlc=len(data) if not remote else 0, check=False)


def _from_screen(m: re.Match) -> can.Message:
    cid, ext, err = _can_id(m['id'], True)
    data = _hex(m['data'].replace(' ', ''))
    if int(m['dlc']) != len(data) or len(data) > 8:
        raise _LineError(f'[{m["dlc"]}] but {len(data)} data bytes (at most 8)')
    return can.Message(timestamp=float(m['ts']), arbitration_id=cid, is_extended_id=ext,
                       is_error_frame=err, data=data, channel=m['ch'], dlc=len(data),
                       check=False)


class _BoundedText:
    """A text file for python-can's readers that refuses over-long lines and NUL bytes."""

    def __init__(self, path: Path, compressed: bool = False) -> None:
        self.name = str(path)
        self._path = path
        self._f: Any = (gzip.open(path, 'rt', encoding='utf-8', errors='replace') if compressed
                        else open(path, encoding='utf-8', errors='replace'))  # noqa: SIM115
        self.line = 0

    def readline(self) -> str:
        line = self._f.readline(MAX_LINE + 1)
        if not line:
            return line
        self.line += 1
        if len(line) > MAX_LINE:
            raise ConfigError(f'{self._path}:{self.line}: line longer than {MAX_LINE} '
                              f'characters; not a CAN log')
        if '\0' in line:
            raise ConfigError(f'{self._path}:{self.line}: NUL bytes; not a text CAN log')
        return line

    def __iter__(self) -> _BoundedText:
        return self

    def __next__(self) -> str:
        line = self.readline()
        if not line:
            raise StopIteration
        return line

    @property
    def closed(self) -> bool:
        return self._f.closed

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> _BoundedText:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _format(p: Path) -> tuple[str, bool]:
    """Return ``(format suffix, gzip-compressed)`` of a log file name."""
    suffixes = [x.lower() for x in p.suffixes]
    if suffixes and suffixes[-1] == '.gz':
        return (suffixes[-2] if len(suffixes) > 1 else ''), True
    return (suffixes[-1] if suffixes else ''), False


def _python_can(p: Path, suffix: str, compressed: bool) -> Iterator[can.Message]:
    n = 0
    expected = None
    try:
        if suffix == '.blf':
            reader = can.BLFReader(gzip.open(p, 'rb') if compressed else str(p))
            expected = int(reader.object_count)
        elif suffix == '.mf4':
            reader = can.MF4Reader(gzip.open(p, 'rb') if compressed else str(p))
        elif suffix == '.db':
            if compressed:
                raise ConfigError(f'{p}: a compressed SQLite log cannot be read; gunzip it')
            reader = can.SqliteReader(str(p))
        else:
            cls = {'.asc': can.ASCReader, '.csv': can.CSVReader, '.trc': can.TRCReader}[suffix]
            reader = cls(_BoundedText(p, compressed))
        with reader:
            for msg in reader:
                n += 1
                if msg.arbitration_id > CAN_EFF_MASK or (
                        not msg.is_extended_id and msg.arbitration_id > 0x7FF
                        and not msg.is_error_frame):
                    kind = 'an extended' if msg.is_extended_id else 'a standard'
                    raise ConfigError(f'{p}: frame {n}: CAN id 0x{msg.arbitration_id:X} does '
                                      f'not fit {kind} id')
                yield msg
    except ConfigError:
        raise
    except Exception as e:  # python-can readers raise many types on bad files
        raise ConfigError(f'{p}: cannot read as a {p.suffix} CAN log (after {n} frames): '
                          f'{type(e).__name__}: {str(e)[:200]}') from e
    if expected is not None and n < expected:
        raise TruncatedLogError(f'{p}: the BLF header counts {expected} objects, but only {n} '
                                f'frames could be read (the file is cut short?)', n, expected)


def read_log(path: str | os.PathLike) -> Iterator[can.Message]:
    """Yield the frames of a CAN log file in file order (formats: module docstring).

    :raises ConfigError: missing file, a line in no known format or with bad data (naming
        ``file:line``), an over-long line, a frame id that does not fit.
    :raises TruncatedLogError: a BLF with fewer frames than its header counts (raised after
        the frames that could be read were yielded).
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f'no such CAN log file: {p}')
    suffix, compressed = _format(p)
    if suffix in PYTHON_CAN_FORMATS:
        yield from _python_can(p, suffix, compressed)
        return
    with _BoundedText(p, compressed) as f:
        n = 0
        while True:
            try:
                line = f._f.readline(MAX_LINE + 1)
            except (OSError, EOFError, UnicodeDecodeError, zlib.error) as e:  # a broken .gz
                raise ConfigError(f'{p}:{n + 1}: cannot read: {e}') from e
            if not line:
                break
            n += 1
            if len(line) > MAX_LINE:
                raise ConfigError(f'{p}:{n}: line longer than {MAX_LINE} characters; not a '
                                  f'candump line')
            s = line.strip()
            if not s or s.startswith('#'):
                continue
            try:
                m = _L.match(s)
                if m:
                    yield _from_l(m)
                    continue
                m = _SCREEN.match(line.rstrip('\n'))
                if m:
                    yield _from_screen(m)
                    continue
            except _LineError as e:
                raise ConfigError(f'{p}:{n}: {e}: {s[:80]!r}') from None
            raise ConfigError(f'{p}:{n}: not a candump line (expected "(TIME) IFACE ID#DATA" '
                              f'as written by candump -L, or candump -ta output): {s[:80]!r}')


def write_candump_log(frames: Iterable[can.Message], path: str | os.PathLike,
                      channel: str = 'can0') -> int:
    """Write frames in ``candump -L`` format (what canplayer replays); return how many."""
    n = 0
    with open(path, 'w') as f:
        for m in frames:
            cid = m.arbitration_id | (CAN_ERR_FLAG if m.is_error_frame else 0)
            ident = f'{cid:08X}' if (m.is_extended_id or m.is_error_frame) else f'{cid:03X}'
            if m.is_fd:
                flags = (1 if m.bitrate_switch else 0) | (2 if m.error_state_indicator else 0)
                sep = f'##{flags:X}'
            else:
                sep = '#'
            f.write(f'({m.timestamp:.6f}) {channel} {ident}{sep}{bytes(m.data).hex().upper()}\n')
            n += 1
    return n


@dataclass
class DecodeResult:
    """Result of decoding a log: states, keypad events and the decoder's counters.

    :param ids: frames per ``(CAN id, extended)`` in the log (error frames not counted).
    :param lengths: the data lengths seen per ``(CAN id, extended)``.
    :param first_s: the earliest frame time stamp (NaN for an empty log).
    :param last_s: the latest frame time stamp.
    :param steps_back: frames stamped earlier than the frame before them.
    :param largest_step_back_s: the largest such step back [s].
    """

    states: list[DecodedState]
    keypad: list[KeypadEvent]
    decoder: BusDecoder
    ids: Counter = field(default_factory=Counter)
    lengths: dict = field(default_factory=dict)
    first_s: float = math.nan
    last_s: float = math.nan
    steps_back: int = 0
    largest_step_back_s: float = 0.0

    def consistency(self) -> dict[str, float]:
        """Sign check of the mapping: a_y against speed * yaw rate while turning.

        In a turn ``a_y ~= v r`` for any car, so the least-squares slope ``k`` of
        ``a_y = k v r`` is close to +1; a negative slope means a sign in the mapping (a_y or
        the yaw rate) is wrong.  NaN when the log has too little turning (|v r| > 0.3 m/s^2).

        :returns: ``{'slope': k, 'same_sign': fraction of samples with equal signs,
            'samples': n}``.
        """
        ay = np.array([s.values['ay_mps2'] for s in self.states])
        vr = np.array([s.values['speed_mps'] * s.values['yaw_rate_radps'] for s in self.states])
        ok = np.isfinite(ay) & np.isfinite(vr) & (np.abs(vr) > 0.3)
        n = int(ok.sum())
        if n < 10:
            return {'slope': math.nan, 'same_sign': math.nan, 'samples': float(n)}
        slope = float(np.sum(ay[ok] * vr[ok]) / np.sum(vr[ok] ** 2))
        same = float(np.mean(np.sign(ay[ok]) == np.sign(vr[ok])))
        return {'slope': slope, 'same_sign': same, 'samples': float(n)}


def decode_frames(frames: Iterable[can.Message], mapping: VehicleMapping) -> DecodeResult:
    """Decode frames offline with the bridge's own checks; timeouts run on the log's clock.

    The log may hold the suite's own frames (a test-track log): valid ones on the suite's ids
    are not foreign senders here (:class:`BusDecoder` ``own_frames_expected``).
    """
    dec = BusDecoder(mapping, own_frames_expected=True)
    out_ = DecodeResult(states=[], keypad=[], decoder=dec)
    first = True
    prev = -math.inf
    for m in frames:
        t = m.timestamp
        if first:
            dec.reset_timeouts(t)
            first = False
            out_.first_s = out_.last_s = t
        out_.first_s, out_.last_s = min(out_.first_s, t), max(out_.last_s, t)
        if t < prev:
            out_.steps_back += 1
            out_.largest_step_back_s = max(out_.largest_step_back_s, prev - t)
        prev = t
        if not m.is_error_frame:
            key = (m.arbitration_id, bool(m.is_extended_id))
            out_.ids[key] += 1
            out_.lengths.setdefault(key, set()).add(len(m.data))
        out = dec.feed(m.arbitration_id, m.data, t, is_error_frame=m.is_error_frame,
                       rx_time=t, is_extended=bool(m.is_extended_id))
        dec.check_timeouts(t)
        if isinstance(out, DecodedState):
            out_.states.append(out)
        elif isinstance(out, KeypadEvent):
            out_.keypad.append(out)
    return out_


CSV_COLUMNS = ['stamp_s', 'sequence', *FIELDS, 'has_pose']


def write_states_csv(states: Iterable[DecodedState], path: str | os.PathLike) -> int:
    """Write vehicle states as CSV (``CSV_COLUMNS``; NaN as empty); return the row count.

    Written to a temporary file beside ``path`` and renamed, so a failure never leaves half a
    file (nor touches an existing one).
    """
    n = 0
    dst = Path(path)
    tmp = dst.with_name(f'.{dst.name}.{os.getpid()}.tmp')
    try:
        n = _write_csv(states, tmp)
        os.replace(tmp, dst)
    finally:
        if tmp.exists():
            tmp.unlink()
    return n


def _write_csv(states: Iterable[DecodedState], path: Path) -> int:
    n = 0
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for s in states:
            row = [f'{s.stamp_s:.6f}', s.sequence]
            row += ['' if not math.isfinite(s.values[k]) else f'{s.values[k]:.6g}'
                    for k in FIELDS]
            row.append(int(s.has_pose))
            w.writerow(row)
            n += 1
    return n
