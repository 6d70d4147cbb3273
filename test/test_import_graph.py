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
