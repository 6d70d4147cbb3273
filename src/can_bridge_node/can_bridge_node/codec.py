"""DBC-driven frame codec with alive-counter + CRC protection (cantools underneath).

:class:`Codec` wraps a cantools database and knows, per message, where its alive counter and CRC
live (:class:`Protection`).  :meth:`Codec.encode` fills both in; :meth:`Codec.decode` checks the
DLC, the CRC and every signal's DBC range before anything is used, raising :class:`FrameError`
with a ``kind`` the bridge counts.  Unknown and duplicate CAN ids are errors, never silently
overwritten (cantools itself only logs a warning for a duplicate id).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import importlib.resources
import math
import os
from pathlib import Path
from typing import Any

import cantools
import cantools.database

from can_bridge_node.crc import ALGORITHMS, frame_crc
from can_bridge_node.errors import ConfigError, FrameError, UnknownFrameError

#: The suite's own DBC, bundled in ``can_bridge_node/data``.
SUITE_DBC = 'road2track.dbc'


def data_path(name: str) -> Path:
    """Return the path of a file bundled in ``can_bridge_node/data``.

    :raises ConfigError: no such bundled file.
    """
    path = Path(str(importlib.resources.files('can_bridge_node') / 'data' / name))
    if not path.is_file():
        raise ConfigError(f'no bundled data file {name!r} in {path.parent}')
    return path


def resolve_dbc(spec: str | os.PathLike, base_dir: str | os.PathLike | None = None) -> Path:
    """Return the DBC file named by ``spec``.

    ``spec`` is a path (absolute, or relative to ``base_dir`` / the working directory), the name
    of a DBC bundled with this package (``road2track.dbc``), or ``opendbc:NAME.dbc`` for a DBC
    of the installed ``opendbc`` package (e.g. ``opendbc:vw_mqb.dbc``).

    :raises ConfigError: the file cannot be found.
    """
    text = str(spec)
    if text.startswith('opendbc:'):
        name = text.split(':', 1)[1]
        try:
            root = Path(str(importlib.resources.files('opendbc') / 'dbc'))
        except ModuleNotFoundError as e:
            raise ConfigError(f'DBC {text!r}: the opendbc package is not installed') from e
        path = root / name
        if not path.is_file():
            raise ConfigError(f'DBC {text!r}: no {name} in {root}')
        return path
    path = Path(text).expanduser()
    candidates = [path] if path.is_absolute() else (
        ([Path(base_dir) / path] if base_dir else []) + [path])
    for c in candidates:
        if c.is_file():
            return c
    try:
        return data_path(text)
    except ConfigError:
        pass
    raise ConfigError(f'DBC {text!r}: not found (looked in {[str(c) for c in candidates]} and '
                      f'the bundled data folder)')


def load_database(path: str | os.PathLike) -> cantools.database.can.Database:
    """Load a DBC with cantools; refuse duplicate CAN ids or message names.

    :raises ConfigError: unreadable file, parse error, duplicate id or name.
    """
    try:
        db = cantools.database.load_file(str(path), database_format='dbc', strict=False)
    except (OSError, cantools.database.UnsupportedDatabaseFormatError) as e:
        raise ConfigError(f'DBC {path}: cannot load: {e}') from e
    seen: dict[int, str] = {}
    names: set[str] = set()
    for m in db.messages:
        key = m.frame_id | (1 << 31 if m.is_extended_frame else 0)
        if key in seen:
            raise ConfigError(f'DBC {path}: CAN id 0x{m.frame_id:X} is defined twice '
                              f'({seen[key]} and {m.name}); expected unique ids')
        if m.name in names:
            raise ConfigError(f'DBC {path}: message name {m.name} is defined twice')
        seen[key] = m.name
        names.add(m.name)
    return db


@dataclass(frozen=True)
class Protection:
    """Where a message's alive counter and CRC are, and how the CRC is computed.

    :param counter_signal: name of the alive-counter signal, or None (no counter).
    :param crc_signal: name of the CRC signal (one whole byte), or None (no CRC).
    :param algorithm: ``crc8_h2f`` (AUTOSAR), ``crc8_j1850`` (SAE J1850) or ``none``.
    :param data_ids: E2E data id bytes: () none, (c,) constant, or one per counter value.
    :param max_counter_jump: largest counter step still accepted (steps above 1 count the
        frames in between as lost); a repeat or a larger step is a counter error.
    """

    counter_signal: str | None = 'Counter'
    crc_signal: str | None = 'CRC'
    algorithm: str = 'crc8_h2f'
    data_ids: tuple[int, ...] = ()
    max_counter_jump: int = 3

    def __post_init__(self) -> None:
        if self.algorithm != 'none' and self.algorithm not in ALGORITHMS:
            raise ConfigError(f'protection.algorithm: expected one of '
                              f'{sorted(ALGORITHMS) + ["none"]}, got {self.algorithm!r}')
        if self.algorithm != 'none' and not self.crc_signal:
            raise ConfigError(f'protection: algorithm {self.algorithm} needs a crc signal')
        ids = tuple(int(i) for i in self.data_ids)
        if any(not 0 <= i <= 255 for i in ids):
            raise ConfigError(f'protection.data_ids: expected bytes 0..255, got {list(ids)}')
        object.__setattr__(self, 'data_ids', ids)
        if not 1 <= int(self.max_counter_jump) <= 15:
            raise ConfigError(f'protection.max_counter_jump: expected 1..15, '
                              f'got {self.max_counter_jump!r}')

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, where: str) -> Protection:
        """Build from a mapping-file section.

        Keys: ``counter``, ``crc``, ``algorithm``, ``data_id`` or ``data_ids``,
        ``max_counter_jump``.

        :raises ConfigError: an unknown key or a bad value (``where`` names the section).
        """
        d = dict(data or {})
        known = {'counter', 'crc', 'algorithm', 'data_id', 'data_ids', 'max_counter_jump'}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f'{where}: unknown key(s) {unknown}; expected some of '
                              f'{sorted(known)}')
        ids = d.get('data_ids', [d['data_id']] if 'data_id' in d else [])
        if not isinstance(ids, (list, tuple)):
            raise ConfigError(f'{where}.data_ids: expected a list of bytes, got {ids!r}')
        try:
            return cls(counter_signal=d.get('counter', 'Counter'), crc_signal=d.get('crc', 'CRC'),
                       algorithm=str(d.get('algorithm', 'crc8_h2f')), data_ids=tuple(ids),
                       max_counter_jump=int(d.get('max_counter_jump', 3)))
        except ConfigError as e:
            raise ConfigError(f'{where}: {e}') from e


@dataclass
class _Spec:
    message: Any                      # cantools Message
    protection: Protection
    counter_bits: int = 0
    crc_byte: int = -1
    ranges: list[tuple[str, float, float]] = field(default_factory=list)
    defaults: dict[str, float] = field(default_factory=dict)


class Codec:
    """Encode and check-decode the messages of one DBC.

    :param db: a cantools database (see :func:`load_database`).
    :param protections: message name -> :class:`Protection`; messages not listed have none
        (``default_protection`` applies to every message when given).
    :raises ConfigError: a protection names a signal the message does not have, or one that
        is not a whole byte (CRC) / unscaled integer (counter); data ids of the wrong length.
    """

    def __init__(self, db: cantools.database.can.Database,
                 protections: Mapping[str, Protection] | None = None,
                 default_protection: Protection | None = None) -> None:
        self.db = db
        self._by_name: dict[str, _Spec] = {}
        self._by_id: dict[int, _Spec] = {}
        protections = dict(protections or {})
        names = {m.name for m in db.messages}
        for name in protections:
            if name not in names:
                raise ConfigError(f'protection for message {name!r}, which the DBC does not '
                                  f'define (it has {sorted(names)[:20]})')
        none = Protection(counter_signal=None, crc_signal=None, algorithm='none')
        for m in db.messages:
            prot = protections.get(m.name, default_protection or none)
            spec = self._spec(m, prot)
            self._by_name[m.name] = spec
            self._by_id[m.frame_id] = spec

    @staticmethod
    def _spec(m: Any, prot: Protection) -> _Spec:
        sigs = {s.name: s for s in m.signals}
        spec = _Spec(message=m, protection=prot)
        if prot.counter_signal:
            s = sigs.get(prot.counter_signal)
            if s is None:
                raise ConfigError(f'{m.name}: no counter signal {prot.counter_signal!r} '
                                  f'(signals: {sorted(sigs)})')
            if s.scale != 1 or s.offset != 0 or s.is_signed:
                raise ConfigError(f'{m.name}.{s.name}: a counter must be an unsigned integer '
                                  f'with scale 1, offset 0')
            spec.counter_bits = s.length
            if prot.data_ids and len(prot.data_ids) not in (1, 2 ** s.length):
                raise ConfigError(f'{m.name}: expected 1 or {2 ** s.length} data ids (one per '
                                  f'counter value), got {len(prot.data_ids)}')
        if prot.crc_signal and prot.algorithm != 'none':
            s = sigs.get(prot.crc_signal)
            if s is None:
                raise ConfigError(f'{m.name}: no CRC signal {prot.crc_signal!r} '
                                  f'(signals: {sorted(sigs)})')
            aligned = s.start % 8 == (7 if s.byte_order == 'big_endian' else 0)
            if s.length != 8 or not aligned or s.scale != 1 or s.offset != 0:
                raise ConfigError(f'{m.name}.{s.name}: a CRC must be one whole byte '
                                  f'(8 bits, byte-aligned, scale 1)')
            spec.crc_byte = s.start // 8
        for s in m.signals:
            if s.name in (prot.crc_signal, prot.counter_signal):
                spec.defaults[s.name] = 0
                continue
            lo = s.minimum if s.minimum is not None else -math.inf
            hi = s.maximum if s.maximum is not None else math.inf
            if s.minimum is not None or s.maximum is not None:
                # allow half a raw step of rounding at each end
                tol = abs(s.scale) / 2
                spec.ranges.append((s.name, lo - tol, hi + tol))
            spec.defaults[s.name] = min(max(0.0, lo), hi) if math.isfinite(lo) or \
                math.isfinite(hi) else 0.0
        return spec

    # -- lookup -----------------------------------------------------------------------------
    def message(self, name_or_id: str | int) -> Any:
        """Return the cantools message for a name or CAN id.

        :raises UnknownFrameError: the DBC does not define it.
        """
        return self._lookup(name_or_id).message

    def _lookup(self, name_or_id: str | int) -> _Spec:
        spec = (self._by_id.get(name_or_id) if isinstance(name_or_id, int)
                else self._by_name.get(name_or_id))
        if spec is None:
            what = f'0x{name_or_id:X}' if isinstance(name_or_id, int) else repr(name_or_id)
            raise UnknownFrameError(f'message {what} is not defined in the DBC')
        return spec

    def has(self, name_or_id: str | int) -> bool:
        """Return True if the DBC defines this message."""
        if isinstance(name_or_id, int):
            return name_or_id in self._by_id
        return name_or_id in self._by_name

    def protection(self, name: str) -> Protection:
        """Return the protection of message ``name``."""
        return self._lookup(name).protection

    def counter_modulo(self, name: str) -> int:
        """Return 2**bits of the message's alive counter (0 if it has none)."""
        bits = self._lookup(name).counter_bits
        return 2 ** bits if bits else 0

    # -- encode -----------------------------------------------------------------------------
    def encode(self, name: str, signals: Mapping[str, float], counter: int = 0) -> bytes:
        """Return the payload of ``name`` with the alive counter and the CRC filled in.

        ``signals`` are physical values; unspecified signals are 0 (or their range limit).

        :raises UnknownFrameError: unknown message.
        :raises ConfigError: an unknown signal or a value outside the DBC range.
        """
        spec = self._lookup(name)
        values = dict(spec.defaults)
        for k, v in signals.items():
            if k not in values:
                raise ConfigError(f'{name}: no signal {k!r} (signals: {sorted(values)})')
            values[k] = v
        prot = spec.protection
        if prot.counter_signal:
            values[prot.counter_signal] = int(counter) % (2 ** spec.counter_bits)
        try:
            data = bytearray(spec.message.encode(values, scaling=True, padding=False,
                                                 strict=True))
        except (cantools.database.EncodeError, ValueError, KeyError) as e:
            raise ConfigError(f'{name}: cannot encode {dict(signals)}: {e}') from e
        if spec.crc_byte >= 0:
            data[spec.crc_byte] = frame_crc(data, spec.crc_byte, values[prot.counter_signal]
                                            if prot.counter_signal else 0, prot.data_ids,
                                            prot.algorithm)
        return bytes(data)

    # -- decode -----------------------------------------------------------------------------
    def decode(self, frame_id: int, data: bytes | bytearray) -> tuple[str, dict[str, float],
                                                                       int | None]:
        """Check and decode one received frame.

        :returns: ``(message name, {signal: physical value}, alive counter or None)``.
        :raises UnknownFrameError: the DBC does not define ``frame_id``.
        :raises FrameError: wrong DLC (``kind='dlc'``), CRC mismatch (``'crc'``), undecodable
            (``'decode'``) or a signal outside its DBC range (``'range'``).
        """
        spec = self._by_id.get(frame_id)
        if spec is None:
            raise UnknownFrameError(f'message 0x{frame_id:X} is not defined in the DBC')
        m = spec.message
        if len(data) != m.length:
            raise FrameError('dlc', f'{m.name} (0x{frame_id:X}): expected {m.length} data '
                                    f'bytes, got {len(data)}')
        try:
            values = m.decode(bytes(data), decode_choices=False, scaling=True)
        except Exception as e:  # cantools raises several types for bad payloads
            raise FrameError('decode', f'{m.name}: cannot decode {bytes(data).hex()}: {e}') \
                from e
        prot = spec.protection
        counter = int(values[prot.counter_signal]) if prot.counter_signal else None
        if spec.crc_byte >= 0:
            want = frame_crc(data, spec.crc_byte, counter or 0, prot.data_ids, prot.algorithm)
            got = data[spec.crc_byte]
            if got != want:
                raise FrameError('crc', f'{m.name} (0x{frame_id:X}): CRC 0x{got:02X}, '
                                        f'expected 0x{want:02X}')
        for sig, lo, hi in spec.ranges:
            v = values[sig]
            if not lo <= v <= hi:
                raise FrameError('range', f'{m.name}.{sig} = {v} is outside its DBC range '
                                          f'[{lo:g}, {hi:g}]')
        return m.name, values, counter


def suite_codec() -> Codec:
    """Return the codec of the suite's own DBC.

    Every message: alive counter at bit 8, CRC8H2F in byte 0 with the low byte of the CAN id
    as the constant data id.
    """
    db = load_database(data_path(SUITE_DBC))
    prots = {m.name: Protection(data_ids=(m.frame_id & 0xFF,)) for m in db.messages}
    return Codec(db, prots)
