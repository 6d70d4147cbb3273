"""CAN log files: read candump / python-can logs, decode them offline into vehicle states.

Formats: ``candump -L`` (``(1700000000.123456) can0 123#11223344``, also python-can's ``.log``),
candump's screen format with absolute time stamps (``candump -ta``:
``(1700000000.123456)  can0  123   [8]  11 22 33 44 55 66 77 88``), and every format
python-can's ``LogReader`` reads by file extension (``.asc``, ``.blf``, ``.csv``, ``.trc``,
``.mf4``).  Error frames (candump flags the CAN id with 0x20000000) are kept as error frames.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
import csv
from dataclasses import dataclass
import math
import os
from pathlib import Path
import re

import can
import numpy as np

from can_bridge_node.decoder import BusDecoder, DecodedState, KeypadEvent
from can_bridge_node.errors import ConfigError
from can_bridge_node.mapping import FIELDS, VehicleMapping

CAN_ERR_FLAG = 0x20000000
_L = re.compile(r'^\((?P<ts>\d+(?:\.\d+)?)\)\s+(?P<ch>\S+)\s+(?P<id>[0-9A-Fa-f]+)'
                r'(?P<sep>##?)(?P<rest>\S*)(?:\s+\S+)?\s*$')
_SCREEN = re.compile(r'^\s*\((?P<ts>\d+(?:\.\d+)?)\)\s+(?P<ch>\S+)\s+(?P<id>[0-9A-Fa-f]+)\s+'
                     r'\[(?P<dlc>\d+)\]\s*(?P<data>(?:[0-9A-Fa-f]{2}\s*)*)$')


def _from_l(m: re.Match) -> can.Message:
    cid = int(m['id'], 16)
    rest = m['rest']
    fd = m['sep'] == '##'
    if fd:
        rest = rest[1:]  # the FD flags nibble
    remote = rest.startswith('R')
    data = b'' if remote else bytes.fromhex(rest)
    ext = len(m['id']) > 3
    err = bool(cid & CAN_ERR_FLAG)
    return can.Message(timestamp=float(m['ts']), arbitration_id=cid & 0x1FFFFFFF,
                       is_extended_id=ext and not err, is_error_frame=err,
                       is_remote_frame=remote, is_fd=fd, data=data, channel=m['ch'],
                       dlc=len(data) if not remote else 0, check=False)


def _from_screen(m: re.Match) -> can.Message:
    cid = int(m['id'], 16)
    data = bytes.fromhex(m['data'].replace(' ', ''))
    err = bool(cid & CAN_ERR_FLAG)
    return can.Message(timestamp=float(m['ts']), arbitration_id=cid & 0x1FFFFFFF,
                       is_extended_id=len(m['id']) > 3 and not err, is_error_frame=err,
                       data=data, channel=m['ch'], dlc=len(data), check=False)


def read_log(path: str | os.PathLike) -> Iterator[can.Message]:
    """Yield the frames of a CAN log file in file order (formats: module docstring).

    :raises ConfigError: missing file, or a line in no known format (with its number).
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f'no such CAN log file: {p}')
    if p.suffix.lower() in ('.asc', '.blf', '.csv', '.trc', '.mf4'):
        try:
            yield from can.LogReader(str(p))
        except Exception as e:  # python-can readers raise many types on bad files
            raise ConfigError(f'{p}: cannot read as a {p.suffix} CAN log: {e}') from e
        return
    with open(p, encoding='utf-8', errors='replace') as f:
        for n, line in enumerate(f, 1):
            s = line.strip()
            if not s or s.startswith('#'):
                continue
            m = _L.match(s)
            if m:
                yield _from_l(m)
                continue
            m = _SCREEN.match(line.rstrip('\n'))
            if m:
                yield _from_screen(m)
                continue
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
            f.write(f'({m.timestamp:.6f}) {channel} {ident}#{bytes(m.data).hex().upper()}\n')
            n += 1
    return n


@dataclass
class DecodeResult:
    """Result of decoding a log: states, keypad events and the decoder's counters."""

    states: list[DecodedState]
    keypad: list[KeypadEvent]
    decoder: BusDecoder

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
    """Decode frames offline with the bridge's own checks; timeouts run on the log's clock."""
    dec = BusDecoder(mapping)
    states, keys = [], []
    first = True
    for m in frames:
        if first:
            dec.reset_timeouts(m.timestamp)
            first = False
        out = dec.feed(m.arbitration_id, m.data, m.timestamp, is_error_frame=m.is_error_frame,
                       rx_time=m.timestamp)
        dec.check_timeouts(m.timestamp)
        if isinstance(out, DecodedState):
            states.append(out)
        elif isinstance(out, KeypadEvent):
            keys.append(out)
    return DecodeResult(states=states, keypad=keys, decoder=dec)


CSV_COLUMNS = ['stamp_s', 'sequence', *FIELDS, 'has_pose']


def write_states_csv(states: Iterable[DecodedState], path: str | os.PathLike) -> int:
    """Write vehicle states as CSV (``CSV_COLUMNS``; NaN as empty); return the row count."""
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
