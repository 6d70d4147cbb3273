"""YAML mapping from DBC signals to the suite's vehicle state (``VehicleState`` fields).

A mapping file names the DBC, the message whose arrival publishes a state (``trigger``), each
message's timing and protection, and for every state field the signal it comes from with its
unit, scale, offset and sign (a constant or a separate sign-bit signal)::

    dbc: opendbc:vw_mqb.dbc
    trigger: ESP_02
    messages:
      ESP_02: {period_s: 0.02, timeout_s: 0.1,
               protection: {counter: COUNTER, crc: CHECKSUM, algorithm: crc8_h2f,
                            data_id: 0xAA}}
    fields:
      yaw_rate_radps: {message: ESP_02, signal: ESP_Gierrate,
                       sign_signal: ESP_VZ_Gierrate, negative_when: 1}

``value = sign * (to_si(unit) * raw_physical * scale + offset)``; ``unit`` defaults to the DBC
signal's unit, and the conversion to the field's SI unit is looked up in :data:`UNITS`.  A field
may name a qualifier signal (``invalid_signal``, ``invalid_when``) that makes it NaN, and a list
of signals (``signal: [WHEEL_SPEED_FL, WHEEL_SPEED_FR, ...]``) whose mean it is.  A required
field the car does not send is given as ``null`` (always NaN, said so by ``can decode``).

**Plausibility** belongs to the state fields, in SI: every field has a range
(:data:`PLAUSIBLE`, e.g. ``|ax| <= 15 m/s^2``, speed 0..70 m/s), overridden per field with
``plausible: [lo, hi]`` (or in a top-level ``plausibility: {field: [lo, hi]}``).  A frame whose
value is outside is counted per field and never becomes a state.  **DBC ranges** are enforced
on the suite's own DBC; on a production DBC only where the mapping asks, with
``enforce_dbc_range: true`` on a field (its signal), a message (all its signals) or the whole
mapping.  Placeholder ranges never reject (:func:`road2track_core.can.codec.real_range`).

Protection algorithms (``protection.algorithm``): ``crc8_h2f`` (``autosar_crc8``),
``crc8_j1850``, ``toyota``, ``honda``, ``vw_mqb``, ``hkg_nibble``, ``hkg_can_fd``, ``ford``,
``none``.

**The suite's own CAN ids** (path follower 0x200-0x211, keypad 0x320): a car DBC with a
message on one of them is refused by the bridge (:func:`check_own_ids`; ``can decode`` reports
it), unless the mapping lists that message under ``absent_messages:`` (the car's bus does not
carry it); a frame on such an id is then a foreign sender, a fault
(:meth:`can_bridge_node.decoder.BusDecoder.take_foreign_fault`).

The file is read with a bounded YAML loader: at most :data:`MAX_MAPPING_BYTES` and
:data:`MAX_YAML_NODES` nodes after expanding aliases (an alias bomb is refused, not built).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
import functools
import importlib.resources
import math
import os
from pathlib import Path
from typing import Any

from can_bridge_node.errors import ConfigError
from road2track_core import Param, check_fields, file_value, yamlio
from road2track_core.can import (
    CanConfigError,
    Codec,
    Protection,
    is_suite_dbc,
    load_database,
    resolve_dbc,
    suite_codec,
)

G0 = 9.80665

#: unit string (as in DBC files or the mapping) -> (quantity, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    'm/s^2': ('accel', 1.0), 'm/s2': ('accel', 1.0), 'm/s²': ('accel', 1.0),
    'Unit_MeterPerSeconSquar': ('accel', 1.0),
    'g': ('accel', G0), 'Unit_ForceOfGravi': ('accel', G0),
    'rad/s': ('rate', 1.0), 'deg/s': ('rate', math.pi / 180), 'Deg/s': ('rate', math.pi / 180),
    'Unit_DegreOfArcPerSecon': ('rate', math.pi / 180),
    'm/s': ('speed', 1.0), 'km/h': ('speed', 1 / 3.6), 'kph': ('speed', 1 / 3.6),
    'Unit_KiloMeterPerHour': ('speed', 1 / 3.6), 'mph': ('speed', 0.44704),
    'rad': ('angle', 1.0), 'deg': ('angle', math.pi / 180), 'Deg': ('angle', math.pi / 180),
    'Unit_DegreOfArc': ('angle', math.pi / 180),
    'm': ('length', 1.0), 'cm': ('length', 0.01), 'mm': ('length', 0.001),
}

#: the unit a production DBC most often means for a quantity (the hint when it gives none)
_LIKELY_UNIT = {'accel': 'm/s^2', 'rate': 'deg/s', 'speed': 'km/h', 'angle': 'deg',
                'length': 'm'}
#: VehicleState field -> the quantity its unit must be
FIELDS: dict[str, str] = {
    'ax_mps2': 'accel', 'ay_mps2': 'accel', 'az_mps2': 'accel',
    'roll_rate_radps': 'rate', 'pitch_rate_radps': 'rate', 'yaw_rate_radps': 'rate',
    'speed_mps': 'speed', 'steering_angle_rad': 'angle',
    'x_m': 'length', 'y_m': 'length', 'heading_rad': 'angle',
}
#: fields that must be mapped for a usable state
REQUIRED = ('ax_mps2', 'ay_mps2', 'yaw_rate_radps', 'speed_mps')
POSE = ('x_m', 'y_m', 'heading_rad')
#: default plausibility range of each VehicleState field, SI (override per field: ``plausible``)
PLAUSIBLE: dict[str, tuple[float, float]] = {
    'ax_mps2': (-15.0, 15.0), 'ay_mps2': (-15.0, 15.0), 'az_mps2': (-30.0, 30.0),
    'roll_rate_radps': (-3.0, 3.0), 'pitch_rate_radps': (-3.0, 3.0),
    'yaw_rate_radps': (-3.0, 3.0), 'speed_mps': (0.0, 70.0),
    'steering_angle_rad': (-1.2, 1.2),          # road-wheel angle (about 70 deg)
    'x_m': (-math.inf, math.inf), 'y_m': (-math.inf, math.inf),
    'heading_rad': (-math.inf, math.inf),
}
#: largest mapping file read [bytes]; most YAML nodes after expanding aliases
MAX_MAPPING_BYTES = 1024 * 1024
MAX_YAML_NODES = 100_000
#: fields that are not VehicleState fields but are read from the bus when mapped
EXTRA_FIELDS: dict[str, str] = {'follow_index': 'count', 'engaged': 'count',
                                'stop_active': 'count', 'follower_fault': 'count'}


@dataclass(frozen=True)
class FieldMap:
    """One state field from one DBC signal.

    :param field: VehicleState field name (or an extra field of :data:`EXTRA_FIELDS`).
    :param message: DBC message name.
    :param signal: DBC signal name.
    :param factor: unit conversion to SI times ``scale`` from the mapping.
    :param offset: added after scaling (SI).
    :param sign: +1 or -1.
    :param sign_signal: signal whose value ``negative_when`` flips the sign.
    :param negative_when: value of ``sign_signal`` meaning negative.
    :param invalid_signal: qualifier signal whose value ``invalid_when`` makes the field NaN.
    :param invalid_when: value of ``invalid_signal`` meaning invalid.
    :param signals: more signals whose mean with ``signal`` is the value (wheel speeds).
    :param plausible: the SI range a value must be in (else the frame is rejected).
    """

    field: str
    message: str
    signal: str
    factor: float = 1.0
    offset: float = 0.0
    sign: float = 1.0
    sign_signal: str | None = None
    negative_when: float = 1.0
    invalid_signal: str | None = None
    invalid_when: float = 1.0
    signals: tuple[str, ...] = ()
    plausible: tuple[float, float] = (-math.inf, math.inf)

    def value(self, signals: Mapping[str, float]) -> float:
        """Return the SI value of this field from a decoded message's signals.

        NaN when the message's qualifier signal ``invalid_signal`` says the value is invalid.
        """
        return self.getter(signals)

    @functools.cached_property
    def getter(self) -> Callable[[Mapping[str, float]], float]:
        """:meth:`value` as a function with every setting bound (called per received frame).

        ``sign * (raw * factor + offset)`` is computed as ``raw * (sign * factor) + sign *
        offset``: the same float, since ``sign`` is +1 or -1.
        """
        name, k, b = self.signal, self.sign * self.factor, self.sign * self.offset
        if (self.invalid_signal is None and self.sign_signal is None and not self.signals):
            return lambda signals: signals[name] * k + b
        invalid, invalid_when = self.invalid_signal, self.invalid_when
        sign_signal, negative_when = self.sign_signal, self.negative_when
        more, n = self.signals, 1 + len(self.signals)

        def get(signals: Mapping[str, float]) -> float:
            if invalid is not None and signals[invalid] == invalid_when:
                return math.nan
            raw = signals[name]
            if more:
                raw = (raw + sum(signals[x] for x in more)) / n
            v = raw * k + b
            if sign_signal is not None and signals[sign_signal] == negative_when:
                v = -v
            return v

        return get

    def is_plausible(self, value: float) -> bool:
        """True if ``value`` is inside :attr:`plausible` (NaN, an invalid value, is)."""
        lo, hi = self.plausible
        return not (value < lo or value > hi)


#: The limits of :class:`MessageTiming` (a mapping file's ``messages.<name>`` keys; no node
#: declares them). The defaults are the loader's for a message whose DBC gives no cycle time
#: (``timeout_s``: 5 x ``period_s``; ``test_mapping.py`` checks it). ``period_s > 0`` and
#: ``timeout_s >= period_s`` are checked by hand.
TIMING_PARAMS = (
    Param('period_s', 0.02, 'Nominal cycle time of the message [s] (> 0; default: the DBC '
          'cycle time).', min_value=0.0, field='period_s'),
    Param('timeout_s', 0.1, 'No accepted frame for this long is a timeout [s] (>= period_s; '
          'default 5 x period_s).', min_value=0.0, field='timeout_s'),
)

_DEFAULT_PERIOD_S = TIMING_PARAMS[0].default
_TIMEOUT_PERIODS = 5


@dataclass(frozen=True)
class MessageTiming:
    """Timing and protection of one received message.

    :param period_s: nominal cycle time [s].
    :param timeout_s: no accepted frame for this long is a timeout [s].
    :param protection: alive counter and CRC layout.
    """

    period_s: float
    timeout_s: float
    protection: Protection

    def __post_init__(self) -> None:
        check_fields(self, TIMING_PARAMS, ConfigError)
        if not self.period_s > 0:
            raise ConfigError(f'period_s: expected > 0 s, got {self.period_s!r}')
        if not self.timeout_s >= self.period_s:
            raise ConfigError(f'timeout_s: expected >= period_s ({self.period_s}), got '
                              f'{self.timeout_s!r}')


@dataclass(frozen=True)
class VehicleMapping:
    """A loaded mapping: codec, trigger message, per-message timing, per-field maps."""

    dbc_path: Path
    codec: Codec
    trigger: str
    messages: dict[str, MessageTiming]
    fields: dict[str, FieldMap]
    keypad: FieldMap | None = None
    source: str = ''
    extra: dict[str, Any] = field(default_factory=dict)
    #: required fields the mapping says the car does not send (``field: null``)
    unavailable: tuple[str, ...] = ()
    #: DBC messages the mapping says this car's bus does not carry (``absent_messages``)
    absent_messages: tuple[str, ...] = ()

    @functools.cached_property
    def has_pose(self) -> bool:
        """True if x, y and heading are all mapped."""
        return all(f in self.fields for f in POSE)


def _num(d: Mapping[str, Any], key: str, default: float, where: str) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f'{where}.{key}: expected a finite number, got {file_value(v)}')
    return float(v)


def _config_errors(fn: Callable[..., VehicleMapping]) -> Callable[..., VehicleMapping]:
    """Report the codec's errors as this package's :class:`ConfigError`.

    :class:`~road2track_core.can.errors.CanConfigError`: a DBC missing or malformed, a bad
    protection section.
    """
    @functools.wraps(fn)
    def checked(*args: Any, **kwargs: Any) -> VehicleMapping:
        try:
            return fn(*args, **kwargs)
        except CanConfigError as e:
            raise ConfigError(str(e)) from e
    return checked


def bundled(name: str) -> Path:
    """Return the path of a mapping bundled in ``can_bridge_node/data``.

    :raises ConfigError: no such bundled file.
    """
    path = Path(str(importlib.resources.files('can_bridge_node') / 'data' / name))
    if not path.is_file():
        raise ConfigError(f'no bundled mapping {name!r} in {path.parent}')
    return path


@_config_errors
def load_mapping(path: str | os.PathLike, dbc: str | os.PathLike | None = None
                 ) -> VehicleMapping:
    """Load and validate a mapping file (bundled name like ``mapping_vw_mqb.yaml`` or a path).

    :param dbc: use this DBC instead of the file's ``dbc`` entry.
    :raises ConfigError: unreadable YAML, unknown keys, signals or messages not in the DBC,
        units that do not fit the field, a required field missing.
    """
    p = Path(path).expanduser()
    if not p.is_file():
        try:
            p = bundled(str(path))
        except ConfigError:
            raise ConfigError(f'mapping {str(path)!r}: no such file (nor a bundled '
                              f'mapping of that name)') from None
    doc = read_yaml(p, f'mapping {p}')
    return mapping_from_dict(doc, where=str(p), base_dir=p.parent, dbc=dbc)


def read_yaml(path: str | os.PathLike, what: str, max_bytes: int = MAX_MAPPING_BYTES,
              max_nodes: int = MAX_YAML_NODES) -> Any:
    """Read one YAML document strictly and boundedly (:mod:`road2track_core.yamlio`).

    The file's size is checked before reading, and the composed node graph is counted with
    aliases expanded before anything is constructed, so an alias bomb (``a: &a [x, x]``,
    ``b: &b [*a, *a]``, ...) costs a bounded amount of time and memory. A key given twice
    (``ax_mps2`` named twice under ``fields``) is refused with its line.

    :raises ConfigError: unreadable, too large, not UTF-8, not YAML, a duplicate key, or too
        many nodes.
    """
    try:
        return yamlio.load_file(path, what, max_bytes=max_bytes, max_nodes=max_nodes)
    except yamlio.YamlError as e:
        raise ConfigError(str(e)) from e


@_config_errors
def mapping_from_dict(doc: Any, where: str = 'mapping', base_dir: str | os.PathLike | None = None,
                      dbc: str | os.PathLike | None = None) -> VehicleMapping:
    """Build a :class:`VehicleMapping` from the parsed YAML document (see the module doc).

    :raises ConfigError: as :func:`load_mapping`.
    """
    _check_top(doc, where)
    dbc_spec = dbc if dbc is not None else doc.get('dbc')
    if not dbc_spec:
        raise ConfigError(f'{where}: no dbc given (key "dbc" or the --dbc option)')
    dbc_path = resolve_dbc(dbc_spec, base_dir)
    db = load_database(dbc_path)
    names = {m.name: m for m in db.messages}
    enforce_all = _bool(doc, 'enforce_dbc_range', False, where)
    plausibility = _plausibility(doc, where)
    #: message -> the signals whose DBC range is enforced ('*': all)
    enforce: dict[str, set[str]] = {}
    timings, prots = _messages(doc['messages'], where, names, dbc_path.name, enforce_all,
                               enforce)
    trigger = doc['trigger']
    if not isinstance(trigger, str) or trigger not in timings:
        raise ConfigError(f'{where}.trigger: {file_value(trigger)} must be one of the listed '
                          f'messages {sorted(timings)} (a message name)')
    fmaps, unavailable = _fields(doc['fields'], where, names, timings, plausibility,
                                 enforce_all, enforce)
    codec = Codec(db, prots, enforce_ranges=True if is_suite_dbc(dbc_path) else enforce)
    missing = [f for f in REQUIRED if f not in fmaps and f not in unavailable]
    if missing:
        raise ConfigError(f'{where}.fields: required field(s) {missing} not mapped (give '
                          f'"FIELD: null" for one the car does not send)')
    pose = [f for f in POSE if f in fmaps]
    if pose and len(pose) != len(POSE):
        raise ConfigError(f'{where}.fields: map all of {list(POSE)} or none (got {pose})')
    keypad = None
    if doc.get('keypad'):
        keypad = _keypad(doc['keypad'], where, names, prots)
        codec = Codec(db, prots, enforce_ranges=True if is_suite_dbc(dbc_path) else enforce)
    return VehicleMapping(dbc_path=dbc_path, codec=codec, trigger=trigger, messages=timings,
                          fields=fmaps, keypad=keypad, source=where,
                          unavailable=tuple(unavailable),
                          absent_messages=_absent(doc, where, names, timings, keypad))


def _check_top(doc: Any, where: str) -> None:
    """The document's top level: a mapping of the known keys, the required ones present."""
    if not isinstance(doc, dict):
        raise ConfigError(f'{where}: expected a mapping with dbc, trigger, messages, fields; '
                          f'got {type(doc).__name__}')
    known = {'dbc', 'trigger', 'messages', 'fields', 'keypad', 'description', 'notes',
             'plausibility', 'enforce_dbc_range', 'absent_messages'}
    unknown = sorted(str(k) for k in set(doc) - known)
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {unknown}; expected some of {sorted(known)}')
    for key in ('trigger', 'messages', 'fields'):
        if key not in doc:
            raise ConfigError(f'{where}: missing key {key!r}')
    for key in ('dbc', 'trigger', 'description', 'notes'):
        v = doc.get(key)
        if v is not None and not isinstance(v, str):
            raise ConfigError(f'{where}.{key}: expected a string, got {file_value(v)}')


def _absent(doc: dict, where: str, names: dict[str, Any], timings: dict[str, Any],
            keypad: FieldMap | None) -> tuple[str, ...]:
    """The ``absent_messages`` list: DBC messages, none of them used by the mapping."""
    absent = doc.get('absent_messages') or []
    w = f'{where}.absent_messages'
    if not isinstance(absent, list) or not all(isinstance(a, str) for a in absent):
        raise ConfigError(f'{w}: expected a list of DBC message names, got {file_value(absent)}')
    for a in absent:
        if a not in names:
            raise ConfigError(f'{w}: the DBC has no message {a!r}')
        if a in timings or (keypad is not None and keypad.message == a):
            raise ConfigError(f'{w}: {a} is used by the mapping; it cannot be absent')
    return tuple(absent)


def suite_ids(sent_only: bool = False) -> dict[tuple[int, bool], str]:
    """Return the suite's own CAN ids: ``(id, extended) -> description``.

    The frames the suite sends (path, command, heartbeat, plan info: ``R2T_SUITE`` in
    road2track.dbc) and, unless ``sent_only``, the experimenter's keypad it reads (0x320).
    """
    out = {}
    for m in suite_codec().db.messages:
        sent = 'R2T_SUITE' in (m.senders or ())
        if sent or (not sent_only and m.name == 'R2T_Keypad'):
            out[(m.frame_id, bool(m.is_extended_frame))] = f'{m.name} (0x{m.frame_id:X})'
    return out


def is_suite_mapping(mapping: VehicleMapping) -> bool:
    """True for a mapping of the suite's own DBC (the simulated vehicle's bus)."""
    return is_suite_dbc(mapping.dbc_path)


def own_id_collisions(mapping: VehicleMapping) -> list[tuple[str, str]]:
    """Return ``(DBC message, suite message)`` for every car message on one of the suite's ids.

    Messages listed under ``absent_messages`` do not count, nor does the keypad id when the
    mapping has a keypad of its own (the suite then does not read 0x320).  Empty for the
    suite's own DBC.
    """
    if is_suite_mapping(mapping):
        return []
    own = suite_ids(sent_only=mapping.keypad is not None)
    out = []
    for m in mapping.codec.db.messages:
        suite = own.get((m.frame_id, bool(m.is_extended_frame)))
        if suite is not None and m.name not in mapping.absent_messages:
            out.append((m.name, suite))
    return out


def check_own_ids(mapping: VehicleMapping) -> None:
    """Refuse a mapping whose car's DBC has a message on one of the suite's own CAN ids.

    On one bus the suite's frames (to the path follower) and the car's would be mixed up, and
    a car frame on the keypad's id could be read as a MISC rating.

    :raises ConfigError: naming every collision and the remedy.
    """
    hits = own_id_collisions(mapping)
    if not hits:
        return
    used = [m for m, _ in hits if m in mapping.messages]
    text = ', '.join(f'{m} on {s}' for m, s in hits)
    remedy = (f'{", ".join(used)} {"is" if len(used) == 1 else "are"} used by the mapping: this '
              f'car cannot share its bus with the suite' if used else
              'if the car does not send them, list them under "absent_messages:" in the '
              'mapping (a frame on them then raises a fault)')
    raise ConfigError(f'{mapping.source}: the DBC {mapping.dbc_path.name} has messages on the '
                      f'suite\'s own CAN ids: {text}; {remedy}')


def _plausibility(doc: dict, where: str) -> dict[str, tuple[float, float]]:
    """The plausibility range of every state field: the defaults, with the mapping's own."""
    plaus_doc = doc.get('plausibility') or {}
    if not isinstance(plaus_doc, dict):
        raise ConfigError(f'{where}.plausibility: expected a mapping field -> [lo, hi], got '
                          f'{file_value(plaus_doc)}')
    plausibility = dict(PLAUSIBLE)
    for fname, rng in plaus_doc.items():
        if fname not in PLAUSIBLE:
            raise ConfigError(f'{where}.plausibility.{fname}: not a vehicle state field; '
                              f'expected one of {sorted(PLAUSIBLE)}')
        plausibility[fname] = _range(rng, f'{where}.plausibility.{fname}')
    return plausibility


def _messages(msgs_doc: Any, where: str, names: dict[str, Any], dbc_name: str,
              enforce_all: bool, enforce: dict[str, set[str]]
              ) -> tuple[dict[str, MessageTiming], dict[str, Protection]]:
    """The listed messages' timing and protection (``enforce`` gets their range requests)."""
    if not isinstance(msgs_doc, dict) or not msgs_doc:
        raise ConfigError(f'{where}.messages: expected a non-empty mapping of message names')
    timings: dict[str, MessageTiming] = {}
    prots: dict[str, Protection] = {}
    for name, mdoc in msgs_doc.items():
        w = f'{where}.messages.{name}'
        if not isinstance(name, str) or name not in names:
            raise ConfigError(f'{w}: the DBC {dbc_name} has no message {file_value(name)}')
        if mdoc is not None and not isinstance(mdoc, dict):
            raise ConfigError(f'{w}: expected a mapping {{period_s, timeout_s, protection}}, '
                              f'got {file_value(mdoc)}')
        mdoc = dict(mdoc or {})
        bad = sorted(str(k) for k in set(mdoc) - {'period_s', 'timeout_s', 'protection',
                                                   'enforce_dbc_range'})
        if bad:
            raise ConfigError(f'{w}: unknown key(s) {bad}; expected period_s, timeout_s, '
                              f'protection, enforce_dbc_range')
        if enforce_all or _bool(mdoc, 'enforce_dbc_range', False, w):
            enforce.setdefault(name, set()).add('*')
        cycle = names[name].cycle_time
        period = _num(mdoc, 'period_s', (cycle / 1000.0) if cycle else _DEFAULT_PERIOD_S, w)
        prot = Protection.from_dict(mdoc.get('protection'), f'{w}.protection')
        try:
            timings[name] = MessageTiming(
                period, _num(mdoc, 'timeout_s', _TIMEOUT_PERIODS * period, w), prot)
        except ConfigError as e:
            raise ConfigError(f'{w}.{e}') from e
        prots[name] = prot
    return timings, prots


def _fields(fields_doc: Any, where: str, names: dict[str, Any],
            timings: dict[str, MessageTiming], plausibility: dict[str, tuple[float, float]],
            enforce_all: bool, enforce: dict[str, set[str]]
            ) -> tuple[dict[str, FieldMap], list[str]]:
    """The mapped fields and the required ones the car does not send (``FIELD: null``)."""
    if not isinstance(fields_doc, dict):
        raise ConfigError(f'{where}.fields: expected a mapping field -> signal, got '
                          f'{file_value(fields_doc)}')
    fmaps: dict[str, FieldMap] = {}
    unavailable: list[str] = []
    allowed = {**FIELDS, **EXTRA_FIELDS}
    for fname, fdoc in fields_doc.items():
        w = f'{where}.fields.{fname}'
        if not isinstance(fname, str) or fname not in allowed:
            raise ConfigError(f'{w}: not a vehicle state field; expected one of '
                              f'{sorted(allowed)}')
        if fdoc is None and fname in REQUIRED:
            unavailable.append(fname)
            continue
        fmaps[fname] = _field(fname, fdoc, w, names, timings, allowed[fname],
                              plausibility.get(fname, (-math.inf, math.inf)))
        if enforce_all or _bool(fdoc, 'enforce_dbc_range', False, w):
            f = fmaps[fname]
            enforce.setdefault(f.message, set()).update((f.signal, *f.signals))
    return fmaps, unavailable


def _keypad(kd: Any, where: str, names: dict[str, Any], prots: dict[str, Protection]
            ) -> FieldMap:
    """The keypad section (its message's protection goes into ``prots``)."""
    if not isinstance(kd, dict):
        raise ConfigError(f'{where}.keypad: expected {{message, signal, protection}}, got '
                          f'{file_value(kd)}')
    msg = kd.get('message')
    if not isinstance(msg, str) or msg not in names:
        raise ConfigError(f'{where}.keypad.message: the DBC has no message {file_value(msg)}')
    prots[msg] = Protection.from_dict(kd.get('protection'), f'{where}.keypad.protection')
    return _field('misc', {'message': msg, 'signal': kd.get('signal')}, f'{where}.keypad',
                  names, None, 'count')


def _bool(d: Any, key: str, default: bool, where: str) -> bool:
    v = d.get(key, default) if isinstance(d, dict) else default
    if not isinstance(v, bool):
        raise ConfigError(f'{where}.{key}: expected true or false, got {file_value(v)}')
    return v


def _range(v: Any, where: str) -> tuple[float, float]:
    if (not isinstance(v, (list, tuple)) or len(v) != 2
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or math.isnan(x)
                   for x in v) or not v[0] < v[1]):
        raise ConfigError(f'{where}: expected [lo, hi] with lo < hi (SI), got {file_value(v)}')
    return float(v[0]), float(v[1])


def _field_signals(sig: Any, sigs: dict[str, Any], msg: str, w: str
                   ) -> tuple[str, tuple[str, ...]]:
    """A field's signal and the further signals averaged with it, checked against the DBC."""
    more: tuple[str, ...] = ()
    if isinstance(sig, list) and sig and len(sig) <= 16:
        sig, more = sig[0], tuple(sig[1:])
    for k in (sig, *more):
        if not isinstance(k, str) or k not in sigs:
            raise ConfigError(f'{w}.signal: message {msg} has no signal {file_value(k)} '
                              f'(signals: {sorted(sigs)})')
    units = {sigs[k].unit or '' for k in (sig, *more)}
    if len(units) > 1:
        raise ConfigError(f'{w}.signal: the signals averaged have different units '
                          f'{sorted(units)}')
    return sig, more


def _unit_factor(unit: Any, fname: str, quantity: str, signal: str, w: str) -> float:
    """The factor from ``unit`` to the SI unit of ``fname`` (a ``quantity``)."""
    if not isinstance(unit, str):
        raise ConfigError(f'{w}.unit: expected a unit string, got {file_value(unit)}')
    if unit not in UNITS:
        fits = [u for u, (q, _) in UNITS.items() if q == quantity and '_' not in u]
        if not unit.strip():
            raise ConfigError(f'{w}: the DBC gives {signal} no unit; give it in the mapping: '
                              f'"unit: {_LIKELY_UNIT[quantity]}" (or one of {fits}, whichever '
                              f'the signal is in)')
        raise ConfigError(f'{w}.unit: unknown unit {unit!r} of {signal}; give "unit:" '
                          f'as one of {fits}')
    q, factor = UNITS[unit]
    if q != quantity:
        raise ConfigError(f'{w}.unit: {unit!r} is a unit of {q}, but {fname} is a '
                          f'{quantity}')
    return factor


def _field(fname: str, fdoc: Any, w: str, names: dict[str, Any],
           timings: dict[str, MessageTiming] | None, quantity: str,
           plausible: tuple[float, float] = (-math.inf, math.inf)) -> FieldMap:
    if not isinstance(fdoc, dict):
        raise ConfigError(f'{w}: expected {{message: ..., signal: ...}}, got {file_value(fdoc)}')
    bad = sorted(str(k) for k in set(fdoc) - {
        'message', 'signal', 'unit', 'scale', 'offset', 'sign', 'sign_signal', 'negative_when',
        'invalid_signal', 'invalid_when', 'plausible', 'enforce_dbc_range'})
    if bad:
        raise ConfigError(f'{w}: unknown key(s) {bad}')
    msg, sig = fdoc.get('message'), fdoc.get('signal')
    if not isinstance(msg, str) or msg not in names:
        raise ConfigError(f'{w}.message: the DBC has no message {file_value(msg)}')
    if timings is not None and msg not in timings:
        raise ConfigError(f'{w}.message: {msg!r} is not listed under messages')
    sigs = {s.name: s for s in names[msg].signals}
    sig, more = _field_signals(sig, sigs, msg, w)
    if 'plausible' in fdoc:
        plausible = _range(fdoc['plausible'], f'{w}.plausible')
    factor = 1.0
    if quantity != 'count':
        factor = _unit_factor(fdoc.get('unit', sigs[sig].unit or ''), fname, quantity,
                              f'{msg}.{sig}', w)
    sign = fdoc.get('sign', 1)
    if isinstance(sign, bool) or sign not in (1, -1):
        raise ConfigError(f'{w}.sign: expected 1 or -1, got {file_value(sign)}')
    sign_signal = fdoc.get('sign_signal')
    if sign_signal is not None and (not isinstance(sign_signal, str) or sign_signal not in sigs):
        raise ConfigError(f'{w}.sign_signal: message {msg} has no signal '
                          f'{file_value(sign_signal)}')
    invalid_signal = fdoc.get('invalid_signal')
    if invalid_signal is not None and (not isinstance(invalid_signal, str)
                                       or invalid_signal not in sigs):
        raise ConfigError(f'{w}.invalid_signal: message {msg} has no signal '
                          f'{file_value(invalid_signal)}')
    return FieldMap(field=fname, message=msg, signal=sig,
                    factor=factor * _num(fdoc, 'scale', 1.0, w),
                    offset=_num(fdoc, 'offset', 0.0, w), sign=float(sign),
                    sign_signal=sign_signal, negative_when=_num(fdoc, 'negative_when', 1, w),
                    invalid_signal=invalid_signal,
                    invalid_when=_num(fdoc, 'invalid_when', 1, w), signals=more,
                    plausible=plausible)
