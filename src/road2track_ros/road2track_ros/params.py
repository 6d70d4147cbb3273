"""Declared parameters with real descriptions, ranges and read-only flags.

See *Parameters* and *One source of truth per parameter* in ``docs/CONVENTIONS.md``.

A parameter is written once, as a :class:`Param` row: name, default, description, range,
read-only flag and, for a row that sets a field of a core's settings dataclass, that ``field``.
The node declares the rows with :func:`declare_all` (the returned dict maps each name to its
value), checks changes with :func:`check_ranges` (for ``add_on_set_parameters_callback``) and
builds the settings with :func:`settings_kwargs`; the settings' ``__post_init__`` checks the same
limits with :func:`check_fields`, so no range is written twice. The rows need no rclpy (it is
imported only to declare them), so an algorithm package can own them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Any

from road2track_ros.errors import ConfigError

if TYPE_CHECKING:
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter import Parameter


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
    :param type_hint: ``Parameter.Type`` for an empty-list default.
    :param field: the settings-dataclass field this parameter sets (see
        :func:`settings_kwargs` and :func:`check_fields`).
    """

    name: str
    default: Any
    description: str
    read_only: bool = False
    min_value: float | None = None
    max_value: float | None = None
    type_hint: Parameter.Type | None = None
    field: str | None = None

    def descriptor(self) -> ParameterDescriptor:
        """Return the ROS parameter descriptor for this row."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.min_value is not None or self.max_value is not None:
            lo = self.min_value if self.min_value is not None else -1e300
            hi = self.max_value if self.max_value is not None else 1e300
            if isinstance(self.default, bool):
                raise TypeError(f'parameter {self.name}: a range makes no sense for a bool')
            if isinstance(self.default, int):
                d.integer_range = [IntegerRange(
                    from_value=int(max(lo, -(2**63))), to_value=int(min(hi, 2**63 - 1)), step=0)]
            else:
                d.floating_point_range = [FloatingPointRange(
                    from_value=float(lo), to_value=float(hi), step=0.0)]
        return d


def declare_all(node: Node, params: Iterable[Param]) -> dict[str, Any]:
    """Declare every row on ``node`` and return ``{name: value}`` (overrides applied).

    :raises rclpy.exceptions.InvalidParameterValueException: an override is out of range.
    """
    from rclpy.exceptions import ParameterUninitializedException

    values: dict[str, Any] = {}
    for p in params:
        if p.type_hint is not None:
            # Statically typed; without an override it stays uninitialised (rclpy cannot declare
            # an empty typed list), and its value is the default.
            node.declare_parameter(p.name, p.type_hint, p.descriptor())
        else:
            node.declare_parameter(p.name, p.default, p.descriptor())
        try:
            value = node.get_parameter(p.name).value
        except ParameterUninitializedException:
            value = None
        values[p.name] = p.default if value is None else value
    return values


def check_ranges(params: Mapping[str, Param], changes: list[Parameter]) -> SetParametersResult:
    """Refuse changes to unknown, read-only or out-of-range parameters, with the reason."""
    from rcl_interfaces.msg import SetParametersResult

    for change in changes:
        p = params.get(change.name)
        if p is None:
            continue
        if p.read_only:
            return SetParametersResult(
                successful=False, reason=f'{change.name} is read-only (set it at start-up)')
        v = change.value
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if p.min_value is not None and v < p.min_value:
                return SetParametersResult(
                    successful=False, reason=f'{change.name}: expected >= {p.min_value}, got {v}')
            if p.max_value is not None and v > p.max_value:
                return SetParametersResult(
                    successful=False, reason=f'{change.name}: expected <= {p.max_value}, got {v}')
    return SetParametersResult(successful=True)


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
    :raises road2track_ros.errors.ConfigError: (``error``) a value is out of range; the message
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
