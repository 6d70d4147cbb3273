"""Code shape: functions outside the tests stay under 50 lines.

A ratchet: :data:`LONG` lists the functions (``path``, qualified name) that are still longer; the
test checks the list exactly, so a new long function fails, and splitting one fails until it is
removed from the list. Length is from the ``def`` line to the function's last line.
``python test/test_code_shape.py`` prints the current list.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ('src', 'benchmarks', 'scripts')
MAX_LINES = 50

#: Functions still longer than MAX_LINES (to split; remove a row when it is).
LONG: set[tuple[str, str]] = set()  # none left; a new long function fails the test


def long_functions(root: Path = ROOT) -> dict[tuple[str, str], int]:
    """Return ``{(path, qualified name): lines}`` of the functions over MAX_LINES."""
    found = {}
    for folder in FOLDERS:
        for f in sorted((root / folder).rglob('*.py')):
            rel = f.relative_to(root)
            if 'test' in rel.parts or rel.name.startswith('test_') or rel.name == 'conftest.py':
                continue
            _walk(ast.parse(f.read_text(encoding='utf-8')), '', rel.as_posix(), found)
    return found


def _walk(node: ast.AST, prefix: str, path: str, found: dict) -> None:
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = child.end_lineno - child.lineno + 1
            if lines > MAX_LINES:
                found[(path, prefix + child.name)] = lines
            _walk(child, f'{prefix}{child.name}.', path, found)
        elif isinstance(child, ast.ClassDef):
            _walk(child, f'{prefix}{child.name}.', path, found)
        else:
            _walk(child, prefix, path, found)


def test_no_new_long_function_and_the_list_is_current():
    found = long_functions()
    new = sorted(f'{p}: {q} ({found[(p, q)]} lines)' for p, q in set(found) - LONG)
    fixed = sorted(f'{p}: {q}' for p, q in LONG - set(found))
    assert not new, 'functions over 50 lines (split them):\n' + '\n'.join(new)
    assert not fixed, 'no longer over 50 lines (remove from LONG):\n' + '\n'.join(fixed)


def test_the_measure(tmp_path):
    src = tmp_path / 'src' / 'pkg'
    src.mkdir(parents=True)
    body = '\n'.join(f'    x{i} = {i}' for i in range(50))
    (src / 'm.py').write_text(f'def short():\n{body[:-30]}\n\n\nclass C:\n    def long(self):\n'
                              + '\n'.join(f'        y{i} = {i}' for i in range(50)) + '\n')
    (tmp_path / 'src' / 'pkg' / 'test').mkdir()
    (src / 'test' / 'test_m.py').write_text(f'def test_long():\n{body}\n')
    assert long_functions(tmp_path) == {('src/pkg/m.py', 'C.long'): 51}


if __name__ == '__main__':  # print the current list, to paste into LONG
    for key in sorted(long_functions()):
        print(f'    {key!r},')
