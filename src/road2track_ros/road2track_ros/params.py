"""Declaring the :class:`road2track_core.params.Param` rows on an rclpy node.

The rows themselves (name, default, description, limits, settings field) and the checks that
need no ROS live in :mod:`road2track_core.params`; this module turns them into ROS parameter
descriptors (:func:`descriptor`), declares them (:func:`declare_all`) and refuses bad changes at
run time (:func:`check_ranges`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import math
from typing import TYPE_CHECKING, Any

from road2track_core import ConfigError, Param, out_of_range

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


def declare_all(node: Node, params: Iterable[Param], check_unknown: bool = True
                ) -> dict[str, Any]:
    """Declare every row on ``node`` and return ``{name: value}`` (overrides applied).

    Then every value is checked (:func:`check_values`: limits, no NaN) and, with
    ``check_unknown`` (declare everything in one call, or pass False to all but the last),
    an override the node never declared is refused (:func:`refuse_unknown`), so a typo is an
    error before the node starts anything.

    :raises rclpy.exceptions.InvalidParameterValueException: an override is out of range.
    :raises ParamError: a NaN or out-of-range value, or an unknown parameter.
    """
    from rclpy.exceptions import ParameterUninitializedException

    params = list(params)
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
    check_values(params, values)
    if check_unknown:
        refuse_unknown(node)
    return values


class ParamError(ConfigError):
    """A parameter is unknown to the node, or its value is not usable (NaN, out of range)."""


def check_values(params: Iterable[Param], values: Mapping[str, Any]) -> None:
    """Refuse a value outside its row's limits, and a NaN or infinity in any number.

    rclpy's range check lets NaN through (every comparison with it is false), and a row without
    a range takes any float: ``vehicle_sim_node -p sim.x0_m:=nan`` started, and its thread died.
    A row whose default is NaN (its "not set") takes NaN.

    :raises ParamError: naming the parameter and what was expected.
    """
    for p in params:
        v = values.get(p.name)
        items = v if isinstance(v, (list, tuple)) else [v]
        for i, item in enumerate(items):
            if (isinstance(p.default, float) and math.isnan(p.default) and
                    isinstance(item, float) and math.isnan(item)):
                continue
            why = out_of_range(p, item)
            if why:
                at = f'[{i}]' if isinstance(v, (list, tuple)) else ''
                raise ParamError(f'parameter {p.name}{at}: {why}')


def refuse_unknown(node: Node) -> None:
    """Refuse a parameter given to ``node`` (``-p`` or ``--params-file``) it never declared.

    ROS keeps such an override without a word: ``can_bridge_node -p safety.max_sped_mps:=5.0``
    ran with the default speed limit. Call it once every parameter is declared.

    :raises ParamError: naming the unknown parameters, with the nearest declared names.
    """
    import difflib

    refuse_foreign_files(node)
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    unknown = sorted(n for n in overrides if not node.has_parameter(n))
    if not unknown:
        return
    known = sorted(node._parameters)
    hints = []
    for n in unknown:
        near = difflib.get_close_matches(n, known, n=1, cutoff=0.6)
        hints.append(f'{n} (did you mean {near[0]}?)' if near else n)
    raise ParamError(
        f'{node.get_fully_qualified_name()}: unknown parameter{"s" if len(unknown) > 1 else ""} '
        f'{", ".join(hints)}; a parameter it does not declare would be ignored (its '
        f'parameters: the package README, or ros2 param list)')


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
        try:   # the start-up check: limits (an open one too), NaN only where it means unset
            check_values([p], {p.name: change.value})
        except ParamError as e:
            return SetParametersResult(successful=False, reason=str(e))
    return SetParametersResult(successful=True)


def refuse_foreign_files(node: Node) -> None:
    """Refuse a ``--params-file`` with no section for ``node``: ROS would ignore all of it.

    A section applies when its node name (the last token of its key) is the node's name,
    ``*`` or ``**`` (lenient on the namespace): ``mpc_planer:`` for the node ``mpc_planner`` is
    refused, with the sections the file has.

    :raises ParamError: naming the file, the node and the file's sections.
    """
    # lazy: node_main imports rclpy; the face imports this module and stays free of it
    from road2track_ros.node_main import PARAMS_FILES, section_node_names

    name = node.get_name()
    for path, doc in PARAMS_FILES:
        names = section_node_names(doc)
        if not any(n in (name, '*', '**') for n in names):
            raise ParamError(
                f'--params-file {path}: no section for the node {node.get_fully_qualified_name()}'
                f' (the file has {", ".join(sorted(set(names)))}); ROS would ignore all of it '
                f'(a section is NODE_NAME: {{ros__parameters: ...}}, or /**: for every node)')
