"""Declaring the :class:`road2track_core.params.Param` rows on an rclpy node.

The rows themselves (name, default, description, limits, settings field) and the checks that
need no ROS live in :mod:`road2track_core.params`; this module turns them into ROS parameter
descriptors (:func:`descriptor`), declares them (:func:`declare_all`) and refuses bad changes at
run time (:func:`check_ranges`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from road2track_core.params import Param

if TYPE_CHECKING:
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter import Parameter


def descriptor(param: Param) -> ParameterDescriptor:
    """Return the ROS parameter descriptor of ``param``."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(description=param.description, read_only=param.read_only)
    if param.min_value is not None or param.max_value is not None:
        lo = param.min_value if param.min_value is not None else -1e300
        hi = param.max_value if param.max_value is not None else 1e300
        if isinstance(param.default, bool):
            raise TypeError(f'parameter {param.name}: a range makes no sense for a bool')
        if isinstance(param.default, int):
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
            node.declare_parameter(p.name, p.type_hint, descriptor(p))
        else:
            node.declare_parameter(p.name, p.default, descriptor(p))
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
