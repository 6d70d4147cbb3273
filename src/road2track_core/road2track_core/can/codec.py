"""DBC-driven frame codec with alive-counter + CRC protection (cantools underneath).

:class:`Codec` wraps a cantools database and knows, per message, where its alive counter and CRC
live (:class:`Protection`).  :meth:`Codec.encode` fills both in; :meth:`Codec.decode` checks the
DLC, the checksum and the DBC range of the signals whose range is enforced before anything is
used, raising :class:`FrameError` with a ``kind`` the bridge counts.  Unknown and duplicate CAN
ids are errors, never silently overwritten (cantools itself only logs a warning for a duplicate
id); a standard and an extended id of the same number are different messages.

DBC ranges are enforced where they are real: on every signal of the suite's own DBC, and on a
production DBC only for the signals a mapping asks for.  A *placeholder* range — ``[0|0]``,
``min == max``, or one the signal's scaling cannot even represent (``[0|65535]`` on a 10-bit
signal with factor 0.244) — never rejects a frame (:func:`real_range`).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
import importlib.resources
import math
import os
from pathlib import Path
import re
from typing import Any

import cantools
import cantools.database
from cantools.database import conversion as _conversion

from road2track_core.can.crc import ALGORITHMS, ALIASES, CHECKSUMS, FORD_CHECKSUMS, frame_checksum
from road2track_core.can.errors import CanConfigError, FrameError, UnknownFrameError
from road2track_core.text import file_value

#: The suite's own DBC, bundled in ``road2track_core/data``.
SUITE_DBC = 'road2track.dbc'
#: largest DBC file read [bytes] (opendbc's largest is about 1 MB)
MAX_DBC_BYTES = 32 * 1024 * 1024
_COMMENT = re.compile(r'^CM_ [^"\n]*"(?:[^"\\]|\\.)*"\s*;', re.M)
#: DBCs opendbc generates from templates (``opendbc:NAME_generated.dbc``): path -> text
_GENERATED: dict[Path, str] = {}


def data_path(name: str) -> Path:
    """Return the path of a file bundled in ``road2track_core/data`` (the suite's DBC).

    :raises CanConfigError: no such bundled file.
    """
    path = Path(str(importlib.resources.files('road2track_core') / 'data' / name))
    if not path.is_file():
        raise CanConfigError(f'no bundled data file {name!r} in {path.parent}')
    return path


def resolve_dbc(spec: str | os.PathLike, base_dir: str | os.PathLike | None = None) -> Path:
    """Return the DBC file named by ``spec``.

    ``spec`` is a path (absolute, or relative to ``base_dir`` / the working directory), the name
    of a DBC bundled with this package (``road2track.dbc``), or ``opendbc:NAME.dbc`` for a DBC
    of the installed ``opendbc`` package (e.g. ``opendbc:vw_mqb.dbc``).

    :raises CanConfigError: the file cannot be found.
    """
    text = str(spec)
    if text.startswith('opendbc:'):
        name = text.split(':', 1)[1]
        try:
            root = Path(str(importlib.resources.files('opendbc') / 'dbc'))
        except ModuleNotFoundError as e:
            raise CanConfigError(f'DBC {text!r}: the opendbc package is not installed') from e
        path = root / name
        if not path.is_file():
            if path in _GENERATED:
                return path
            generated = _opendbc_generated(name)
            if generated is None:
                raise CanConfigError(f'DBC {text!r}: no {name} in {root} (nor a DBC opendbc '
                                  f'generates from its templates)')
            _GENERATED[path] = generated
        return path
    path = Path(text).expanduser()
    candidates = [path] if path.is_absolute() else (
        ([Path(base_dir) / path] if base_dir else []) + [path])
    for c in candidates:
        if c.is_file():
            return c
    try:
        return data_path(text)
    except CanConfigError:
        pass
    raise CanConfigError(f'DBC {text!r}: not found (looked in {[str(c) for c in candidates]} and '
                      f'the bundled data folder)')


def _opendbc_generated(name: str) -> str | None:
    """Return the text of a DBC opendbc generates in memory (``*_generated.dbc``), or None."""
    stem = name[:-4] if name.endswith('.dbc') else name
    if not stem.endswith('_generated'):
        return None
    try:
        import opendbc
        return opendbc.get_generated_dbcs().get(stem)
    except Exception:  # an opendbc without the generator (or a broken template)
        return None


def is_suite_dbc(path: str | os.PathLike) -> bool:
    """True if ``path`` is the suite's own bundled DBC (whose ranges are all enforced)."""
    try:
        return Path(path).resolve() == data_path(SUITE_DBC).resolve()
    except (CanConfigError, OSError):
        return False


def load_database(path: str | os.PathLike) -> cantools.database.can.Database:
    """Load a DBC with cantools; refuse duplicate CAN ids or message names.

    The file's size is checked before it is read (at most :data:`MAX_DBC_BYTES`).

    :raises CanConfigError: unreadable or oversized file, parse error, duplicate id or name.
    """
    p = Path(path)
    try:
        if p in _GENERATED:
            text = _GENERATED[p]
        else:
            size = p.stat().st_size
            if size > MAX_DBC_BYTES:
                raise CanConfigError(f'DBC {p}: {size} bytes is too large for a DBC (at most '
                                  f'{MAX_DBC_BYTES}); expected a DBC text file')
            raw = p.read_bytes()
            if b'\0' in raw:
                raise CanConfigError(f'DBC {p}: contains NUL bytes; expected a DBC text file')
            try:
                text = raw.decode('utf-8')
            except UnicodeDecodeError:
                text = raw.decode('cp1252', errors='replace')  # cantools' fallback encoding
        try:
            db = cantools.database.load_string(text, database_format='dbc', strict=False)
        except cantools.database.UnsupportedDatabaseFormatError:
            # opendbc's parser skips comments cantools refuses (``CM_ SG_ 304 "...";`` with no
            # signal name, in Honda's generated DBCs); comments do not change decoding
            stripped = _COMMENT.sub('', text)
            if stripped == text:
                raise
            db = cantools.database.load_string(stripped, database_format='dbc', strict=False)
    except CanConfigError:
        raise
    except (OSError, cantools.database.UnsupportedDatabaseFormatError) as e:
        raise CanConfigError(f'DBC {path}: cannot load: {e}') from e
    except (ValueError, IndexError, KeyError, TypeError) as e:  # parser errors of odd files
        raise CanConfigError(f'DBC {path}: cannot parse: {e}') from e
    seen: dict[int, str] = {}
    names: set[str] = set()
    for m in db.messages:
        key = m.frame_id | (1 << 31 if m.is_extended_frame else 0)
        if key in seen:
            raise CanConfigError(f'DBC {path}: CAN id 0x{m.frame_id:X} is defined twice '
                              f'({seen[key]} and {m.name}); expected unique ids')
        if m.name in names:
            raise CanConfigError(f'DBC {path}: message name {m.name} is defined twice')
        seen[key] = m.name
        names.add(m.name)
    return db


@dataclass(frozen=True)
class Protection:
    """Where a message's alive counter and checksum are, and how the checksum is computed.

    :param counter_signal: name of the alive-counter signal, or None (no counter).
    :param crc_signal: name of the checksum signal, or None (no checksum).
    :param algorithm: ``crc8_h2f`` (AUTOSAR, also ``autosar_crc8``), ``crc8_j1850`` (SAE
        J1850), a production car's checksum (``toyota``, ``honda``, ``vw_mqb``,
        ``hkg_nibble``, ``hkg_can_fd``, ``ford``; see :mod:`road2track_core.can.crc`) or
        ``none``.
    :param data_ids: E2E data id bytes: () none, (c,) constant, or one per counter value
        (``vw_mqb``: default opendbc's table for the message's id).
    :param max_counter_jump: largest counter step still accepted (steps above 1 count the
        frames in between as lost); a repeat or a larger step is a counter error.  It is at
        most half the counter's range (a 2-bit counter: 2), so a step back is never accepted.
    """

    counter_signal: str | None = 'Counter'
    crc_signal: str | None = 'CRC'
    algorithm: str = 'crc8_h2f'
    data_ids: tuple[int, ...] = ()
    max_counter_jump: int = 3

    def __post_init__(self) -> None:
        algo = ALIASES.get(self.algorithm, self.algorithm)
        object.__setattr__(self, 'algorithm', algo)
        if algo != 'none' and algo not in ALGORITHMS and algo not in CHECKSUMS:
            raise CanConfigError(f'protection.algorithm: expected one of {ALGORITHM_NAMES}, got '
                              f'{self.algorithm!r}')
        if algo != 'none' and not self.crc_signal:
            raise CanConfigError(f'protection: algorithm {algo} needs a crc (checksum) signal')
        ids = tuple(int(i) for i in self.data_ids)
        if any(not 0 <= i <= 255 for i in ids):
            raise CanConfigError(f'protection.data_ids: expected bytes 0..255, got {list(ids)}')
        object.__setattr__(self, 'data_ids', ids)
        if not 1 <= int(self.max_counter_jump) <= 15:
            raise CanConfigError(f'protection.max_counter_jump: expected 1..15, '
                              f'got {self.max_counter_jump!r}')

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, where: str) -> Protection:
        """Build from a mapping-file section.

        Keys: ``counter``, ``crc`` (or ``checksum``: the checksum signal), ``algorithm``,
        ``data_id`` or ``data_ids``, ``max_counter_jump``; or the string ``none`` (neither
        counter nor checksum).

        :raises CanConfigError: an unknown key or a bad value (``where`` names the section).
        """
        if data == 'none':
            return cls(counter_signal=None, crc_signal=None, algorithm='none')
        if data is not None and not isinstance(data, Mapping):
            raise CanConfigError(f'{where}: expected a mapping {{counter: ..., crc: ..., '
                              f'algorithm: ...}}, got {type(data).__name__}')
        d = dict(data or {})
        known = {'counter', 'crc', 'checksum', 'algorithm', 'data_id', 'data_ids',
                 'max_counter_jump'}
        unknown = sorted(str(k) for k in set(d) - known)
        if unknown:
            raise CanConfigError(f'{where}: unknown key(s) {unknown}; expected some of '
                              f'{sorted(known)}')
        if 'crc' in d and 'checksum' in d:
            raise CanConfigError(f'{where}: give the checksum signal as crc or checksum, not both')
        ids = d.get('data_ids', [d['data_id']] if 'data_id' in d else [])
        if not isinstance(ids, (list, tuple)) or any(
                isinstance(i, bool) or not isinstance(i, int) for i in ids):
            raise CanConfigError(f'{where}.data_ids: expected a list of bytes, got '
                              f'{file_value(ids)}')
        counter = d.get('counter', 'Counter')
        crc = d.get('checksum', d.get('crc', 'CRC'))
        algorithm = d.get('algorithm', 'crc8_h2f')
        jump = d.get('max_counter_jump', 3)
        for key, v in (('counter', counter), ('crc', crc)):
            if v is not None and not isinstance(v, str):
                raise CanConfigError(f'{where}.{key}: expected a signal name, got {file_value(v)}')
        if not isinstance(algorithm, str):
            raise CanConfigError(f'{where}.algorithm: expected one of {ALGORITHM_NAMES}, got '
                              f'{file_value(algorithm)}')
        if isinstance(jump, bool) or not isinstance(jump, int):
            raise CanConfigError(f'{where}.max_counter_jump: expected an integer 1..15, got '
                              f'{file_value(jump)}')
        try:
            return cls(counter_signal=counter, crc_signal=crc, algorithm=algorithm,
                       data_ids=tuple(ids), max_counter_jump=jump)
        except CanConfigError as e:
            raise CanConfigError(f'{where}: {e}') from e


#: every protection algorithm name a mapping may give
ALGORITHM_NAMES = sorted([*ALGORITHMS, *CHECKSUMS, *ALIASES, 'none'])


def real_range(sig: Any) -> tuple[float, float] | None:
    """Return the DBC range a signal's value is checked against, or None (no real range).

    None when the DBC gives no range, a placeholder (``min == max``; one beyond what the
    signal's raw bits and scaling can represent, such as ``[0|65535]`` on a scaled 10-bit
    signal), or a range covering every representable value.  Half a raw step of rounding is
    allowed at each end.
    """
    if sig.minimum is None and sig.maximum is None:
        return None
    lo = sig.minimum if sig.minimum is not None else -math.inf
    hi = sig.maximum if sig.maximum is not None else math.inf
    if lo >= hi:
        return None
    n = int(sig.length)
    raw_lo, raw_hi = ((-(2 ** (n - 1)), 2 ** (n - 1) - 1) if sig.is_signed else (0, 2 ** n - 1))
    scale, offset = float(sig.scale), float(sig.offset)
    if getattr(sig, 'is_float', False):
        raw_lo, raw_hi = -math.inf, math.inf
    p = sorted((raw_lo * scale + offset, raw_hi * scale + offset)) if scale else [offset] * 2
    tol = abs(scale) / 2
    if lo < p[0] - tol or hi > p[1] + tol:
        return None                      # not written for this scaling: a placeholder
    if lo <= p[0] + tol and hi >= p[1] - tol:
        return None                      # every representable value is inside
    return lo - tol, hi + tol


@dataclass
class _Spec:
    message: Any                      # cantools Message
    protection: Protection
    counter_bits: int = 0
    crc_byte: int = -1                # the checksum's (first) byte; -1: no checksum
    crc_mask: int = 0                 # the checksum's bits in int.from_bytes(data, 'little')
    ranges: list[tuple[str, float, float]] = field(default_factory=list)
    defaults: dict[str, float] = field(default_factory=dict)
    #: ``data -> {signal: physical value}`` (see :func:`_fast_decoder`)
    unpack: Callable[[bytes], dict[str, float]] | None = None
    #: ``(data, counter) -> the checksum the frame must carry`` (see :meth:`Codec._spec`)
    checksum: Callable[[bytes, int], int] | None = None
    #: ``data -> (signals, counter)``, every check of :meth:`Codec.decode` (:func:`_checker`)
    check: Callable[[bytes], tuple[dict[str, float], int | None]] | None = None
    #: ``{signal: physical value} -> data`` (see :func:`_fast_encoder`)
    pack: Callable[[Mapping[str, float]], bytes] | None = None
    #: every signal with the physical values its raw bits carry (:func:`_representable`)
    representable: tuple[tuple[str, float, float], ...] = ()
    #: the checksum's value shifted by this is its bits in ``int.from_bytes(data, 'little')``
    #: (-1: its bits are not in order there, e.g. a big-endian field across bytes)
    crc_shift: int = -1


#: which signals' DBC ranges a codec enforces: True all, False none, or message -> signals
#: (``'*'`` for every signal of the message)
RangePolicy = bool | Mapping[str, Collection[str]]


class Codec:
    """Encode and check-decode the messages of one DBC.

    :param db: a cantools database (see :func:`load_database`).
    :param protections: message name -> :class:`Protection`; messages not listed have none
        (``default_protection`` applies to every message when given).
    :param enforce_ranges: whose DBC ranges are checked on decode (:data:`RangePolicy`);
        placeholder ranges never are (:func:`real_range`).
    :raises CanConfigError: a protection names a signal the message does not have, or one whose
        layout does not fit the algorithm; data ids of the wrong length.
    """

    def __init__(self, db: cantools.database.can.Database,
                 protections: Mapping[str, Protection] | None = None,
                 default_protection: Protection | None = None,
                 enforce_ranges: RangePolicy = True) -> None:
        self.db = db
        self._by_name: dict[str, _Spec] = {}
        self._by_id: dict[tuple[int, bool], _Spec] = {}
        protections = dict(protections or {})
        names = {m.name for m in db.messages}
        for name in protections:
            if name not in names:
                raise CanConfigError(f'protection for message {name!r}, which the DBC does not '
                                  f'define (it has {sorted(names)[:20]})')
        if not isinstance(enforce_ranges, bool):
            for name in enforce_ranges:
                if name not in names:
                    raise CanConfigError(f'DBC ranges enforced for message {name!r}, which the '
                                      f'DBC does not define')
        none = Protection(counter_signal=None, crc_signal=None, algorithm='none')
        for m in db.messages:
            prot = protections.get(m.name, default_protection or none)
            if isinstance(enforce_ranges, bool):
                enforce: Collection[str] | bool = enforce_ranges
            else:
                enforce = enforce_ranges.get(m.name, ())
            spec = self._spec(m, prot, enforce)
            self._by_name[m.name] = spec
            self._by_id[(m.frame_id, bool(m.is_extended_frame))] = spec

    @staticmethod
    def _spec(m: Any, prot: Protection, enforce: Collection[str] | bool) -> _Spec:
        sigs = {s.name: s for s in m.signals}
        spec = _Spec(message=m, protection=prot)
        if prot.counter_signal:
            s = sigs.get(prot.counter_signal)
            if s is None:
                raise CanConfigError(f'{m.name}: no counter signal {prot.counter_signal!r} '
                                  f'(signals: {sorted(sigs)})')
            if s.scale != 1 or s.offset != 0 or s.is_signed:
                raise CanConfigError(f'{m.name}.{s.name}: a counter must be an unsigned integer '
                                  f'with scale 1, offset 0')
            spec.counter_bits = s.length
            if prot.data_ids and len(prot.data_ids) not in (1, 2 ** s.length):
                raise CanConfigError(f'{m.name}: expected 1 or {2 ** s.length} data ids (one per '
                                  f'counter value), got {len(prot.data_ids)}')
        if prot.crc_signal and prot.algorithm != 'none':
            s = sigs.get(prot.crc_signal)
            if s is None:
                raise CanConfigError(f'{m.name}: no CRC signal {prot.crc_signal!r} '
                                  f'(signals: {sorted(sigs)})')
            if s.scale != 1 or s.offset != 0 or s.is_signed:
                what = ('a CRC must be one whole byte (8 bits, byte-aligned, scale 1)'
                        if prot.algorithm in ALGORITHMS else
                        'a checksum must be an unsigned integer with scale 1, offset 0')
                raise CanConfigError(f'{m.name}.{s.name}: {what}')
            spec.crc_mask = _bit_mask(m, s)
            spec.crc_byte = _check_layout(m, s, spec.crc_mask, prot.algorithm)
            spec.checksum = _checksum_of(prot, m, spec.crc_byte, spec.crc_mask)
            shift = (spec.crc_mask & -spec.crc_mask).bit_length() - 1
            in_one_byte = shift // 8 == (spec.crc_mask.bit_length() - 1) // 8
            if spec.crc_mask == ((1 << s.length) - 1) << shift and (
                    in_one_byte or s.byte_order == 'little_endian'):
                spec.crc_shift = shift
        spec.unpack = _fast_decoder(m)
        spec.pack = _fast_encoder(m)
        spec.representable = tuple((s.name, *_representable(s)) for s in m.signals)
        for s in m.signals:
            if s.name in (prot.crc_signal, prot.counter_signal):
                spec.defaults[s.name] = 0
                continue
            checked = enforce is True or (not isinstance(enforce, bool) and (
                '*' in enforce or s.name in enforce))
            rng = real_range(s)
            if checked and rng is not None:
                spec.ranges.append((s.name, *rng))
            lo, hi = rng if rng is not None else _representable(s)
            spec.defaults[s.name] = min(max(0.0, lo), hi)
        spec.check = _checker(spec)
        return spec

    # -- lookup -----------------------------------------------------------------------------
    def message(self, name_or_id: str | int, is_extended: bool | None = None) -> Any:
        """Return the cantools message for a name or CAN id.

        :param is_extended: for an id: an extended (True) or standard (False) id; None: the
            standard one if the DBC has it, else the extended one.
        :raises UnknownFrameError: the DBC does not define it.
        """
        return self._lookup(name_or_id, is_extended).message

    def _lookup(self, name_or_id: str | int, is_extended: bool | None = None) -> _Spec:
        if isinstance(name_or_id, int):
            spec = self._id_spec(name_or_id, is_extended)
        else:
            spec = self._by_name.get(name_or_id)
        if spec is None:
            what = f'0x{name_or_id:X}' if isinstance(name_or_id, int) else repr(name_or_id)
            raise UnknownFrameError(f'message {what} is not defined in the DBC')
        return spec

    def _id_spec(self, frame_id: int, is_extended: bool | None) -> _Spec | None:
        if is_extended is None:
            return self._by_id.get((frame_id, False)) or self._by_id.get((frame_id, True))
        return self._by_id.get((frame_id, bool(is_extended)))

    def has(self, name_or_id: str | int, is_extended: bool | None = None) -> bool:
        """Return True if the DBC defines this message (``is_extended``: :meth:`message`)."""
        if isinstance(name_or_id, int):
            return self._id_spec(name_or_id, is_extended) is not None
        return name_or_id in self._by_name

    def protection(self, name: str) -> Protection:
        """Return the protection of message ``name``."""
        return self._lookup(name).protection

    def counter_modulo(self, name: str) -> int:
        """Return 2**bits of the message's alive counter (0 if it has none)."""
        bits = self._lookup(name).counter_bits
        return 2 ** bits if bits else 0

    def enforced_ranges(self, name: str) -> dict[str, tuple[float, float]]:
        """Return the signals of ``name`` whose DBC range is checked, with the range."""
        return {sig: (lo, hi) for sig, lo, hi in self._lookup(name).ranges}

    # -- encode -----------------------------------------------------------------------------
    def encode(self, name: str, signals: Mapping[str, float], counter: int = 0) -> bytes:
        """Return the payload of ``name`` with the alive counter and the checksum filled in.

        ``signals`` are physical values; unspecified signals are 0 (or their range limit).

        :raises UnknownFrameError: unknown message.
        :raises CanConfigError: an unknown signal or a value the DBC cannot encode.
        """
        spec = self._lookup(name)
        values = dict(spec.defaults)
        for k, v in signals.items():
            if k not in values:
                raise CanConfigError(f'{name}: no signal {k!r} (signals: {sorted(values)})')
            values[k] = v
        prot = spec.protection
        if prot.counter_signal:
            values[prot.counter_signal] = int(counter) % (2 ** spec.counter_bits)
        for sig, lo, hi in spec.representable:
            v = values[sig]
            if not (isinstance(v, (int, float)) and lo <= float(v) <= hi):
                raise CanConfigError(f'{name}: cannot encode {sig} = {v!r}: the signal carries '
                                  f'{lo:g} .. {hi:g}')
        try:
            data = spec.pack(values)
        except (cantools.database.EncodeError, ValueError, KeyError, TypeError) as e:
            raise CanConfigError(f'{name}: cannot encode {dict(signals)}: {e}') from e
        for sig, lo, hi in spec.ranges:
            if not lo <= float(values[sig]) <= hi:
                raise CanConfigError(f'{name}: cannot encode {sig} = {values[sig]}: outside its '
                                  f'DBC range [{lo:g}, {hi:g}]')
        if spec.checksum is not None:
            cs = spec.checksum(data,
                               int(values[prot.counter_signal]) if prot.counter_signal else 0)
            if spec.crc_shift >= 0:         # the checksum's bits in order: put them in place
                n = len(data)
                data = ((int.from_bytes(data, 'little') & ~spec.crc_mask)
                        | (cs << spec.crc_shift)).to_bytes(n, 'little')
            else:
                values[prot.crc_signal] = cs
                data = spec.pack(values)
        return bytes(data)

    # -- decode -----------------------------------------------------------------------------
    def decode(self, frame_id: int, data: bytes | bytearray, is_extended: bool | None = None
               ) -> tuple[str, dict[str, float], int | None]:
        """Check and decode one received frame.

        :param is_extended: the frame has an extended id (None: see :meth:`message`).
        :returns: ``(message name, {signal: physical value}, alive counter or None)``.
        :raises UnknownFrameError: the DBC does not define ``frame_id``.
        :raises FrameError: wrong DLC (``kind='dlc'``), checksum mismatch (``'crc'``),
            undecodable (``'decode'``) or a signal outside its enforced DBC range
            (``'range'``).
        """
        spec = self._id_spec(frame_id, is_extended)
        if spec is None:
            kind = '' if is_extended is None else ('extended ' if is_extended else 'standard ')
            raise UnknownFrameError(f'message {kind}0x{frame_id:X} is not defined in the DBC')
        values, counter = spec.check(bytes(data))
        return spec.message.name, values, counter

    def frame_checker(self, frame_id: int, is_extended: bool | None = None
                      ) -> Callable[[bytes], tuple[dict[str, float], int | None]]:
        """Return :meth:`decode` for one message as a function of the payload alone.

        For a receiver that looks the message up once (:class:`can_bridge_node.decoder.
        BusDecoder`): ``check(data) -> ({signal: physical value}, alive counter or None)``,
        with the same checks and :class:`FrameError` as :meth:`decode`; ``data`` must be
        ``bytes``.

        :raises UnknownFrameError: the DBC does not define ``frame_id``.
        """
        return self._lookup(frame_id, is_extended).check


def _checker(spec: _Spec) -> Callable[[bytes], tuple[dict[str, float], int | None]]:
    """Return ``data -> (signals, counter)`` of one message: every check of :meth:`Codec.decode`.

    Everything a frame of this message needs is bound once here (called per received frame).
    """
    m, prot = spec.message, spec.protection
    name, length, frame_id, algo = m.name, m.length, m.frame_id, prot.algorithm
    unpack, checksum, ranges = spec.unpack, spec.checksum, tuple(spec.ranges)
    counter_signal, crc_signal = prot.counter_signal, prot.crc_signal

    def check(data: bytes) -> tuple[dict[str, float], int | None]:
        if len(data) != length:
            raise FrameError('dlc', f'{name} (0x{frame_id:X}): expected {length} data bytes, '
                                    f'got {len(data)}')
        try:
            values = unpack(data)
        except Exception as e:  # cantools / bitstruct raise several types for bad payloads
            raise FrameError('decode', f'{name}: cannot decode {data.hex()}: {e}') from e
        counter = int(values[counter_signal]) if counter_signal else None
        if checksum is not None:
            want = checksum(data, counter or 0)
            got = int(values[crc_signal])
            if got != want:
                raise FrameError('crc', f'{name} (0x{frame_id:X}): checksum 0x{got:02X}, '
                                        f'expected 0x{want:02X} ({algo})')
        for sig, lo, hi in ranges:
            v = values[sig]
            if not lo <= v <= hi:
                raise FrameError('range', f'{name}.{sig} = {v} is outside its DBC range '
                                          f'[{lo:g}, {hi:g}]')
        return values, counter

    return check


def _fast_decoder(m: Any) -> Callable[[bytes], dict[str, float]]:
    """Return ``data -> {signal: physical value}`` for one message, as cantools decodes it.

    ``m.decode(data, decode_choices=False, scaling=True)`` re-derives per call what a message
    never changes (choices, conversions, truncation handling); about half of a frame's decode
    time.  For a plain message (not multiplexed, not a container) this unpacks with the
    message's compiled bit layouts (cantools' own ``bitstruct`` formats) and applies each
    signal's scale and offset, precomputed; the test suite checks it against ``m.decode`` on
    every message of several DBCs.  Other messages use ``m.decode``.
    """
    def slow(data: bytes) -> dict[str, float]:
        return m.decode(data, decode_choices=False, scaling=True)

    codecs = getattr(m, '_codecs', None)
    if m.is_container or not isinstance(codecs, dict) or codecs.get('multiplexers') \
            or 'formats' not in codecs:
        return slow
    scaled = []
    for s in codecs['signals']:
        conv = getattr(s.conversion, '_conversion', s.conversion)  # named: its numeric part
        if type(conv) is _conversion.IdentityConversion:
            continue
        if type(conv) not in (_conversion.LinearConversion,
                              _conversion.LinearIntegerConversion):
            return slow
        scaled.append((s.name, conv.scale, conv.offset))
    big = codecs['formats'].big_endian.unpack
    little = codecs['formats'].little_endian.unpack
    scaled_t = tuple(scaled)

    def fast(data: bytes) -> dict[str, float]:
        values = big(data)
        values.update(little(data[::-1]))
        for name, scale, offset in scaled_t:
            values[name] = values[name] * scale + offset
        return values

    return fast


def _fast_encoder(m: Any) -> Callable[[Mapping[str, float]], bytes]:
    """Return ``{signal: physical value} -> data`` for one message, as cantools encodes it.

    ``m.encode(values, scaling=True, padding=False, strict=False)`` with the per-call handling
    of containers and multiplexers left out for a plain message: cantools' own
    ``encode_data`` on the message's compiled layouts.  Checked against ``m.encode`` in the
    tests; other messages use ``m.encode``.
    """
    def slow(values: Mapping[str, float]) -> bytes:
        return bytes(m.encode(values, scaling=True, padding=False, strict=False))

    codecs = getattr(m, '_codecs', None)
    if m.is_container or not isinstance(codecs, dict) or codecs.get('multiplexers') \
            or 'formats' not in codecs or 'signals' not in codecs:
        return slow
    from cantools.database.utils import encode_data

    signals, formats, length = codecs['signals'], codecs['formats'], m.length

    def fast(values: Mapping[str, float]) -> bytes:
        return encode_data(values, signals, formats, True).to_bytes(length, 'big')

    return fast


def _checksum_of(prot: Protection, m: Any, crc_byte: int, crc_mask: int
                 ) -> Callable[[bytes, int], int]:
    """Return ``(data, counter) -> checksum`` for one message (:func:`frame_checksum` bound)."""
    algo, fid, ids, ext = prot.algorithm, m.frame_id, prot.data_ids, bool(m.is_extended_frame)
    if algo in ALGORITHMS:
        table, init, xor_out = ALGORITHMS[algo]
        n_ids = len(ids)

        def crc8(data: bytes, counter: int) -> int:
            crc = init
            for i, b in enumerate(data):
                if i != crc_byte:
                    crc = table[crc ^ b]
            if n_ids:
                crc = table[crc ^ ids[counter % n_ids]]
            return crc ^ xor_out
        return crc8
    return lambda data, counter: frame_checksum(algo, fid, data, counter, ids, crc_byte,
                                                crc_mask, ext)


def _representable(sig: Any) -> tuple[float, float]:
    """The physical values a signal's raw bits can carry (half a raw step added each end)."""
    if getattr(sig, 'is_float', False):
        return -math.inf, math.inf
    n = int(sig.length)
    raw_lo, raw_hi = ((-(2 ** (n - 1)), 2 ** (n - 1) - 1) if sig.is_signed else (0, 2 ** n - 1))
    a, b = sorted((raw_lo * sig.scale + sig.offset, raw_hi * sig.scale + sig.offset))
    tol = abs(sig.scale) / 2
    return a - tol, b + tol


def _bit_mask(m: Any, sig: Any) -> int:
    """The bits of ``sig`` in ``int.from_bytes(data, 'little')`` (via cantools' layout)."""
    raw = {s.name: 0 for s in m.signals}
    raw[sig.name] = 2 ** sig.length - 1
    try:
        data = m.encode(raw, scaling=False, padding=False, strict=False)
    except Exception as e:  # multiplexed messages and odd layouts
        raise CanConfigError(f'{m.name}: cannot locate the checksum signal {sig.name}: {e}') from e
    return int.from_bytes(data, 'little')


def _check_layout(m: Any, sig: Any, mask: int, algorithm: str) -> int:
    """Check the checksum signal fits ``algorithm``; return its (first) byte index."""
    n = m.length
    first = (mask & -mask).bit_length() - 1
    byte = first // 8
    whole_byte = sig.length == 8 and mask == 0xFF << (8 * byte)
    need = {
        'toyota': (whole_byte and byte == n - 1, 'the whole last byte'),
        'honda': (mask == 0x0F << (8 * (n - 1)), 'the low nibble of the last byte'),
        'vw_mqb': (whole_byte and byte == 0, 'the whole byte 0'),
        'hkg_nibble': (sig.length == 4, '4 bits'),
        'hkg_can_fd': (mask == 0xFFFF, 'bytes 0 and 1 (16 bits)'),
        'ford': _ford_layout(m, whole_byte, byte),
    }
    if algorithm in need:
        ok, what = need[algorithm]
        if not ok:
            raise CanConfigError(f'{m.name}.{sig.name}: a {algorithm} checksum must be {what}')
    elif not whole_byte:
        raise CanConfigError(f'{m.name}.{sig.name}: a CRC must be one whole byte (8 bits, '
                          f'byte-aligned, scale 1)')
    return byte


def _ford_layout(m: Any, whole_byte: bool, byte: int) -> tuple[bool, str]:
    """Whether a message's checksum fits the ``ford`` algorithm, and what it must be."""
    known = FORD_CHECKSUMS.get(m.frame_id)
    if known is None or m.is_extended_frame:
        ids = ', '.join(f'{n} (0x{i:X})' for i, (_, n, _) in sorted(FORD_CHECKSUMS.items()))
        return False, f'on one of the messages opendbc defines it for: {ids}'
    return whole_byte and byte == known[0], f'the whole byte {known[0]}'


def suite_codec() -> Codec:
    """Return the codec of the suite's own DBC (every DBC range enforced).

    Every message: alive counter at bit 8, CRC8H2F in byte 0 with the low byte of the CAN id
    as the constant data id.
    """
    db = load_database(data_path(SUITE_DBC))
    prots = {m.name: Protection(data_ids=(m.frame_id & 0xFF,)) for m in db.messages}
    return Codec(db, prots, enforce_ranges=True)
