"""The setup step is idempotent and the entry points need no sourcing."""

import os
from pathlib import Path
import subprocess
import time

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = ROOT / '.venv' / 'bin'


def _clean_env():
    """The environment of a new shell: nothing ROS-related set."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('AMENT_', 'ROS_', 'RMW_', 'COLCON_', 'CMAKE_PREFIX', '_ROS_'))
           and k not in ('LD_LIBRARY_PATH', 'PYTHONPATH', 'ROAD2TRACK_ROOT')}
    env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    return env


def test_second_setup_run_does_nothing():
    t0 = time.monotonic()
    proc = subprocess.run(['bash', str(ROOT / 'scripts' / 'setup.sh')], capture_output=True,
                          text=True, timeout=600)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith('[setup]')]
    # Nothing changed since the run that started this test session: every stage is skipped.
    assert lines == [f'[setup] ready: {VENV_BIN / "road2track"}'], proc.stderr
    print(f'second setup run: {elapsed:.2f} s')


def test_road2track_help_from_root_without_sourcing():
    proc = subprocess.run([str(VENV_BIN / 'road2track'), '--help'], cwd='/', env=_clean_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'usage: road2track' in proc.stdout


def test_venv_python_imports_the_suite_without_sourcing():
    code = ('import rclpy, road2track_interfaces.msg as m, road2track_core.io as io; '
            'print(m.Plan.__name__, rclpy.get_rmw_implementation_identifier())')
    proc = subprocess.run([str(VENV_BIN / 'python'), '-c', code], cwd='/', env=_clean_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['Plan', 'rmw_fastrtps_cpp']
