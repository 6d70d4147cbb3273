"""Error trees: one per package, and run_node tells a configuration error from a bug by type.

A configuration error of any package is one line on stderr and exit status 2; a ``KeyError``
(or a plain ``ValueError``) from a bug is a traceback, never "configuration error".
"""

import importlib
import os
import subprocess
import sys

import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException

from road2track_core.errors import ConfigError
from road2track_ros import node_main

#: (module, error class) of each package's configuration errors.
PACKAGE_CONFIG_ERRORS = [
    ('can_bridge_node.errors', 'ConfigError'),
    ('experimenter_relay_node.errors', 'RelayConfigError'),
    ('misc_logger_node.errors', 'ConfigError'),
    ('misc_logger_node.errors', 'BeepError'),
    ('misc_logger_node.errors', 'ScriptError'),
    ('mpc_planner_node.errors', 'ConfigError'),
    ('msdv_monitor_node.errors', 'ConfigError'),
    ('road2track.errors', 'ConfigError'),
    ('recorder_node.errors', 'ConfigError'),
    ('road2track_core.io.bag', 'BagError'),
    ('road2track_ros.domains', 'DomainError'),
    ('road2track_core.io.files', 'FileCheckError'),
    ('road2track_core.io.mcap_io', 'McapReadError'),
    ('vehicle_sim_node.errors', 'ConfigError'),
    ('vehicle_sim_node.errors', 'ClockConfigError'),
]

#: module -> its package's error base (each error of the package derives from it).
PACKAGE_TREES = {
    'can_bridge_node.errors': 'can_bridge_node.errors',
    'experimenter_relay_node.errors': 'experimenter_relay_node.errors',
    'experimenter_relay_node.pipe': 'experimenter_relay_node.errors',
    'experimenter_relay_node.policy': 'experimenter_relay_node.errors',
    'misc_logger_node.beep': 'misc_logger_node.errors',
    'misc_logger_node.output': 'misc_logger_node.errors',
    'misc_logger_node.scripted': 'misc_logger_node.errors',
    'misc_logger_node.session': 'misc_logger_node.errors',
    'motion_sickness.misc': 'motion_sickness.errors',
    'motion_sickness.errors': 'motion_sickness.errors',
    'msdv_monitor_node.errors': 'msdv_monitor_node.errors',
    'road2track.bringup.launch': 'road2track.errors',
    'road2track.bringup.launch_xml': 'road2track.errors',
    'road2track.demo': 'road2track.errors',
    'recorder_node.errors': 'recorder_node.errors',
    'recorder_node.recorder': 'recorder_node.errors',
    'recorder_node.replay': 'recorder_node.errors',
    'road2track_core.can.errors': 'road2track_core.can.errors',
    'road2track_core.io.bag': 'road2track_core.errors',
    'road2track_ros.domains': 'road2track_core.errors',
    'road2track_core.io.files': 'road2track_core.errors',
    'road2track_core.io.mcap_io': 'road2track_core.errors',
    'vehicle_sim_node.sim': 'vehicle_sim_node.errors',
    'vehicle_sim_node.sim_clock': 'vehicle_sim_node.errors',
}


def _error_classes(module):
    """Return the error classes in ``module``'s namespace that its own package defines."""
    package = module.__name__.split('.')[0] + '.'
    return [c for c in vars(module).values() if isinstance(c, type)
            and issubclass(c, Exception) and c.__module__.startswith(package)]


@pytest.mark.parametrize('module', sorted(PACKAGE_TREES))
def test_every_error_of_a_package_is_in_its_tree(module):
    mod = importlib.import_module(module)
    base = importlib.import_module(PACKAGE_TREES[module]).Error
    classes = _error_classes(mod)
    assert classes, f'{module} defines no errors'
    for cls in classes:
        assert issubclass(cls, base), f'{module}.{cls.__name__} is outside {base.__module__}.Error'
        assert cls is base or any(issubclass(cls, std) for std in (
            ValueError, OSError, LookupError, RuntimeError)), \
            f'{cls.__name__} does not also inherit a stdlib error'


def test_no_error_shadows_a_builtin():
    import builtins

    for module in set(PACKAGE_TREES) | {'mpc_planner_node.reference', 'recorder_node.recorder'}:
        mod = importlib.import_module(module)
        shadowing = [n for n in vars(mod) if isinstance(getattr(builtins, n, None), type)
                     and issubclass(getattr(builtins, n), BaseException)
                     and vars(mod)[n] is not getattr(builtins, n)]
        assert not shadowing, f'{module} shadows the builtin {shadowing}'


@pytest.mark.parametrize('module, name', PACKAGE_CONFIG_ERRORS)
def test_run_node_reports_each_package_config_error_in_one_line(module, name, capsys):
    cls = getattr(importlib.import_module(module), name)
    assert issubclass(cls, ConfigError)
    try:
        err = cls(f'{name}: expected a thing,\ngot another')
    except TypeError:  # FrameError-like signatures are not configuration errors
        pytest.fail(f'{module}.{name} cannot be raised with a message')

    def factory():
        raise err

    assert node_main.run_node(factory, args=[]) == node_main.EXIT_CONFIG
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    assert 'configuration error: ' in lines[0]
    assert lines[0].endswith(f'{name}: expected a thing,; got another')


def test_run_node_reports_an_out_of_range_override_and_a_missing_file(tmp_path, capsys):
    from road2track_core.params import Param
    from road2track_ros.params import declare_all

    def bad_override():
        node = rclpy.create_node('error_tree_test')
        try:
            declare_all(node, [Param('rate_hz', 1.0, 'rate [Hz]', min_value=0.1,
                                     max_value=10.0)])
        finally:
            node.destroy_node()

    args = ['--ros-args', '-p', 'rate_hz:=99.0']
    assert node_main.run_node(bad_override, args=args) == node_main.EXIT_CONFIG
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and 'configuration error' in err[0] and 'rate_hz' in err[0], err

    def missing():
        open(tmp_path / 'nope.yaml')

    assert node_main.run_node(missing, args=[]) == node_main.EXIT_CONFIG
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and 'nope.yaml' in err[0], err
    assert InvalidParameterValueException in node_main.CONFIG_ERRORS or issubclass(
        InvalidParameterValueException, node_main.CONFIG_ERRORS)


def test_run_node_takes_the_pure_libraries_errors_when_named():
    from motion_sickness.errors import ConfigError as MsConfigError

    def factory():
        raise MsConfigError('weighting.x: expected wf, got wq')

    with pytest.raises(MsConfigError):  # not named: a bug as far as run_node knows
        node_main.run_node(factory, args=[])
    assert node_main.run_node(factory, args=[], config_errors=(MsConfigError,)) == 2


SCRIPT = '''
import sys
from road2track_ros.node_main import run_node
def factory():
    {body}
sys.exit(run_node(factory, args=[]))
'''


@pytest.mark.parametrize('body', [
    "raise KeyError('axis')",
    "{}['axis']",
    "int('x')",
])
def test_a_bug_is_a_traceback_not_a_configuration_error(body):
    p = subprocess.run([sys.executable, '-c', SCRIPT.format(body=body)], env=os.environ,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1, p.stderr
    assert 'Traceback' in p.stderr and 'configuration error' not in p.stderr, p.stderr


def test_a_package_config_error_exits_2_in_one_line_as_a_process():
    body = ("from misc_logger_node.errors import ConfigError\n"
            "    raise ConfigError('session.participant_id is required')")
    p = subprocess.run([sys.executable, '-c', SCRIPT.format(body=body)], env=os.environ,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.splitlines() == [
        '-c: configuration error: session.participant_id is required'], p.stderr
