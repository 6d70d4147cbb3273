"""Parameter rows: one source of truth per parameter, in plain Python (no rclpy).

See *Parameters* and *One source of truth per parameter* in ``docs/CONVENTIONS.md``.

A parameter is written once, as a :class:`Param` row: name, default, description, range,
read-only flag and, for a row that sets a field of a core's settings dataclass, that ``field``.
A node declares the rows with :func:`road2track_ros.params.declare_all` and checks changes with
:func:`road2track_ros.params.check_ranges`; it builds the settings with :func:`settings_kwargs`,
and the settings' ``__post_init__`` checks the same limits with :func:`check_fields`, so no range
is written twice. Nothing here imports rclpy, so an algorithm package owns its rows.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import math
from typing import Any

from road2track_core.errors import ConfigError


@dataclass(frozen=True)
class Param:
    """One parameter: name (dotted, unit in the name), default, description, limits.

    :param name: e.g. ``'stream.lookahead_s'``.
    :param default: default value; its type is the parameter's type. Use ``[0.0]``-style lists
        for arrays (an empty list cannot carry a type; give ``type_hint`` then).
    :param description: what it does, in the user's words, with the unit.
    :param read_only: cannot be changed after start-up.
    :param min_value: inclusive lower limit (numbers only).
    :param max_value: inclusive upper limit (numbers only).
    :param type_hint: ``rclpy.Parameter.Type`` for an empty-list default.
    :param field: the settings-dataclass field this parameter sets (see
        :func:`settings_kwargs` and :func:`check_fields`).
    """

    name: str
    default: Any
    description: str
    read_only: bool = False
    min_value: float | None = None
    max_value: float | None = None
    type_hint: Any = None
    field: str | None = None

    def __post_init__(self) -> None:
        """Refuse a range on a bool row (a programming error, caught where the row is written)."""
        if isinstance(self.default, bool) and (self.min_value is not None
                                               or self.max_value is not None):
            raise TypeError(f'parameter {self.name}: a range makes no sense for a bool')


def out_of_range(p: Param, value: Any) -> str | None:
    """Return why ``value`` is outside ``p``'s limits (None if it is inside, or not a number)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if not math.isfinite(value):
        return f'expected a finite number, got {value}'
    if p.min_value is not None and value < p.min_value:
        return f'expected >= {p.min_value:g}, got {value:g}'
    if p.max_value is not None and value > p.max_value:
        return f'expected <= {p.max_value:g}, got {value:g}'
    return None


def check_fields(settings: Any, params: Iterable[Param],
                 error: type[ConfigError] = ConfigError) -> None:
    """Check each ``field`` of ``settings`` against its row's limits (for ``__post_init__``).

    :param error: the error to raise: the settings package's ``ConfigError``.
    :raises road2track_core.errors.ConfigError: (``error``) a value is out of range; the message
        names the field and the parameter.
    """
    for p in params:
        if p.field is None:
            continue
        why = out_of_range(p, getattr(settings, p.field))
        if why:
            raise error(f'{p.field} (parameter {p.name}): {why}')


def settings_kwargs(params: Iterable[Param], values: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``{field: value}`` of the rows with a ``field``, from declared ``values``.

    A value is converted to the type of the row's default (``int`` stays ``int``).
    """
    out = {}
    for p in params:
        if p.field is not None:
            v = values[p.name]
            out[p.field] = type(p.default)(v) if type(p.default) in (int, float) else v
    return out
