"""Read ROS 2 XML launch files (the subset the suite uses) into :class:`NodeSpec` lists.

The suite's launch files (``share/road2track/launch/*.launch.xml``) are started with
``ros2 launch`` on an apt ROS install; this module lets the suite's own process launcher
(:class:`road2track.bringup.launch.Launcher`) start the very same files where the ``launch``
package is not installed (the PyPI rclpy). It interprets, with the semantics of
launch / launch_ros (Jazzy):

- ``<launch>`` (root), ``<arg name default description>``, ``<let name value>``,
  ``<group scoped>``, ``<include file>`` with ``<arg name value>`` children;
- ``<node pkg exec name namespace args launch-prefix output on_exit emulate_tty>`` with
  ``<param name value type>`` / ``<param from>`` and ``<remap from to>`` children;
- ``<executable cmd name launch-prefix output on_exit emulate_tty>``;
- ``if`` / ``unless`` on every action;
- substitutions ``$(var NAME [DEFAULT])``, ``$(find-pkg-share PKG)``,
  ``$(exec-in-pkg EXE PKG)``, ``$(dirname)``, ``$(env NAME [DEFAULT])``.

Anything else (a tag, an attribute or a substitution outside this subset) is an error naming the
file and the element: the launcher never silently starts something else than ``ros2 launch``
would. Differences, kept out of the suite's files: an ``<include>`` here is scoped (its
``<let>``s do not leak out; wrap includes in ``<group>`` to get the same under ``ros2 launch``),
``output`` is always a log file (``<log_dir>/<name>.log``), and ``on_exit="shutdown"`` marks a
node *critical* (its death ends the run, as with ``ros2 launch``).
This module does not import rclpy or launch.
"""

from __future__ import annotations

from collections.abc import Mapping
import os
from pathlib import Path
import shlex
from typing import Any
import xml.etree.ElementTree as ET

from road2track.bringup.launch import Error, NodeSpec, find_executable
from road2track_core import yamlio

#: Attributes each tag may carry here (every one is also an attribute launch_xml knows).
ACTION_ATTRS = {'if', 'unless'}
TAGS: dict[str, set[str]] = {
    'launch': set(),
    'arg': {'name', 'default', 'description'},
    'let': {'name', 'value'} | ACTION_ATTRS,
    'group': {'scoped'} | ACTION_ATTRS,
    'include': {'file'} | ACTION_ATTRS,
    'node': {'pkg', 'exec', 'name', 'namespace', 'args', 'launch-prefix', 'output', 'on_exit',
             'emulate_tty'} | ACTION_ATTRS,
    'executable': {'cmd', 'name', 'launch-prefix', 'output', 'on_exit', 'emulate_tty'}
    | ACTION_ATTRS,
}
CHILD_ATTRS = {
    ('include', 'arg'): {'name', 'value'},
    ('node', 'param'): {'name', 'value', 'type', 'from'},
    ('node', 'remap'): {'from', 'to'},
}
SUBSTITUTIONS = {'var', 'find-pkg-share', 'exec-in-pkg', 'dirname', 'env'}


class LaunchFileError(Error, ValueError):
    """A launch file is malformed or uses something outside the supported subset."""


def find_package_share(package: str) -> Path:
    """Return ``share/<package>`` of an installed package (the ament index).

    :raises LaunchFileError: not installed (not on ``AMENT_PREFIX_PATH``).
    """
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
                       / package).is_file():
            return Path(prefix) / 'share' / package
    raise LaunchFileError(f'$(find-pkg-share {package}): package not found on '
                          'AMENT_PREFIX_PATH; run scripts/setup.sh or source the install')


class _Scope:
    def __init__(self, values: dict[str, str], file: Path) -> None:
        self.values = values
        self.file = file

    def child(self, file: Path | None = None) -> _Scope:
        return _Scope(dict(self.values), file or self.file)


class _Interpreter:
    def __init__(self) -> None:
        self.nodes: list[NodeSpec] = []
        self.declared: set[str] = set()

    # -- substitutions --------------------------------------------------------------------
    def subst(self, text: str, scope: _Scope, where: str) -> str:
        out, i = [], 0
        while i < len(text):
            j = text.find('$(', i)
            if j < 0:
                out.append(text[i:])
                break
            out.append(text[i:j])
            depth, k = 1, j + 2
            while k < len(text) and depth:
                if text.startswith('$(', k):
                    depth += 1
                    k += 2
                    continue
                depth -= text[k] == ')'
                k += 1
            if depth:
                raise LaunchFileError(f'{where}: unclosed substitution in {text!r}')
            out.append(self._one(self.subst(text[j + 2:k - 1], scope, where), scope, where))
            i = k
        return ''.join(out)

    def _one(self, body: str, scope: _Scope, where: str) -> str:
        parts = shlex.split(body)
        if not parts:
            raise LaunchFileError(f'{where}: empty substitution $()')
        kind, a = parts[0], parts[1:]
        if kind not in SUBSTITUTIONS:
            raise LaunchFileError(f'{where}: substitution $({kind} ...) is not supported by '
                                  f"road2track's launcher (supported: {sorted(SUBSTITUTIONS)})")
        if kind == 'var':
            if len(a) not in (1, 2):
                raise LaunchFileError(f'{where}: $(var NAME [DEFAULT]) expected, got $({body})')
            if a[0] in scope.values:
                return scope.values[a[0]]
            if len(a) == 2:
                return a[1]
            raise LaunchFileError(f'{where}: launch argument {a[0]!r} is not set (pass '
                                  f'{a[0]}:=VALUE)')
        if kind == 'find-pkg-share':
            if len(a) != 1:
                raise LaunchFileError(f'{where}: $(find-pkg-share PKG) expected, got $({body})')
            return str(find_package_share(a[0]))
        if kind == 'exec-in-pkg':
            if len(a) != 2:
                raise LaunchFileError(f'{where}: $(exec-in-pkg EXE PKG) expected, got $({body})')

            return find_executable(a[0], a[1])
        if kind == 'dirname':
            return str(scope.file.parent)
        # env
        if len(a) not in (1, 2):
            raise LaunchFileError(f'{where}: $(env NAME [DEFAULT]) expected, got $({body})')
        if a[0] in os.environ:
            return os.environ[a[0]]
        if len(a) == 2:
            return a[1]
        raise LaunchFileError(f'{where}: environment variable {a[0]} is not set')

    # -- elements -------------------------------------------------------------------------
    def check(self, el: ET.Element, allowed: set[str], where: str) -> None:
        extra = sorted(set(el.attrib) - allowed)
        if extra:
            raise LaunchFileError(f'{where}: attribute(s) {extra} of <{el.tag}> are not '
                                  f"supported by road2track's launcher (supported: "
                                  f'{sorted(allowed)})')

    def attr(self, el: ET.Element, name: str, scope: _Scope, where: str,
             default: str | None = None) -> str:
        if name not in el.attrib:
            if default is None:
                raise LaunchFileError(f'{where}: <{el.tag}> needs a {name!r} attribute')
            return default
        return self.subst(el.attrib[name], scope, where)

    def enabled(self, el: ET.Element, scope: _Scope, where: str) -> bool:
        for key, want in (('if', True), ('unless', False)):
            if key in el.attrib:
                v = self.subst(el.attrib[key], scope, where).strip().lower()
                if v not in ('true', 'false', '1', '0'):
                    raise LaunchFileError(f'{where}: {key}= expected true/false, got {v!r}')
                if (v in ('true', '1')) != want:
                    return False
        return True

    def run_file(self, path: Path, scope: _Scope) -> None:
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as e:
            raise LaunchFileError(f'{path}: cannot read the launch file: {e}') from e
        if root.tag != 'launch':
            raise LaunchFileError(f'{path}: the root element must be <launch>, got <{root.tag}>')
        self.check(root, TAGS['launch'], f'{path}: <launch>')
        self.run_children(root, scope)

    def run_children(self, parent: ET.Element, scope: _Scope) -> None:
        for el in parent:
            if not isinstance(el.tag, str):  # comments
                continue
            attrs = ' '.join(f'{k}="{v}"' for k, v in el.attrib.items())
            where = f'{scope.file.name}: <{el.tag} {attrs}>'
            if el.tag not in TAGS or el.tag == 'launch':
                raise LaunchFileError(f'{where}: tag <{el.tag}> is not supported by '
                                      "road2track's launcher (supported: "
                                      f'{sorted(set(TAGS) - {"launch"})})')
            self.check(el, TAGS[el.tag], where)
            if not self.enabled(el, scope, where):
                continue
            getattr(self, '_' + el.tag)(el, scope, where)

    def _no_children(self, el: ET.Element, where: str) -> None:
        if len([c for c in el if isinstance(c.tag, str)]):
            raise LaunchFileError(f'{where}: <{el.tag}> takes no child elements')

    def _arg(self, el: ET.Element, scope: _Scope, where: str) -> None:
        self._no_children(el, where)
        name = el.attrib.get('name') or self.attr(el, 'name', scope, where)
        self.declared.add(name)
        if name not in scope.values:
            if 'default' not in el.attrib:
                raise LaunchFileError(f'{scope.file}: launch argument {name!r} is required '
                                      f'({el.attrib.get("description", "")}); pass '
                                      f'{name}:=VALUE')
            scope.values[name] = self.subst(el.attrib['default'], scope, where)

    def _let(self, el: ET.Element, scope: _Scope, where: str) -> None:
        self._no_children(el, where)
        scope.values[self.attr(el, 'name', scope, where)] = self.attr(el, 'value', scope, where)

    def _group(self, el: ET.Element, scope: _Scope, where: str) -> None:
        scoped = self.attr(el, 'scoped', scope, where, 'true').lower() in ('true', '1')
        self.run_children(el, scope.child() if scoped else scope)

    def _include(self, el: ET.Element, scope: _Scope, where: str) -> None:
        path = Path(self.attr(el, 'file', scope, where))
        inner = scope.child(path)
        for c in el:
            if not isinstance(c.tag, str):
                continue
            if c.tag != 'arg':
                raise LaunchFileError(f'{where}: <include> takes only <arg> children, '
                                      f'got <{c.tag}>')
            self.check(c, CHILD_ATTRS[('include', 'arg')], where)
            inner.values[self.attr(c, 'name', scope, where)] = self.attr(c, 'value', scope,
                                                                         where)
        self.run_file(path, inner)

    def _common(self, el: ET.Element, scope: _Scope, where: str) -> dict[str, Any]:
        on_exit = el.attrib.get('on_exit')
        if on_exit not in (None, 'shutdown'):
            raise LaunchFileError(f'{where}: on_exit expected "shutdown", got {on_exit!r}')
        output = self.attr(el, 'output', scope, where, 'log')
        if output not in ('log', 'screen', 'both'):
            raise LaunchFileError(f'{where}: output expected log, screen or both, got '
                                  f'{output!r}')
        return {'prefix': tuple(shlex.split(self.attr(el, 'launch-prefix', scope, where, ''))),
                'critical': on_exit == 'shutdown'}

    def _node(self, el: ET.Element, scope: _Scope, where: str) -> None:
        pkg = self.attr(el, 'pkg', scope, where)
        exe = self.attr(el, 'exec', scope, where)
        name = self.attr(el, 'name', scope, where, '')
        files: list[Path] = []
        params: dict[str, Any] = {}
        remaps: list[tuple[str, str]] = []
        for c in el:
            if not isinstance(c.tag, str):
                continue
            if (el.tag, c.tag) not in CHILD_ATTRS:
                raise LaunchFileError(f'{where}: <node> child <{c.tag}> is not supported by '
                                      "road2track's launcher (supported: <param>, <remap>)")
            self.check(c, CHILD_ATTRS[(el.tag, c.tag)], where)
            if c.tag == 'remap':
                remaps.append((self.attr(c, 'from', scope, where),
                               self.attr(c, 'to', scope, where)))
            elif 'from' in c.attrib:
                if set(c.attrib) != {'from'}:
                    raise LaunchFileError(f'{where}: <param from> takes no other attribute')
                f = Path(self.attr(c, 'from', scope, where))
                if params:  # keep launch_ros's order: a file after name/value params
                    raise LaunchFileError(f'{where}: put <param from> before <param name>')
                files.append(f)
            else:
                key = self.attr(c, 'name', scope, where)
                params[key] = _typed(self.attr(c, 'value', scope, where),
                                     c.attrib.get('type'), f'{where} param {key}')
        args = tuple(shlex.split(self.attr(el, 'args', scope, where, '')))
        self.nodes.append(NodeSpec(
            name=name or exe, executable=exe, package=pkg, params_files=tuple(files),
            parameters=params, node_name=name,
            namespace=_absolute(self.attr(el, 'namespace', scope, where, '')), arguments=args,
            remaps=tuple(remaps), **self._common(el, scope, where)))

    def _executable(self, el: ET.Element, scope: _Scope, where: str) -> None:
        self._no_children(el, where)
        cmd = shlex.split(self.attr(el, 'cmd', scope, where))
        if not cmd:
            raise LaunchFileError(f'{where}: empty cmd')
        exe = cmd[0]
        self.nodes.append(NodeSpec(
            name=self.attr(el, 'name', scope, where, Path(exe).name), executable=exe,
            package='', arguments=tuple(cmd[1:]), ros=False, **self._common(el, scope, where)))


def _typed(value: str, kind: str | None, where: str) -> Any:
    """Return a parameter value as launch_ros types it (YAML unless ``type`` says otherwise)."""
    if kind == 'str':
        return value
    if kind in ('int', 'float', 'bool'):
        try:
            v = yamlio.loads(value, where)
            if kind == 'bool' and not isinstance(v, bool):
                raise ValueError(value)
            return {'int': int, 'float': float, 'bool': bool}[kind](v)
        except (ValueError, TypeError) as e:  # yamlio.YamlError is a ValueError
            raise LaunchFileError(f'{where}: {value!r} is not a {kind}') from e
    if kind not in (None, 'yaml'):
        raise LaunchFileError(f'{where}: type {kind!r} is not supported (str, int, float, '
                              'bool, yaml)')
    if value == '':
        return ''
    try:
        v = yamlio.loads(value, where)
    except yamlio.YamlError as e:
        if 'duplicate key' in str(e):
            raise LaunchFileError(str(e)) from e
        return value
    return v if isinstance(v, bool | int | float | str | list) else value


def load(path: str | os.PathLike, args: Mapping[str, Any] | None = None) -> list[NodeSpec]:
    """Return the nodes that ``path`` launches with the launch arguments ``args``.

    :param args: ``name -> value`` as ``ros2 launch PKG FILE name:=value`` gives them (values
        are turned into strings).
    :raises LaunchFileError: the file is malformed, uses an unsupported element, misses a
        required argument, or ``args`` names an argument no file declares.
    """
    path = Path(path)
    given = {k: _to_str(v) for k, v in (args or {}).items()}
    interp = _Interpreter()
    interp.run_file(path, _Scope(dict(given), path))
    unknown = sorted(set(given) - interp.declared)
    if unknown:
        raise LaunchFileError(f'{path}: no launch argument named {unknown} (declared: '
                              f'{sorted(interp.declared)})')
    return interp.nodes


def _to_str(v: Any) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    return str(v)


def launch_file(package: str, name: str) -> Path:
    """Return ``share/<package>/launch/<name>`` of an installed package.

    :raises LaunchFileError: the package or the file is not installed.
    """
    p = find_package_share(package) / 'launch' / name
    if not p.is_file():
        raise LaunchFileError(f'no launch file {p}; rerun scripts/setup.sh')
    return p


def _absolute(namespace: str) -> str:
    return namespace if not namespace or namespace.startswith('/') else '/' + namespace
