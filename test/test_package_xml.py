"""Every package's Python imports are declared in its package.xml, under keys rosdep knows.

``rosdep install --from-paths src --ignore-src`` on the vehicle PC installs what package.xml
declares, so a missing ``exec_depend`` is a crash at the first import there (the venv here has
everything, so nothing else would notice). The imports of each package's modules (its Python
package folder, not its tests) are read with :mod:`ast`, including imports inside functions;
each top-level name maps to the ROS package or rosdep key that provides it.

The rosdep keys below were checked against ros/rosdistro ``rosdep/python.yaml`` and
``rosdep/base.yaml`` (2026-08 snapshot, commit 8468e88), each with an ``ubuntu`` entry that
resolves on noble (an apt package for every release, or pip), and the ROS packages against
``jazzy/distribution.yaml``. A library without a rosdep key (statsmodels, pingouin,
python-can-remote, opendbc) is not declared (rosdep would fail on an unknown key): it must be in
``requirements/vehicle-pc.txt``.

The tests' imports are declared too (``test_depend``, or already a run dependency): those of a
package's ``test/`` folder by the package, those of the repository's ``test/`` (cross-package
tests) by ``road2track``, the package that depends on every other. A package's test that imports a
suite package depending on it (the ``road2track`` CLI, say) does not declare it: the cycle
would stop colcon from ordering the packages (``colcon list -t`` fails).
"""

import ast
from pathlib import Path
import re
import sys

from catkin_pkg.package import parse_package
import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'

#: Python import name -> rosdep key (python.yaml). ``mcap`` has no key of its own: the
#: ``mcap-ros2-support`` key installs mcap-ros2-support, which requires mcap.
ROSDEP = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'pandas': 'python3-pandas',
    'rich': 'python3-rich',
    'tqdm': 'python3-tqdm',
    'can': 'python3-can',
    'cantools': 'python3-cantools-pip',
    'casadi': 'casadi-pip',
    'mcap': 'mcap-ros2-support',
    'mcap_ros2': 'mcap-ros2-support',
    'rosbags': 'python3-rosbags-pip',
    'crccheck': 'python-crccheck-pip',       # tests: an independent CRC implementation
    'catkin_pkg': 'python3-catkin-pkg',      # tests: this file's package.xml parser
    'pytest': 'python3-pytest',
    'websockets': 'python3-websockets',
    'shapely': 'python3-shapely',
    'pyproj': 'python3-pyproj',
}

#: Every rosdep key (not a ROS package) a package.xml may use: those of ROSDEP. ``xterm``
#: (base.yaml) is the MISC logger's optional terminal (misc_prefix:='xterm -e').
#: ``python3-statsmodels`` is NOT one (no such key in rosdistro).
ROSDEP_KEYS = set(ROSDEP.values()) | {'xterm'}

#: Import name -> PyPI distribution, for libraries without a rosdep key.
PIP_ONLY = {
    'statsmodels': 'statsmodels',
    'pingouin': 'pingouin',
    'can_remote': 'python-can-remote',
    'opendbc': 'opendbc',
    'foxglove': 'foxglove-sdk',
}

#: ROS 2 Jazzy packages (jazzy/distribution.yaml) the suite imports or needs at run time.
ROS_PACKAGES = {
    'rclpy', 'std_msgs', 'rosgraph_msgs', 'diagnostic_msgs', 'std_srvs', 'rcl_interfaces',
    'nav_msgs', 'geometry_msgs', 'sensor_msgs', 'builtin_interfaces', 'lifecycle_msgs',
    'ros2launch',
    'ros2lifecycle', 'launch_xml', 'launch_ros', 'rosidl_default_runtime',
    'rosidl_default_generators', 'ament_cmake', 'ament_index_python',
}

PACKAGES = sorted(p.parent for p in SRC.glob('*/package.xml'))
SUITE = {p.name for p in PACKAGES}


def imports(folder: Path) -> dict[str, set[str]]:
    """Return top-level imported names (not stdlib, not relative) -> files importing them."""
    out: dict[str, set[str]] = {}
    for f in sorted(folder.rglob('*.py')):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            for m in mods:
                top = m.split('.')[0]
                if top not in sys.stdlib_module_names and top != '__future__':
                    out.setdefault(top, set()).add(str(f.relative_to(folder.parent)))
    return out


def run_keys(pkg: Path) -> set[str]:
    p = parse_package(str(pkg / 'package.xml'))
    return {d.name for d in p.exec_depends + p.run_depends + p.build_export_depends}


def declared_for_tests(pkg: Path) -> set[str]:
    """Return what the package's tests may import: its run and test dependencies."""
    return run_keys(pkg) | {d.name for d in parse_package(str(pkg / 'package.xml')).test_depends}


def all_keys(pkg: Path) -> set[str]:
    """Return every dependency of a package, of any kind (what ``colcon list -t`` orders by)."""
    p = parse_package(str(pkg / 'package.xml'))
    return {d.name for d in p.build_depends + p.buildtool_depends + p.exec_depends
            + p.run_depends + p.build_export_depends + p.test_depends}


def dependents(pkg_name: str) -> set[str]:
    """Return the suite packages that (transitively, any kind) depend on ``pkg_name``."""
    deps = {p.name: all_keys(p) & SUITE for p in PACKAGES}
    out, todo = set(), [pkg_name]
    while todo:
        name = todo.pop()
        for other, d in deps.items():
            if name in d and other not in out:
                out.add(other)
                todo.append(other)
    return out


def undeclared_test_imports(folder: Path, pkg: Path) -> dict[str, list[str]]:
    """Return key -> files of the imports in ``folder`` that ``pkg`` does not declare."""
    declared, cyclic = declared_for_tests(pkg), dependents(pkg.name)
    holes = {}
    for name, files in imports(folder).items():
        key = required_key(name)
        if key is not None and key != pkg.name and key not in declared | cyclic:
            holes[key] = sorted(files)[:3]
    return holes


def required_key(name: str) -> str | None:
    """Return the package.xml key that provides import ``name`` (None: pip-only)."""
    if name in SUITE or name in ROS_PACKAGES:
        return name
    if name in ROSDEP:
        return ROSDEP[name]
    if name in PIP_ONLY:
        return None
    raise AssertionError(f'import {name!r}: not a suite package, a known ROS package or a '
                         'mapped library; add it to ROSDEP (with its rosdep key from '
                         'rosdistro) or PIP_ONLY in test/test_package_xml.py')


@pytest.mark.parametrize('pkg', [p for p in PACKAGES if (p / p.name).is_dir()],
                         ids=lambda p: p.name)
def test_every_import_is_an_exec_depend(pkg):
    declared = run_keys(pkg)
    holes = {}
    for name, files in imports(pkg / pkg.name).items():
        key = required_key(name)
        if key is not None and key != pkg.name and key not in declared:
            holes[key] = sorted(files)[:3]
    assert not holes, f'{pkg.name}/package.xml lacks <exec_depend> for: ' + '; '.join(
        f'{k} (imported in {", ".join(f)})' for k, f in sorted(holes.items()))


@pytest.mark.parametrize('pkg', PACKAGES, ids=lambda p: p.name)
def test_every_test_import_is_declared(pkg):
    holes = undeclared_test_imports(pkg / 'test', pkg)
    assert not holes, f'{pkg.name}/package.xml lacks <test_depend> for: ' + '; '.join(
        f'{k} (imported in {", ".join(f)})' for k, f in sorted(holes.items()))


def test_the_cross_package_tests_imports_are_declared_by_road2track():
    holes = undeclared_test_imports(ROOT / 'test', SRC / 'road2track')
    assert not holes, 'road2track/package.xml lacks <test_depend> for the tests in test/: ' + \
        '; '.join(f'{k} (imported in {", ".join(f)})' for k, f in sorted(holes.items()))


def test_the_dependency_graph_has_no_cycle():
    """colcon orders the packages by every kind of dependency, test ones included."""
    graph = {p.name: all_keys(p) & SUITE for p in PACKAGES}
    done, path = set(), []

    def visit(name):
        assert name not in path, 'dependency cycle: ' + ' -> '.join(path + [name])
        if name in done:
            return
        path.append(name)
        for dep in sorted(graph[name]):
            visit(dep)
        path.pop()
        done.add(name)

    for name in sorted(graph):
        visit(name)


def test_launch_files_dependencies_are_declared_directly():
    """``ros2 launch road2track ...`` needs ros2launch, the XML front end and launch_ros's
    <node>; every package a launch file starts or finds is a run dependency of road2track."""
    declared = run_keys(SRC / 'road2track')
    assert {'ros2launch', 'launch_ros', 'launch_xml'} <= declared
    for f in (SRC / 'road2track' / 'launch').glob('*.launch.xml'):
        text = f.read_text()
        used = set(re.findall(r'pkg="([^"$]+)"', text)) | set(
            re.findall(r'\$\((?:find-pkg-share|exec-in-pkg \S+) ([^) ]+)\)', text))
        assert used and used - {'road2track'} <= declared, (f.name, used - declared)


@pytest.mark.parametrize('pkg', PACKAGES, ids=lambda p: p.name)
def test_every_declared_key_resolves(pkg):
    p = parse_package(str(pkg / 'package.xml'))
    deps = (p.build_depends + p.buildtool_depends + p.exec_depends + p.test_depends
            + p.build_export_depends)
    unknown = sorted({d.name for d in deps} - SUITE - ROS_PACKAGES - ROSDEP_KEYS)
    assert not unknown, (f'{pkg.name}/package.xml: {unknown} are no suite package, ROS '
                         'package or rosdep key; rosdep install would fail on them')


def test_pip_only_imports_are_in_the_vehicle_pc_requirements():
    text = (ROOT / 'requirements' / 'vehicle-pc.txt').read_text()
    pinned = {m.group(1).lower() for m in re.finditer(r'^([A-Za-z0-9_.-]+)==', text, re.M)}
    used = {name for pkg in PACKAGES if (pkg / pkg.name).is_dir()
            for name in imports(pkg / pkg.name)}
    missing = sorted(PIP_ONLY[n] for n in used & set(PIP_ONLY) if PIP_ONLY[n] not in pinned)
    assert not missing, f'requirements/vehicle-pc.txt lacks {missing} (no rosdep key)'


def test_the_checker_finds_a_hole(tmp_path):
    pkg = tmp_path / 'demo_pkg'
    (pkg / 'demo_pkg').mkdir(parents=True)
    (pkg / 'demo_pkg' / 'm.py').write_text(
        'import os\nimport numpy as np\n\n\ndef f():\n    from std_srvs.srv import Trigger\n'
        '    from statsmodels import api\n    from . import x\n')
    found = imports(pkg / 'demo_pkg')
    assert set(found) == {'numpy', 'std_srvs', 'statsmodels'}
    assert [required_key(n) for n in sorted(found)] == ['python3-numpy', None, 'std_srvs']
    (pkg / 'test').mkdir()
    (pkg / 'test' / 'test_m.py').write_text('import rosbags\nimport crccheck\nimport numpy\n')
    (pkg / 'package.xml').write_text(
        '<?xml version="1.0"?><package format="3"><name>demo_pkg</name><version>0.0.0'
        '</version><description>d</description><maintainer email="a@example.com">a</maintainer>'
        '<license>MIT</license><exec_depend>python3-numpy</exec_depend>'
        '<test_depend>python-crccheck-pip</test_depend></package>')
    holes = undeclared_test_imports(pkg / 'test', pkg)
    assert holes == {'python3-rosbags-pip': ['test/test_m.py']}
    with pytest.raises(AssertionError, match='unheard_of'):
        required_key('unheard_of')


def _pins(name: str) -> dict[str, str]:
    text = (ROOT / 'requirements' / name).read_text()
    return {m.group(1).lower(): m.group(2)
            for m in re.finditer(r'^([A-Za-z0-9_.-]+)==([^\s#]+)', text, re.M)}


def test_vehicle_pc_pins_are_the_tested_versions():
    # pingouin is older on purpose (Ubuntu's numpy 1.26; see requirements/vehicle-pc.txt)
    suite, vehicle = _pins('suite.txt'), _pins('vehicle-pc.txt')
    differ = {k: (v, suite[k]) for k, v in vehicle.items()
              if k in suite and v != suite[k] and k != 'pingouin'}
    assert not differ, f'vehicle-pc.txt pins other versions than suite.txt: {differ}'
    assert set(vehicle) - set(suite) == set(), set(vehicle) - set(suite)


def test_docker_image_installs_what_package_xml_declares():
    """The image takes its dependencies from rosdep, not from a hand-kept apt list."""
    text = (ROOT / 'docker' / 'Dockerfile').read_text()
    run = re.sub(r'\\\n', ' ', '\n'.join(ln for ln in text.splitlines()
                                         if not ln.lstrip().startswith('#')))
    assert 'rosdep install --from-paths src --ignore-src' in run
    assert 'requirements/vehicle-pc.txt' in run
    apt = ' '.join(re.findall(r'apt-get install[^&\n]*', run))
    hand = [k for pkg in PACKAGES for k in run_keys(pkg)
            if k.startswith('python3-') and re.search(rf'\b{re.escape(k)}\b', apt)]
    assert not hand, f'declared in package.xml, installed by hand in the Dockerfile: {hand}'
    ignore = (ROOT / '.dockerignore').read_text().split()
    assert {'.venv', 'ros2_ws', '.git'} <= set(ignore)
    assert not {'src', 'requirements', 'docker'} & set(ignore)
