"""The import graph of ``src/``: node packages never import each other; the library stays pure.

Every ``.py`` file under ``src/`` is parsed with :mod:`ast` (nothing is imported), and each
``import`` / ``from ... import`` names a top-level package.  A file belongs to the package of
its folder ``src/<package>/``: its Python package, ``setup.py`` and any launch or script file.
The package's tests (``src/<package>/test/``) are not part of what it installs; those of the
packages in :data:`TESTS_ALONE` are scanned too: they test their package on its own (tests
across node packages, e.g. the bridge in closed loop with the simulated vehicle, live in
``test/integration/``).

* No ``*_node`` package imports another ``*_node`` package: what two of them share lives in
  ``road2track_core`` (no ROS) or ``road2track_ros`` (ROS helpers).
* ``road2track_core`` (its Python package) imports no ``rclpy``, no ``road2track_ros``, no
  ``*_node`` package and not the ``road2track`` command package.

Each offence is reported as ``file:line: package -> imported``.
"""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / 'src'
CORE = 'road2track_core'
CORE_FORBIDDEN = ('rclpy', 'road2track_ros', 'road2track')
#: Packages whose own tests follow the node rule as well.
TESTS_ALONE = {'vehicle_sim_node', 'can_bridge_node'}


def _imports(path: Path) -> list[tuple[int, str]]:
    """Return ``(line, top-level package)`` of every absolute import in ``path``."""
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split('.')[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module.split('.')[0]))
    return out


def _files(src: Path = SRC) -> list[tuple[str, Path]]:
    """Return ``(package, file)`` for every ``.py`` under ``src`` except the packages' tests."""
    out = []
    for p in sorted(src.rglob('*.py')):
        parts = p.relative_to(src).parts
        if len(parts) > 1 and parts[1] == 'test' and parts[0] not in TESTS_ALONE:
            continue
        if not {'build', 'install', 'log', '__pycache__'} & set(parts):
            out.append((parts[0], p))
    return out


def _node_offences(src: Path = SRC) -> list[str]:
    bad = []
    for pkg, path in _files(src):
        if not pkg.endswith('_node'):
            continue
        for line, top in _imports(path):
            if top.endswith('_node') and top != pkg:
                bad.append(f'{path.relative_to(src.parent)}:{line}: {pkg} -> {top}')
    return bad


def _core_offences(src: Path = SRC) -> list[str]:
    bad = []
    for path in sorted((src / CORE / CORE).rglob('*.py')):
        for line, top in _imports(path):
            if top in CORE_FORBIDDEN or top.endswith('_node'):
                bad.append(f'{path.relative_to(src.parent)}:{line}: {CORE} -> {top}')
    return bad


def test_the_scan_sees_the_packages_and_their_imports():
    pkgs = {pkg for pkg, _ in _files()}
    assert {CORE, 'road2track_ros', 'can_bridge_node', 'mpc_planner_node',
            'vehicle_sim_node'} <= pkgs
    imported = {top for _, p in _files() if p.name == 'bridge.py' for _, top in _imports(p)}
    assert CORE in imported  # the bridge takes the plan type from the library


def test_no_node_package_imports_another_node_package():
    bad = _node_offences()
    assert not bad, 'node packages importing other node packages:\n' + '\n'.join(bad)


def test_the_library_imports_no_ros_and_no_node_package():
    bad = _core_offences()
    assert not bad, 'road2track_core importing ROS or suite packages:\n' + '\n'.join(bad)


def test_the_checks_name_each_offence_with_its_file_and_line(tmp_path):
    src = tmp_path / 'src'
    files = {
        'a_node/a_node/x.py': 'import os\n\n\ndef f():\n    from b_node.y import z\n',
        'a_node/test/test_x.py': 'import b_node\n',                 # tests are left out
        'vehicle_sim_node/test/test_v.py': 'import b_node\n',      # except TESTS_ALONE's
        'b_node/b_node/y.py': 'from road2track_core.plan import TrackPlan\nz = 1\n',
        f'{CORE}/{CORE}/m.py': 'import numpy\nimport rclpy.node\nfrom road2track import cli\n'
                               'from road2track_ros import qos\nimport c_node\n',
    }
    for rel, text in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)
    assert _node_offences(src) == ['src/a_node/a_node/x.py:5: a_node -> b_node',
                                   'src/vehicle_sim_node/test/test_v.py:1: '
                                   'vehicle_sim_node -> b_node']
    where = f'src/{CORE}/{CORE}/m.py'
    assert _core_offences(src) == [f'{where}:{line}: {CORE} -> {top}' for line, top in (
        (2, 'rclpy'), (3, 'road2track'), (4, 'road2track_ros'), (5, 'c_node'))]


# --- the module graph: the plain floors, and circles ---------------------------------------
#: Packages whose every module is plain Python (no ROS); the planner's node module is its glue.
PLAIN_PACKAGES = ('road2track_core', 'motion_sickness', 'road2track_report', 'mpc_planner_node')
PLAIN_EXCEPT = {'mpc_planner_node.node'}
#: What a plain module may never reach, directly or through the suite's own modules.
ROS_TOPS = ('rclpy', 'road2track_ros', 'road2track_interfaces', 'rcl_interfaces',
            'builtin_interfaces', 'rosgraph_msgs', 'launch', 'launch_ros')


def _module_name(path: Path, src: Path) -> str | None:
    """``src/<pkg>/<pkg>/a/b.py`` -> ``pkg.a.b`` (``__init__`` -> its package); else None."""
    parts = path.relative_to(src).parts
    if len(parts) < 3 or parts[0] != parts[1]:
        return None
    mod = list(parts[1:-1]) + ([] if parts[-1] == '__init__.py' else [parts[-1][:-3]])
    return '.'.join(mod)


def _runtime_imports(path: Path, module: str) -> list[tuple[int, str]]:
    """``(line, dotted name)`` of every import that runs (in functions too; not TYPE_CHECKING)."""
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and 'TYPE_CHECKING' in ast.unparse(node.test):
            skip |= {id(n) for n in ast.walk(node)}
    out = []
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            out += [(node.lineno, f'{base}.{a.name}') for a in node.names]
            out.append((node.lineno, base))
    return out


def _module_graph(src: Path = SRC) -> tuple[dict[str, set[str]], dict[str, list]]:
    """Return ``{module: suite modules it imports}`` and ``{module: [(line, name)]}``."""
    files = {}
    for _, path in _files(src):
        name = _module_name(path, src)
        if name and 'test' not in path.relative_to(src).parts[1:]:
            files[name] = path
    graph, raw = {}, {}
    for name, path in files.items():
        raw[name] = _runtime_imports(path, name)
        graph[name] = {imp for _, imp in raw[name] if imp in files and imp != name}
    return graph, raw


def _ros_reach(src: Path = SRC) -> list[str]:
    """Each plain module that reaches ROS: ``module -> ... -> module:line: import``."""
    graph, raw = _module_graph(src)
    bad = []
    for start in sorted(graph):
        if not start.startswith(PLAIN_PACKAGES) or start in PLAIN_EXCEPT:
            continue
        seen, stack = {start: [start]}, [start]
        while stack:
            mod = stack.pop()
            for line, imp in raw[mod]:
                top = imp.split('.')[0]
                if top in ROS_TOPS or top.endswith('_msgs'):
                    bad.append(' -> '.join(seen[mod]) + f':{line}: {imp}')
            for nxt in sorted(graph[mod] - seen.keys()):
                seen[nxt] = seen[mod] + [nxt]
                stack.append(nxt)
    return sorted(set(bad))


def _circles(src: Path = SRC) -> list[list[str]]:
    """Every strongly connected group of two or more modules (Tarjan)."""
    graph, _ = _module_graph(src)
    index, low, on, stack, out = {}, {}, set(), [], []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_plain_floors_never_reach_ros():
    bad = _ros_reach()
    assert not bad, 'plain modules reaching ROS (directly or transitively):\n' + '\n'.join(bad)


def test_no_import_circle_between_modules():
    circles = _circles()
    assert not circles, 'import circles (imports inside functions count):\n' + '\n'.join(
        ' <-> '.join(c) for c in circles)


def test_the_module_checks_see_through_functions_and_other_modules(tmp_path):
    src = tmp_path / 'src'
    files = {
        'road2track_core/road2track_core/__init__.py': '',
        'road2track_core/road2track_core/a.py': 'def f():\n    from road2track_core import b\n',
        'road2track_core/road2track_core/b.py': 'from typing import TYPE_CHECKING\n'
                                                'if TYPE_CHECKING:\n    import rclpy\n'
                                                'from road2track_core.c import x\n',
        'road2track_core/road2track_core/c.py': 'x = 1\n\n\ndef g():\n'
                                                '    from road2track_ros.qos import Q\n'
                                                '    from road2track_core import a\n',
    }
    for rel, text in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)
    reach = _ros_reach(src)
    assert 'road2track_core.a -> road2track_core.b -> road2track_core.c:5: road2track_ros.qos.Q' \
        in reach
    assert not any('rclpy' in r for r in reach)  # a TYPE_CHECKING import does not run
    assert _circles(src) == [['road2track_core.a', 'road2track_core.b', 'road2track_core.c']]
