"""The whole repository passes ruff (configured in pyproject.toml like ament_flake8.ini)."""

from pathlib import Path
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = shutil.which('ruff', path=str(Path(sys.executable).parent)) or shutil.which('ruff')
    assert ruff, 'ruff is not installed (scripts/setup.sh installs it into .venv)'
    proc = subprocess.run([ruff, 'check', '--no-cache', str(ROOT)], capture_output=True,
                          text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
