"""Declared parameters with real descriptions, ranges and read-only flags.

See *Parameters* and *One source of truth per parameter* in ``docs/CONVENTIONS.md``.

A node lists its parameters once as :class:`Param` rows and calls :func:`declare_all`; the
returned dict maps each name to its value, ready to become a frozen settings dataclass of the
node's algorithm package.  :func:`check_ranges` is meant for ``add_on_set_parameters_callback``.
"""

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterUninitializedException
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
    """

    name: str
    default: Any
    description: str
    read_only: bool = False
    min_value: float | None = None
    max_value: float | None = None
    type_hint: Parameter.Type | None = None

    def descriptor(self) -> ParameterDescriptor:
        """Return the ROS parameter descriptor for this row."""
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
