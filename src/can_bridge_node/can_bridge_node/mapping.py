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
may name a qualifier signal (``invalid_signal``, ``invalid_when``) that makes it NaN.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
import os
from pathlib import Path
from typing import Any

import yaml

from can_bridge_node.codec import Codec, Protection, data_path, load_database, resolve_dbc
from can_bridge_node.errors import ConfigError

G0 = 9.80665

#: unit string (as in DBC files or the mapping) -> (quantity, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    'm/s^2': ('accel', 1.0), 'm/s2': ('accel', 1.0), 'm/s²': ('accel', 1.0),
    'Unit_MeterPerSeconSquar': ('accel', 1.0),
    'g': ('accel', G0), 'Unit_ForceOfGravi': ('accel', G0),
    'rad/s': ('rate', 1.0), 'deg/s': ('rate', math.pi / 180),
    'Unit_DegreOfArcPerSecon': ('rate', math.pi / 180),
    'm/s': ('speed', 1.0), 'km/h': ('speed', 1 / 3.6), 'kph': ('speed', 1 / 3.6),
    'Unit_KiloMeterPerHour': ('speed', 1 / 3.6), 'mph': ('speed', 0.44704),
    'rad': ('angle', 1.0), 'deg': ('angle', math.pi / 180),
    'Unit_DegreOfArc': ('angle', math.pi / 180),
    'm': ('length', 1.0), 'cm': ('length', 0.01), 'mm': ('length', 0.001),
}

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

    def value(self, signals: Mapping[str, float]) -> float:
        """Return the SI value of this field from a decoded message's signals.

        NaN when the message's qualifier signal ``invalid_signal`` says the value is invalid.
        """
        if self.invalid_signal is not None and signals[self.invalid_signal] == self.invalid_when:
            return math.nan
        v = self.sign * (signals[self.signal] * self.factor + self.offset)
        if self.sign_signal is not None and signals[self.sign_signal] == self.negative_when:
            v = -v
        return v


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
        if not (self.period_s > 0 and math.isfinite(self.period_s)):
            raise ConfigError(f'period_s: expected > 0 s, got {self.period_s!r}')
        if not (self.timeout_s >= self.period_s and math.isfinite(self.timeout_s)):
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

    @property
    def has_pose(self) -> bool:
        """True if x, y and heading are all mapped."""
        return all(f in self.fields for f in POSE)


def _num(d: Mapping[str, Any], key: str, default: float, where: str) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f'{where}.{key}: expected a finite number, got {v!r}')
    return float(v)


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
            p = data_path(str(path))
        except ConfigError:
            raise ConfigError(f'mapping {str(path)!r}: no such file (nor a bundled '
                              f'mapping of that name)') from None
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f'mapping {p}: cannot read YAML: {e}') from e
    return mapping_from_dict(doc, where=str(p), base_dir=p.parent, dbc=dbc)


def mapping_from_dict(doc: Any, where: str = 'mapping', base_dir: str | os.PathLike | None = None,
                      dbc: str | os.PathLike | None = None) -> VehicleMapping:
    """Build a :class:`VehicleMapping` from the parsed YAML document (see the module doc).

    :raises ConfigError: as :func:`load_mapping`.
    """
    if not isinstance(doc, dict):
        raise ConfigError(f'{where}: expected a mapping with dbc, trigger, messages, fields; '
                          f'got {type(doc).__name__}')
    known = {'dbc', 'trigger', 'messages', 'fields', 'keypad', 'description', 'notes'}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {unknown}; expected some of {sorted(known)}')
    for key in ('trigger', 'messages', 'fields'):
        if key not in doc:
            raise ConfigError(f'{where}: missing key {key!r}')
    dbc_spec = dbc if dbc is not None else doc.get('dbc')
    if not dbc_spec:
        raise ConfigError(f'{where}: no dbc given (key "dbc" or the --dbc option)')
    dbc_path = resolve_dbc(dbc_spec, base_dir)
    db = load_database(dbc_path)
    names = {m.name: m for m in db.messages}

    msgs_doc = doc['messages']
    if not isinstance(msgs_doc, dict) or not msgs_doc:
        raise ConfigError(f'{where}.messages: expected a non-empty mapping of message names')
    timings: dict[str, MessageTiming] = {}
    prots: dict[str, Protection] = {}
    for name, mdoc in msgs_doc.items():
        w = f'{where}.messages.{name}'
        if name not in names:
            raise ConfigError(f'{w}: the DBC {dbc_path.name} has no message {name!r}')
        mdoc = dict(mdoc or {})
        bad = sorted(set(mdoc) - {'period_s', 'timeout_s', 'protection'})
        if bad:
            raise ConfigError(f'{w}: unknown key(s) {bad}; expected period_s, timeout_s, '
                              f'protection')
        cycle = names[name].cycle_time
        period = _num(mdoc, 'period_s', (cycle / 1000.0) if cycle else 0.02, w)
        prot = Protection.from_dict(mdoc.get('protection'), f'{w}.protection')
        try:
            timings[name] = MessageTiming(period, _num(mdoc, 'timeout_s', 5 * period, w), prot)
        except ConfigError as e:
            raise ConfigError(f'{w}.{e}') from e
        prots[name] = prot
    trigger = doc['trigger']
    if trigger not in timings:
        raise ConfigError(f'{where}.trigger: {trigger!r} must be one of the listed messages '
                          f'{sorted(timings)}')
    codec = Codec(db, prots)

    fields_doc = doc['fields']
    if not isinstance(fields_doc, dict):
        raise ConfigError(f'{where}.fields: expected a mapping field -> signal')
    fmaps: dict[str, FieldMap] = {}
    allowed = {**FIELDS, **EXTRA_FIELDS}
    for fname, fdoc in fields_doc.items():
        w = f'{where}.fields.{fname}'
        if fname not in allowed:
            raise ConfigError(f'{w}: not a vehicle state field; expected one of '
                              f'{sorted(allowed)}')
        fmaps[fname] = _field(fname, fdoc, w, names, timings, allowed[fname])
    missing = [f for f in REQUIRED if f not in fmaps]
    if missing:
        raise ConfigError(f'{where}.fields: required field(s) {missing} not mapped')
    pose = [f for f in POSE if f in fmaps]
    if pose and len(pose) != len(POSE):
        raise ConfigError(f'{where}.fields: map all of {list(POSE)} or none (got {pose})')
    keypad = None
    if doc.get('keypad'):
        kd = dict(doc['keypad'])
        msg = kd.get('message')
        if msg not in names:
            raise ConfigError(f'{where}.keypad.message: the DBC has no message {msg!r}')
        prot = Protection.from_dict(kd.get('protection'), f'{where}.keypad.protection')
        prots[msg] = prot
        codec = Codec(db, prots)
        keypad = _field('misc', {'message': msg, 'signal': kd.get('signal')}, f'{where}.keypad',
                        names, None, 'count')
    return VehicleMapping(dbc_path=dbc_path, codec=codec, trigger=trigger, messages=timings,
                          fields=fmaps, keypad=keypad, source=where)


def _field(fname: str, fdoc: Any, w: str, names: dict[str, Any],
           timings: dict[str, MessageTiming] | None, quantity: str) -> FieldMap:
    if not isinstance(fdoc, dict):
        raise ConfigError(f'{w}: expected {{message: ..., signal: ...}}, got {fdoc!r}')
    bad = sorted(set(fdoc) - {'message', 'signal', 'unit', 'scale', 'offset', 'sign',
                              'sign_signal', 'negative_when', 'invalid_signal', 'invalid_when'})
    if bad:
        raise ConfigError(f'{w}: unknown key(s) {bad}')
    msg, sig = fdoc.get('message'), fdoc.get('signal')
    if msg not in names:
        raise ConfigError(f'{w}.message: the DBC has no message {msg!r}')
    if timings is not None and msg not in timings:
        raise ConfigError(f'{w}.message: {msg!r} is not listed under messages')
    sigs = {s.name: s for s in names[msg].signals}
    if sig not in sigs:
        raise ConfigError(f'{w}.signal: message {msg} has no signal {sig!r} '
                          f'(signals: {sorted(sigs)})')
    factor = 1.0
    if quantity != 'count':
        unit = fdoc.get('unit', sigs[sig].unit or '')
        if unit not in UNITS:
            raise ConfigError(f'{w}.unit: unknown unit {unit!r} of {msg}.{sig}; give "unit:" '
                              f'as one of {sorted(u for u in UNITS if "_" not in u)}')
        q, factor = UNITS[unit]
        if q != quantity:
            raise ConfigError(f'{w}.unit: {unit!r} is a unit of {q}, but {fname} is a '
                              f'{quantity}')
    sign = fdoc.get('sign', 1)
    if sign not in (1, -1):
        raise ConfigError(f'{w}.sign: expected 1 or -1, got {sign!r}')
    sign_signal = fdoc.get('sign_signal')
    if sign_signal is not None and sign_signal not in sigs:
        raise ConfigError(f'{w}.sign_signal: message {msg} has no signal {sign_signal!r}')
    invalid_signal = fdoc.get('invalid_signal')
    if invalid_signal is not None and invalid_signal not in sigs:
        raise ConfigError(f'{w}.invalid_signal: message {msg} has no signal '
                          f'{invalid_signal!r}')
    return FieldMap(field=fname, message=msg, signal=sig,
                    factor=factor * _num(fdoc, 'scale', 1.0, w),
                    offset=_num(fdoc, 'offset', 0.0, w), sign=float(sign),
                    sign_signal=sign_signal, negative_when=_num(fdoc, 'negative_when', 1, w),
                    invalid_signal=invalid_signal,
                    invalid_when=_num(fdoc, 'invalid_when', 1, w))
