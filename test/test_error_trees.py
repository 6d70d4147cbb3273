"""Error trees: one per package, and run_node tells a configuration error from a bug by type.

A configuration error of any package is one line on stderr and exit status 2; a ``KeyError``
(or a plain ``ValueError``) from a bug is a traceback, never "configuration error".
"""

import importlib
import os
from pathlib import Path
import subprocess
import sys

import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException

from road2track_core.errors import ConfigError
from road2track_ros import node_main

#: (module, error class) of each package's configuration errors.
#: A package raises the suite's one ``ConfigError`` itself, or a subclass with a name of its own.
PACKAGE_CONFIG_ERRORS = [
    ('road2track_core.errors', 'ConfigError'),
    ('experimenter_relay_node.errors', 'RelayConfigError'),
    ('misc_logger_node.errors', 'BeepError'),
    ('misc_logger_node.errors', 'ScriptError'),
    ('mpc_planner_node.pilot', 'PilotError'),
    ('road2track.demo', 'InputError'),
    ('motion_sickness.errors', 'SettingsError'),
    ('road2track.foxglove_view', 'AreaError'),
    ('road2track_ros.params', 'ParamError'),
    ('road2track_core.io.bag', 'BagError'),
    ('road2track_ros.domains', 'DomainError'),
    ('road2track_core.io.files', 'FileCheckError'),
    ('road2track_core.io.mcap_repair', 'McapReadError'),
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
    'road2track.foxglove_view': 'road2track.errors',
    'recorder_node.errors': 'recorder_node.errors',
    'recorder_node.recorder': 'recorder_node.errors',
    'recorder_node.replay': 'recorder_node.errors',
    'road2track_report.errors': 'road2track_report.errors',
    'road2track_core.can.errors': 'road2track_core.can.errors',
    'road2track_core.io.bag': 'road2track_core.errors',
    'road2track_ros.domains': 'road2track_core.errors',
    'road2track_core.io.files': 'road2track_core.errors',
    'road2track_core.io.mcap_repair': 'road2track_core.errors',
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


def test_run_node_takes_the_msdv_librarys_settings_error_as_a_configuration_error():
    from motion_sickness.errors import SettingsError

    def factory():
        raise SettingsError('weighting.x: expected wf, got wq')

    assert issubclass(SettingsError, ConfigError)
    assert node_main.run_node(factory, args=[]) == 2  # the suite's one ConfigError: one line


def test_run_node_takes_other_errors_only_when_named():
    class OtherError(ValueError):
        pass

    def factory():
        raise OtherError('weighting.x: expected wf, got wq')

    with pytest.raises(OtherError):  # not named: a bug as far as run_node knows
        node_main.run_node(factory, args=[])
    assert node_main.run_node(factory, args=[], config_errors=(OtherError,)) == 2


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


THREAD_SCRIPT = '''
import sys, threading, time
import rclpy
from road2track_ros.node_main import run_node
{error}
class N(rclpy.node.Node):
    def __init__(self):
        super().__init__('thread_death_test')
        threading.Thread(target=self._loop, name='sim-loop', daemon=True).start()
    def _loop(self):
        time.sleep(0.5)
        raise {raise_}
sys.exit(run_node(N, args=[]))
'''


@pytest.mark.parametrize('error, raise_, status, traceback', [
    ('', "ZeroDivisionError('step of 0 s')", 1, True),       # a bug: its traceback too
    ('from road2track_core.errors import ConfigError', "ConfigError('sim.x0_m: nan')", 1, False),
])
def test_a_thread_that_dies_ends_its_node_with_a_clear_message(error, raise_, status,
                                                               traceback):
    # before: the thread died, the process stayed up sending nothing, forever
    p = subprocess.run([sys.executable, '-c', THREAD_SCRIPT.format(error=error, raise_=raise_)],
                       env=os.environ, capture_output=True, text=True, timeout=60)
    assert p.returncode == status, p.stderr
    assert 'thread sim-loop died: ' in p.stderr and 'stopping the node' in p.stderr, p.stderr
    assert ('Traceback' in p.stderr) is traceback, p.stderr


@pytest.mark.parametrize('argv, needle', [
    (['--ros-arg', '-p', 'rate_hz:=5.0'], 'did you mean --ros-args?'),
    (['rate_hz:=5.0'], 'unexpected argument rate_hz:=5.0'),
    (['--ros-args', '-p', 'rate_hz'], 'bad ROS arguments'),
    (['--ros-args', '-p', 'rate_hz:=5.0', '--', 'extra'], 'unexpected argument extra'),
])
def test_run_node_refuses_what_ros_would_drop(argv, needle, capsys):
    built = []
    assert node_main.run_node(lambda: built.append(1), args=argv) == node_main.EXIT_CONFIG
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not built, 'the node was built'


def test_unknown_and_nan_parameters_are_refused_by_declare_all():
    from road2track_core.params import Param
    from road2track_ros.params import ParamError, declare_all

    rows = [Param('safety.max_speed_mps', 11.1, 'limit [m/s]', min_value=0.0, max_value=20.0),
            Param('sim.x0_m', 20.0, 'start X [m]'), Param('gain', [1.0, 2.0], 'gains'),
            Param('offset_m', float('nan'), 'offset, NaN: none [m]')]
    rclpy.init()
    try:
        for overrides, match in (
                ({'safety.max_sped_mps': 5.0}, 'unknown parameter safety.max_sped_mps '
                                              r'\(did you mean safety.max_speed_mps\?\)'),
                ({'sim.x0_m': float('nan')}, 'parameter sim.x0_m: expected a finite number'),
                ({'sim.x0_m': float('inf')}, 'parameter sim.x0_m: expected a finite number'),
                ({'gain': [1.0, float('nan')]}, r'parameter gain\[1\]: expected a finite')):
            from rclpy.parameter import Parameter

            node = rclpy.create_node('declare_test', parameter_overrides=[
                Parameter(k, value=v) for k, v in overrides.items()])
            try:
                with pytest.raises(ParamError, match=match):
                    declare_all(node, rows)
            finally:
                node.destroy_node()
        node = rclpy.create_node('declare_test', parameter_overrides=[
            Parameter('offset_m', value=float('nan')), Parameter('sim.x0_m', value=3.0)])
        try:  # NaN where the row's default is NaN ("not set"); every other value as given
            v = declare_all(node, rows)
            assert v['sim.x0_m'] == 3.0 and v['gain'] == [1.0, 2.0]
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_vehicle_sim_refuses_a_nan_start_before_its_thread_runs():
    p = subprocess.run([str(Path(sys.executable).parent / 'vehicle_sim_node'), '--ros-args',
                        '-p', 'sim.x0_m:=nan'], env=os.environ, capture_output=True, text=True,
                       timeout=60, stdin=subprocess.DEVNULL)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert lines == [lines[0]] and 'parameter sim.x0_m: expected a finite number, got nan' in \
        lines[0], p.stderr
