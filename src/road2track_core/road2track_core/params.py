"""Parameter rows: one source of truth per parameter, in plain Python (no rclpy).

See *Parameters* and *One source of truth per parameter* in ``docs/CONVENTIONS.md``.

A parameter is written once, as a :class:`Param` row: name, default, description, range,
read-only flag and, for a row that sets a field of a core's settings dataclass, that ``field``.
A node declares the rows with :func:`road2track_ros.params.declare_all` and checks changes with
:func:`road2track_ros.params.check_ranges`; it builds the settings with :func:`settings_kwargs`,
and the settings' ``__post_init__`` checks the same limits with :func:`check_fields`, so no range
is written twice. The parameters file a node ships is written from its rows by
:func:`render_yaml` (``scripts/gen_params.py``; a plain file of sections by
:func:`render_sections`), and an override profile is checked against
them by :func:`check_profile`. Nothing here imports rclpy, so an algorithm package owns its rows.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import difflib
import json
import math
import numbers
import textwrap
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
    :param min_value: lower limit (numbers only), inclusive unless ``min_exclusive``.
    :param max_value: inclusive upper limit (numbers only).
    :param type_hint: ``rclpy.Parameter.Type`` for an empty-list default.
    :param field: the settings-dataclass field this parameter sets (see
        :func:`settings_kwargs` and :func:`check_fields`).
    :param min_exclusive: the lower limit is open: ``min_value`` itself is refused (a weight
        the QP divides by, a duration). A ROS range is inclusive, so the node's descriptor
        says ``min_value`` and its set-parameter check refuses the limit itself.
    """

    name: str
    default: Any
    description: str
    read_only: bool = False
    min_value: float | None = None
    max_value: float | None = None
    type_hint: Any = None
    field: str | None = None
    min_exclusive: bool = False

    def __post_init__(self) -> None:
        """Refuse a range on a bool row (a programming error, caught where the row is written)."""
        if isinstance(self.default, bool) and (self.min_value is not None
                                               or self.max_value is not None):
            raise TypeError(f'parameter {self.name}: a range makes no sense for a bool')


def out_of_range(p: Param, value: Any) -> str | None:
    """Return why ``value`` is outside ``p``'s limits (None if it is inside, or not a number)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    if not math.isfinite(value):
        return f'expected a finite number, got {value}'
    if p.min_value is not None and p.min_exclusive and value <= p.min_value:
        return f'expected > {_number(p.min_value)}, got {_number(value)}'
    if p.min_value is not None and value < p.min_value:
        return f'expected >= {_number(p.min_value)}, got {_number(value)}'
    if p.max_value is not None and value > p.max_value:
        return f'expected <= {_number(p.max_value)}, got {_number(value)}'
    return None


def check_fields(settings: Any, params: Iterable[Param],
                 error: type[Exception] = ConfigError,
                 label: str = '{field} (parameter {name})') -> None:
    """Check each ``field`` of ``settings`` against its row: its type and limits.

    For a settings dataclass's ``__post_init__``, instead of hand-written checks: the type is
    the row default's (:func:`wrong_type`: an int passes for a float), and a number must be
    finite and inside the row's limits (:func:`out_of_range`).

    :param error: the error to raise: the settings package's ``ConfigError``.
    :param label: how the message names the row, before ``: why``: a format of ``field`` and
        ``name`` (``'{name}'`` for settings read from a file of sections, ``weights.ax: ...``).
    :raises road2track_core.errors.ConfigError: (``error``) a value of the wrong type or out of
        range; the message names the field, the parameter, the value and the allowed range.
    """
    for row in params:
        if row.field is None:
            continue
        value = getattr(settings, row.field)
        why = wrong_type(row, value)
        if why is None:
            why = out_of_range(row, value)
            limits = describe_range(row)
            if why and ' to ' in limits:
                why += f' (range {limits})'
        if why:
            raise error(f'{label.format(field=row.field, name=row.name)}: {why}')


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


# --- the shipped parameter files, generated from the rows ----------------------------------
#: The section key of every generated file: any node name, any namespace (a node started
#: renamed, ``-r __node:=...``, or in a namespace still takes the values).
PARAMS_FILE_KEY = '/**'
#: Width of a generated file's comment lines.
COMMENT_WIDTH = 99


def yaml_value(value: Any) -> str:
    """Return ``value`` (a row default) as a YAML flow scalar or list that reads back the same.

    Floats always carry a ``.`` (``1.0e-06``; YAML 1.1 reads ``1e-06`` as a string), strings
    are double-quoted, lists are flow lists.

    :raises TypeError: a value a ROS parameter cannot hold (dict, None, an empty list).
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return '.nan'
        if math.isinf(value):
            return '.inf' if value > 0 else '-.inf'
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        if '.' not in mantissa:
            mantissa += '.0'
        return mantissa + e + exponent
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)) and value:
        return '[' + ', '.join(yaml_value(item) for item in value) + ']'
    raise TypeError(f'a parameter file cannot hold {value!r} (an empty list has no type: '
                    'give the row a one-item default)')


def describe_range(row: Param) -> str:
    """Return a row's limits in words (``'0.5 to 120'``, ``'>= 0'``, ``'> 0'``), or ''."""
    low, high = (None if limit is None else _number(limit)
                 for limit in (row.min_value, row.max_value))
    if low is not None and row.min_exclusive:
        return f'> {low}' + ('' if high is None else f', <= {high}')
    if low is not None and high is not None:
        return f'{low} to {high}'
    if low is not None:
        return f'>= {low}'
    if high is not None:
        return f'<= {high}'
    return ''


def _number(value: float) -> str:
    """``8000000`` for a whole number (not ``8e+06``), else the ``g`` form (``0.05``)."""
    if float(value).is_integer() and abs(value) < 1e18:
        return str(int(value))
    return f'{value:g}'


def _comment(text: str, indent: str) -> list[str]:
    return textwrap.wrap(text, COMMENT_WIDTH - len(indent) - 2, initial_indent=f'{indent}# ',
                         subsequent_indent=f'{indent}# ', break_on_hyphens=False,
                         break_long_words=False)


def render_yaml(node_name: str, rows: Iterable[Param], usage: Iterable[str] = (),
                generator: str = 'scripts/gen_params.py') -> str:
    """Return the ROS 2 parameters file of ``rows``: every row's default, described.

    The file is ``/**: {ros__parameters: {name: default, ...}}`` (see
    :data:`PARAMS_FILE_KEY`), one entry per row in the rows' order, each after a comment with
    its description, its range and whether it can change at run time.

    :param node_name: the node's name, for the header.
    :param usage: lines of the header after the generated-file notice (a command line).
    :param generator: the command that writes the file, named in the header.
    :raises ConfigError: two rows with one name.
    :raises TypeError: a default a parameter file cannot hold (:func:`yaml_value`).
    """
    rows = list(rows)
    names = [row.name for row in rows]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ConfigError(f'{node_name}: parameters declared twice: {", ".join(twice)}')
    lines = [f'# {node_name} parameters (ROS 2 params file). Generated from the node\'s '
             'Param rows', f'# by {generator}: change a row, not this file, and run it again.']
    lines += [f'#   {line}' if line else '#' for line in usage]
    lines += [f'# "{PARAMS_FILE_KEY}": any node started with this file takes these values, '
              'renamed (__node:=) or not', f'{PARAMS_FILE_KEY}:', '  ros__parameters:']
    for row in rows:
        lines += _comment(row.description, '    ')
        notes = [note for note in (describe_range(row) and f'range {describe_range(row)}',
                                   '' if row.read_only else 'changeable at run time') if note]
        if notes:
            lines.append(f'    #   {"; ".join(notes)}')
        lines.append(f'    {row.name}: {yaml_value(row.default)}')
    return '\n'.join(lines) + '\n'


def render_sections(sections: Iterable[tuple[str, Iterable[Param]]],
                    header: Iterable[str] = ()) -> str:
    """Return a plain YAML file of sections (not a ROS params file) from rows: every default.

    The file is ``section: {key: default, ...}`` for each ``(section, rows)`` in order, a row
    ``section.key`` giving ``key``; each entry comes after a comment with its description and
    range. A ``None`` default (a value that may be left unset) is written ``null``.

    :param header: the file's first comment lines (without ``#``).
    :raises ConfigError: a row not named ``section.key`` of its section, or a key twice.
    :raises TypeError: a default a YAML value cannot hold (:func:`yaml_value`).
    """
    lines = [f'# {line}' if line else '#' for line in header]
    for section, rows in sections:
        lines.append(f'{section}:')
        seen = set()
        for row in rows:
            prefix, _, key = row.name.rpartition('.')
            if prefix != section or key in seen:
                raise ConfigError(f'{section}: row {row.name} is not a key of the section, '
                                  'or is given twice')
            seen.add(key)
            lines += _comment(row.description, '  ')
            if describe_range(row):
                lines.append(f'  #   range {describe_range(row)}')
            value = 'null' if row.default is None else yaml_value(row.default)
            lines.append(f'  {key}: {value}')
    return '\n'.join(lines) + '\n'


def check_profile(rows: Iterable[Param], values: Mapping[str, Any], what: str) -> None:
    """Check an override profile (a params file of some values) against a node's rows.

    Every key must be a row, of the row's type (an int for a float row is fine) and, for a
    number, inside the row's limits.

    :param what: how errors name the profile (its file).
    :raises ConfigError: naming the profile, the key and what is wrong.
    """
    by_name = {row.name: row for row in rows}
    for name, value in values.items():
        row = by_name.get(name)
        if row is None:
            near = difflib.get_close_matches(name, list(by_name), n=1, cutoff=0.6)
            hint = f' (did you mean {near[0]}?)' if near else ''
            raise ConfigError(f'{what}: {name} is not a parameter of the node{hint}')
        why = wrong_type(row, value) or out_of_range(row, value)
        if why:
            raise ConfigError(f'{what}: {name}: {why}')


def wrong_type(row: Param, value: Any) -> str | None:
    """Return why ``value`` is not of ``row``'s type (None if it is).

    An integer (``int``, ``numpy.int64``) passes for a float row, a float (``numpy.float64``
    too) for a float row; a bool never passes for a number row, nor a number for a bool row.
    A list is checked item by item against the default's first item.
    """
    want = type(row.default)
    if isinstance(row.default, (list, tuple)):
        if not isinstance(value, (list, tuple)):
            return f'expected a list, got {value!r}'
        first = Param(row.name, row.default[0], row.description) if row.default else None
        bad = [item for item in value if first is not None and wrong_type(first, item)]
        return f'expected a list of {type(row.default[0]).__name__}, got {value!r}' \
            if bad else None
    if want is bool or isinstance(value, bool):
        ok = isinstance(value, bool) and want is bool
    elif want is int:
        ok = isinstance(value, numbers.Integral)
    elif want is float:
        ok = isinstance(value, numbers.Real)
    else:
        ok = isinstance(value, want)
    return None if ok else f'expected {want.__name__}, got {value!r}'
