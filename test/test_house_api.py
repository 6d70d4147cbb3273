"""The house's public API: package faces, one ``ConfigError``, few imports inside functions.

* Every package ``__init__`` under ``src/`` declares ``__all__`` (its face: what the CLI and the
  other packages import), and every name in it resolves.
* Exactly one class in ``src/`` (outside the tests) is named ``ConfigError``:
  :class:`road2track_core.errors.ConfigError`. A package raises it, or a subclass with a name of
  its own where callers tell it apart (``motion_sickness``'s ``SettingsError``).
* Another package's code is imported through its face: a cross-package ``from pkg.mod import
  name`` where ``pkg``'s face names ``name`` fails, and the modules imported by module instead
  are the few in :data:`BY_MODULE`, each with its reason (rclpy, matplotlib, shapely, a node).
* At most :data:`MAX_LAZY_IMPORTS` imports of the suite's own modules stand inside functions,
  each with a ``# lazy: <reason>`` comment on its line or the line above (an optional
  dependency, a module kept free of rclpy, the CLI's one dispatch is ``importlib``).

Files are parsed with :mod:`ast`; only the ``__all__`` check imports the packages.
"""

import ast
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
#: The most in-function imports of the suite's own modules the house allows.
MAX_LAZY_IMPORTS = 30
_SKIP = {'build', 'install', 'log', '__pycache__', 'test'}


def _sources(src: Path = SRC) -> list[Path]:
    """Every ``.py`` of the packages under ``src`` (no tests, no colcon output)."""
    return [p for p in sorted(src.rglob('*.py'))
            if not _SKIP & set(p.relative_to(src).parts)]


def _suite_tops(src: Path = SRC) -> set[str]:
    """The top-level names of the suite's own packages (``src/<name>/``)."""
    return {p.name for p in src.iterdir() if p.is_dir()}


def _faces(src: Path = SRC) -> dict[str, Path]:
    """``{package: its __init__.py}`` of every Python package under ``src/<pkg>/<pkg>/``."""
    out = {}
    for p in _sources(src):
        parts = p.relative_to(src).parts
        if p.name == '__init__.py' and len(parts) > 2 and parts[0] == parts[1]:
            out['.'.join(parts[1:-1])] = p
    return out


def _declared_all(path: Path) -> list[str] | None:
    """The names of ``path``'s module-level ``__all__`` (None if it has none)."""
    for node in ast.parse(path.read_text(encoding='utf-8')).body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == '__all__' for t in targets):
            return list(ast.literal_eval(node.value))
    return None


def _missing_all(src: Path = SRC) -> list[str]:
    return [f'{path.relative_to(src.parent)}: no __all__'
            for _package, path in sorted(_faces(src).items()) if _declared_all(path) is None]


def _config_errors(src: Path = SRC) -> list[str]:
    """``file:line`` of every class named ``ConfigError``."""
    return [f'{p.relative_to(src.parent)}:{node.lineno}' for p in _sources(src)
            for node in ast.walk(ast.parse(p.read_text(encoding='utf-8')))
            if isinstance(node, ast.ClassDef) and node.name == 'ConfigError']


def _is_suite_import(node: ast.AST, tops: set[str]) -> bool:
    if isinstance(node, ast.Import):
        return any(a.name.split('.')[0] in tops for a in node.names)
    if isinstance(node, ast.ImportFrom):
        return bool(node.level) or (node.module or '').split('.')[0] in tops
    return False


def _lazy_imports(src: Path = SRC) -> list[tuple[str, bool]]:
    """``(file:line, has a '# lazy:' reason)`` of every suite import inside a function."""
    tops, out = _suite_tops(src), []
    for path in _sources(src):
        text = path.read_text(encoding='utf-8')
        lines = text.splitlines()
        functions = [n for n in ast.walk(ast.parse(text))
                     if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        seen = set()
        for fn in functions:
            for node in ast.walk(fn):
                if id(node) in seen or not _is_suite_import(node, tops):
                    continue
                seen.add(id(node))
                near = lines[max(node.lineno - 2, 0):node.end_lineno]
                reason = any('# lazy:' in line for line in near)
                out.append((f'{path.relative_to(src.parent)}:{node.lineno}', reason))
    return sorted(out)


def test_every_package_face_declares_all():
    bad = _missing_all()
    assert not bad, 'package faces without __all__:\n' + '\n'.join(bad)


@pytest.mark.parametrize('package', sorted(_faces()))
def test_every_name_of_a_face_resolves(package):
    names = _declared_all(_faces()[package]) or []
    module = importlib.import_module(package)
    missing = [n for n in names if not hasattr(module, n)]
    assert not missing, f'{package}.__all__ names what it does not define: {missing}'
    assert len(set(names)) == len(names), f'{package}.__all__ repeats a name'


def test_there_is_one_config_error():
    found = _config_errors()
    home = 'src/road2track_core/road2track_core/errors.py:'
    assert len(found) == 1 and found[0].startswith(home), \
        'expected one class ConfigError (road2track_core.errors), found:\n' + '\n'.join(found)


def test_few_imports_inside_functions_each_with_its_reason():
    found = _lazy_imports()
    print(f'in-function imports of the suite: {len(found)} (at most {MAX_LAZY_IMPORTS})')
    unexplained = [where for where, reason in found if not reason]
    assert len(found) <= MAX_LAZY_IMPORTS and not unexplained, (
        f'{len(found)} in-function imports of the suite (at most {MAX_LAZY_IMPORTS}); '
        f'{len(unexplained)} without a "# lazy: <reason>" comment:\n' + '\n'.join(unexplained))


#: Modules that other packages import by module, not through their package's face, and why.
BY_MODULE = {
    'road2track_core.area': 'the test area: shapely, loaded where an area is used',
    'road2track_core.vehicle': "the vehicle model: its state indices (IX, IY, ...) read as "
                               "the model's own names",
    'road2track_core.yamlio': 'the YAML reader: PyYAML, loaded where a file is read',
    'road2track_core.io.files': 'a namespace of the io face (files.check_outputs)',
    'road2track_core.io.bag': 'a namespace of the io face (bag.mcap_files)',
    'road2track_report.report': 'the report: matplotlib, kept out of the face',
    'road2track_ros.clock': 'rclpy: the ROS face stays free of it',
    'road2track_ros.diagnostics': 'rclpy messages: the ROS face stays free of them',
    'road2track_ros.node_main': 'rclpy: the ROS face stays free of it',
    'road2track_ros.stamps': 'rclpy messages: the ROS face stays free of them',
    'recorder_node.node': 'a node (rclpy): the CLI runs it in-process',
    'recorder_node.player_node': 'a node (rclpy): the CLI runs it in-process',
    'vehicle_sim_node.node': "a node (rclpy): the demo reads its parameter rows",
}


def _past_faces(src: Path = SRC) -> list[str]:
    """``file:line: what`` of every cross-package import that goes past a face.

    A ``from pkg.mod import names`` in another package is past a face when ``pkg.mod`` is a
    module (not a package face) and either its package's face names every one of ``names`` or
    ``pkg.mod`` is not in :data:`BY_MODULE`.
    """
    faces = {package: set(_declared_all(path) or []) for package, path in _faces(src).items()}
    bad = []
    for path in _sources(src):
        own = path.relative_to(src).parts[1]
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                modules = [(node.module, [a.name for a in node.names])]
            elif isinstance(node, ast.Import):
                modules = [(a.name, []) for a in node.names]
            else:
                continue
            for module, names in modules:
                package = module.rpartition('.')[0]
                if module.split('.')[0] == own or module in faces or package not in faces:
                    continue
                where = f'{path.relative_to(src.parent)}:{node.lineno}'
                if names and set(names) <= faces[package]:
                    bad.append(f'{where}: {module} -> from {package} import {", ".join(names)}')
                elif module not in BY_MODULE:
                    bad.append(f'{where}: {module} is not imported through {package}, and '
                               'not listed in BY_MODULE')
    return sorted(bad)


def test_other_packages_are_imported_through_their_faces():
    bad = _past_faces()
    assert not bad, 'imports past a package face:\n' + '\n'.join(bad)


def test_the_face_check_sees_an_import_past_a_face(tmp_path):
    src = tmp_path / 'src'
    files = {
        'a_pkg/a_pkg/__init__.py': '__all__ = ["x"]\nfrom a_pkg.m import x\n',
        'a_pkg/a_pkg/m.py': 'x = 1\ny = 2\n',
        'a_pkg/a_pkg/own.py': 'from a_pkg.m import x\n',            # its own package: fine
        'b_pkg/b_pkg/__init__.py': '__all__ = []\n',
        'b_pkg/b_pkg/k.py': ('from a_pkg import x\nfrom a_pkg.m import x\n'
                             'from a_pkg.m import y\nimport a_pkg.m\n'),
    }
    for rel, text in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)
    assert _past_faces(src) == [
        'src/b_pkg/b_pkg/k.py:2: a_pkg.m -> from a_pkg import x',
        'src/b_pkg/b_pkg/k.py:3: a_pkg.m is not imported through a_pkg, and not listed in '
        'BY_MODULE',
        'src/b_pkg/b_pkg/k.py:4: a_pkg.m is not imported through a_pkg, and not listed in '
        'BY_MODULE']
    for module, reason in BY_MODULE.items():   # every exception is a module that exists
        assert (SRC / module.split('.')[0] / (module.replace('.', '/') + '.py')).is_file(), module
        assert reason


#: The largest module and class the house allows outside the tests [lines].
MAX_MODULE_LINES, MAX_CLASS_LINES = 800, 400


def _oversized(src: Path = SRC) -> list[str]:
    """``path: N lines`` of every module over MAX_MODULE_LINES, class over MAX_CLASS_LINES."""
    bad = []
    for p in _sources(src):
        text = p.read_text(encoding='utf-8')
        where = p.relative_to(src.parent)
        if len(text.splitlines()) > MAX_MODULE_LINES:
            bad.append(f'{where}: {len(text.splitlines())} lines')
        bad += [f'{where}:{node.lineno} class {node.name}: '
                f'{node.end_lineno - node.lineno + 1} lines'
                for node in ast.walk(ast.parse(text)) if isinstance(node, ast.ClassDef)
                and node.end_lineno - node.lineno + 1 > MAX_CLASS_LINES]
    return bad


def test_no_module_over_800_lines_and_no_class_over_400():
    bad = _oversized()
    assert not bad, 'too large:\n' + '\n'.join(bad)


def test_the_size_check_sees_a_large_module_and_class(tmp_path):
    pkg = tmp_path / 'src' / 'a_pkg' / 'a_pkg'
    pkg.mkdir(parents=True)
    (pkg / 'big.py').write_text('x = 1\n' * 801)
    (pkg / 'klass.py').write_text('class K:\n' + '    y = 1\n' * 400)
    (pkg / 'fine.py').write_text('class F:\n' + '    y = 1\n' * 399)
    assert _oversized(tmp_path / 'src') == ['src/a_pkg/a_pkg/big.py: 801 lines',
                                            'src/a_pkg/a_pkg/klass.py:1 class K: 401 lines']


def test_the_checks_see_faces_config_errors_and_lazy_imports(tmp_path):
    src = tmp_path / 'src'
    files = {
        'a_pkg/a_pkg/__init__.py': '"""A."""\n',
        'a_pkg/a_pkg/sub/__init__.py': '__all__ = ["x"]\nx = 1\n',
        'a_pkg/a_pkg/errors.py': 'class ConfigError(ValueError):\n    pass\n',
        'a_pkg/a_pkg/m.py': ('import os\n\n\ndef f():\n    import json\n'
                             '    from a_pkg import sub  # lazy: a reason\n'
                             '    # lazy: on the line above\n    from . import errors\n\n\n'
                             'class C:\n    def g(self):\n        import b_pkg.y\n'),
        'a_pkg/test/test_m.py': 'class ConfigError(Exception):\n    pass\n',  # tests: left out
        'b_pkg/b_pkg/__init__.py': '__all__: list[str] = []\n',
        'b_pkg/b_pkg/errors.py': 'class ConfigError(Exception):\n    pass\n',
    }
    for rel, text in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)
    assert sorted(_faces(src)) == ['a_pkg', 'a_pkg.sub', 'b_pkg']
    assert _missing_all(src) == ['src/a_pkg/a_pkg/__init__.py: no __all__']
    assert _config_errors(src) == ['src/a_pkg/a_pkg/errors.py:1', 'src/b_pkg/b_pkg/errors.py:1']
    assert _lazy_imports(src) == [('src/a_pkg/a_pkg/m.py:13', False),
                                  ('src/a_pkg/a_pkg/m.py:6', True),
                                  ('src/a_pkg/a_pkg/m.py:8', True)]
