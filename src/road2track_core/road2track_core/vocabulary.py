"""The suite's vocabulary as Enums: conditions, abort and rating sources, event levels, axes.

Each member's value is what the suite already writes (topic fields, session metadata, CSV and
JSON files), so ``StrEnum`` / ``IntEnum`` members compare and format as the plain values and
files stay byte-identical.  The message constants of ``road2track_interfaces`` (``Abort``,
``MiscRating``) are the wire truth; ``road2track_core/test/test_vocabulary.py`` checks the
Enums against them.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class Condition(StrEnum):
    """An experimental condition of a run (``SessionInfo.condition``, session metadata)."""

    ON_ROAD = 'on-road'
    TEST_TRACK = 'test-track'
    GENERATED = 'generated'


#: The conditions a session may have, in the order of the experiment (on-road drive first).
SESSION_CONDITIONS = (Condition.ON_ROAD, Condition.TEST_TRACK, Condition.GENERATED)
#: The conditions in the order of the paper's tables: generated, test-track, on-road.
REPORT_CONDITIONS = (Condition.GENERATED, Condition.TEST_TRACK, Condition.ON_ROAD)
#: The two drives of each participant that the report pairs: on-road, then test-track.
PAIRED_CONDITIONS = (Condition.ON_ROAD, Condition.TEST_TRACK)


class AbortSource(IntEnum):
    """Who asked to end the run (``road2track_interfaces/msg/Abort`` ``SOURCE_*``)."""

    MISC = 0
    STOP_KEY = 1
    BRIDGE = 2
    OPERATOR = 3

    @property
    def label(self) -> str:
        """A short name for log lines (``MISC``, ``stop key``, ``bridge``, ``operator``)."""
        return _ABORT_LABELS[self]

    @property
    def description(self) -> str:
        """What the source means (the ``Abort.msg`` comment), for reports."""
        return _ABORT_DESCRIPTIONS[self]

    @property
    def key(self) -> str:
        """The source as it is written in a MISC log (``misc``, ``stop_key``, ...)."""
        return self.name.lower()

    @classmethod
    def from_key(cls, key: str, default: AbortSource | None = None) -> AbortSource:
        """The source written as ``key`` (see :attr:`key`); ``default`` for an unknown key.

        :raises ValueError: an unknown key and no ``default``.
        """
        try:
            return cls[key.upper()]
        except KeyError:
            if default is None:
                raise ValueError(f'abort source {key!r}: expected one of '
                                 f'{", ".join(m.key for m in cls)}') from None
            return default

    @classmethod
    def label_of(cls, value: int) -> str:
        """The label of ``value``, or ``source <value>`` for a value outside the Enum."""
        try:
            return cls(value).label
        except ValueError:
            return f'source {value}'

    @classmethod
    def description_of(cls, value: int) -> str:
        """The description of ``value``, or ``source <value>`` for a value outside the Enum."""
        try:
            return cls(value).description
        except ValueError:
            return f'source {value}'


_ABORT_LABELS = {AbortSource.MISC: 'MISC', AbortSource.STOP_KEY: 'stop key',
                 AbortSource.BRIDGE: 'bridge', AbortSource.OPERATOR: 'operator'}
_ABORT_DESCRIPTIONS = {
    AbortSource.MISC: 'MISC reached the stop level',
    AbortSource.STOP_KEY: 'stop key / participant asked',
    AbortSource.BRIDGE: 'bus or plan lost',
    AbortSource.OPERATOR: 'operator',
}


class MiscSource(IntEnum):
    """How a MISC rating was entered (``road2track_interfaces/msg/MiscRating`` ``SOURCE_*``)."""

    PROMPT = 0
    SELF_REPORT = 1
    KEYPAD = 2
    SERVICE = 3
    CARRIED = 4


class EventLevel(StrEnum):
    """The level of an event a core reports to its node (``on_event(level, text)``)."""

    INFO = 'info'
    WARNING = 'warning'
    ERROR = 'error'


class Axis(StrEnum):
    """An axis of motion (ISO 2631-1; ``MsdvAxis.axis``, REP 103: x forward, y left, z up)."""

    X = 'x'
    Y = 'y'
    Z = 'z'
    ROLL = 'roll'
    PITCH = 'pitch'
    YAW = 'yaw'


#: The ``VehicleState`` field that carries each axis (acceleration [m/s^2] or rate [rad/s]).
AXIS_FIELDS = {Axis.X: 'ax_mps2', Axis.Y: 'ay_mps2', Axis.Z: 'az_mps2',
               Axis.ROLL: 'roll_rate_radps', Axis.PITCH: 'pitch_rate_radps',
               Axis.YAW: 'yaw_rate_radps'}
#: The axis of each ``VehicleState`` field (:data:`AXIS_FIELDS` turned round).
FIELD_AXES = {field: axis for axis, field in AXIS_FIELDS.items()}
