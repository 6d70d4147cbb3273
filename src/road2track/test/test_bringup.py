"""The process launcher (no ROS): commands, parameter files, dead nodes, stop order; the
launch files (ROS 2 XML launch format) and the launcher's interpreter of them."""

import os
from pathlib import Path
import re
import stat
import sys
import textwrap

import pytest
import yaml

from road2track.bringup import launch

FAKE = textwrap.dedent('''\
    #!{python}
    import signal, sys, time
    def bye(*_):
        print('stopped by', sys.argv[0].rsplit('/', 1)[-1], flush=True)
        with open({order!r}, 'a') as f:
            f.write(sys.argv[0].rsplit('/', 1)[-1] + '\\n')
        sys.exit(0)
    # the handler first: a test that waits for 'args' may send SIGINT at once
    signal.signal(signal.SIGINT, bye)
    print('args', ' '.join(sys.argv[1:]), flush=True)
    if '--die' in sys.argv:
        print('fatal: cannot open the bus', flush=True)
        sys.exit(3)
    while True:
        time.sleep(0.05)
''')


@pytest.fixture
def fake_bin(tmp_path, monkeypatch):
    bindir = tmp_path / 'bin'
    bindir.mkdir()
    order = tmp_path / 'order.txt'
    for name in ('node_a', 'node_b', 'node_c'):
        p = bindir / name
        p.write_text(FAKE.format(python=sys.executable, order=str(order)))
        p.chmod(p.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv('PATH', f'{bindir}{os.pathsep}{os.environ["PATH"]}')
    return bindir, order


def test_params_file_is_ros_format(tmp_path):
    f = launch.write_params_file(tmp_path / 'x.yaml', {'sim.x0_m': 15.0, 'bus.remote_url':
                                                       'ws://127.0.0.1:5/', 'axes': ['x', 'y']})
    doc = yaml.safe_load(f.read_text())
    assert doc == {'/**': {'ros__parameters': {'sim.x0_m': 15.0, 'axes': ['x', 'y'],
                                                'bus.remote_url': 'ws://127.0.0.1:5/'}}}


def test_missing_executable_and_params_file_are_named(tmp_path):
    with pytest.raises(launch.LaunchError, match='no_such_node_xyz.*pkg'):
        launch.find_executable('no_such_node_xyz', 'pkg')
    lau = launch.Launcher(tmp_path)
    with pytest.raises(launch.LaunchError, match='missing.yaml'):
        lau.command(launch.NodeSpec('x', 'python3', 'p', (tmp_path / 'missing.yaml',)))


def test_start_check_and_stop_in_order(tmp_path, fake_bin):
    _, order = fake_bin
    base = tmp_path / 'base.yaml'
    base.write_text('/**:\n  ros__parameters: {}\n')
    with launch.Launcher(tmp_path / 'logs') as lau:
        for name in ('node_a', 'node_b', 'node_c'):
            lau.start(launch.NodeSpec(name, name, 'pkg', (base,), {'k': 1}))
        with pytest.raises(launch.LaunchError, match='already running'):
            lau.start(launch.NodeSpec('node_a', 'node_a', 'pkg'))
        import time

        time.sleep(0.8)
        lau.check()  # nobody died
        codes = lau.stop_all(last=('node_a',))
    assert codes == {'node_c': 0, 'node_b': 0, 'node_a': 0}
    assert order.read_text().split() == ['node_c', 'node_b', 'node_a']
    log = (tmp_path / 'logs' / 'node_b.log').read_text()
    assert f'--params-file {base}' in log
    assert f'--params-file {tmp_path / "logs" / "node_b.params.yaml"}' in log
    assert yaml.safe_load((tmp_path / 'logs' / 'node_b.params.yaml').read_text()) == {
        '/**': {'ros__parameters': {'k': 1}}}


def test_a_dead_critical_node_is_reported_with_its_log(tmp_path, fake_bin):
    lau = launch.Launcher(tmp_path / 'logs')
    lau.start(launch.NodeSpec('extra', 'node_c', 'pkg', critical=False,
                              parameters={'x': 1}))
    spec = launch.NodeSpec('bridge', 'node_a', 'pkg')
    # a node whose command line makes it exit at once
    lau.command = lambda s, orig=lau.command: orig(s) + (['--die'] if s.name == 'bridge'
                                                         else [])
    r = lau.start(spec)
    r.process.wait(10)
    with pytest.raises(launch.LaunchError) as e:
        lau.check()
    assert 'bridge exited with status 3' in str(e.value)
    assert 'cannot open the bus' in str(e.value)
    lau.check()  # reported once
    import time

    deadline = time.monotonic() + 20  # a loaded machine: wait until extra handles SIGINT
    # ('args' is printed once its handler is installed)
    while 'args' not in lau.tail('extra') and time.monotonic() < deadline:
        time.sleep(0.1)
    assert lau.stop_all() == {'bridge': 3, 'extra': 0}


def test_config_dir_has_every_demo_file():
    d = launch.config_dir('demo')
    names = {p.name for p in Path(d).iterdir()}
    assert {'recorder_node.yaml', 'can_bridge_node.yaml', 'vehicle_sim_node.yaml',
            'mpc_planner_node.yaml', 'msdv_monitor_node.yaml', 'misc_logger_node.yaml',
            'scripted_participant.yaml', 'mapping_demo.yaml'} <= names
    for n in names - {'mapping_demo.yaml'}:
        doc = yaml.safe_load((Path(d) / n).read_text())
        assert list(doc) == ['/**'] and 'ros__parameters' in doc['/**'], n


@pytest.mark.parametrize('module, file', [
    ('recorder_node.node', 'recorder_node.yaml'),
    ('recorder_node.player_node', 'player_node.yaml')])
def test_shipped_node_config_lists_every_parameter_with_its_default(module, file):
    import importlib

    params = {p.name: p.default for p in importlib.import_module(module).PARAMS}
    from ament_index_python.packages import get_package_share_directory

    cfg = Path(get_package_share_directory('recorder_node')) / 'config' / file
    doc = yaml.safe_load(cfg.read_text())['/**']['ros__parameters']
    assert doc == params


# -- launch files -----------------------------------------------------------------------------
# Tags, attributes and substitutions of the ROS 2 XML launch format in Jazzy, as the parse()
# methods of ros2/launch (launch/actions/*.py, jazzy branch) and ros2/launch_ros
# (launch_ros/actions/node.py) read them; launch_xml rejects any other attribute or child
# (Entity.assert_entity_completely_parsed). launch_xml has no XSD, so this table is the schema.
_EXEC = {'cmd', 'cwd', 'name', 'launch-prefix', 'output', 'respawn', 'respawn_max_retries',
         'respawn_delay', 'sigkill_timeout', 'sigterm_timeout', 'shell', 'emulate_tty',
         'on_exit', 'if', 'unless'}
JAZZY_XML = {
    'launch': set(),
    'arg': {'name', 'default', 'description'},
    'let': {'name', 'value', 'if', 'unless'},
    'group': {'scoped', 'forwarding', 'if', 'unless'},
    'include': {'file', 'if', 'unless'},
    'executable': _EXEC,
    'node': (_EXEC - {'cmd'}) | {'pkg', 'exec', 'name', 'namespace', 'args', 'ros_args',
                                 'exec_name', 'node-name'},
    'set_env': {'name', 'value', 'if', 'unless'},
    'log': {'message', 'if', 'unless'},
}
JAZZY_CHILDREN = {
    ('arg', 'choice'): {'value'},
    ('include', 'arg'): {'name', 'value'},
    ('group', 'keep'): {'name', 'value'},
    ('node', 'param'): {'name', 'value', 'type', 'from', 'allow_substs'},
    ('node', 'remap'): {'from', 'to'},
    ('node', 'env'): {'name', 'value'},
    ('executable', 'env'): {'name', 'value'},
}
JAZZY_SUBSTITUTIONS = {'var', 'env', 'find-pkg-share', 'find-pkg-prefix', 'exec-in-pkg',
                       'find-exec', 'dirname', 'filename', 'anon', 'command', 'eval', 'not',
                       'and', 'or', 'equals', 'not-equals', 'if', 'file-content', 'param'}
SRC = Path(__file__).resolve().parents[2]
INSTALL = SRC.parent / 'ros2_ws' / 'install'
LAUNCH_FILES = sorted(SRC.glob('*/launch/*.launch.xml'))


def _check_jazzy(el, parent=None, where=''):
    where = f'{where}/{el.tag}'
    if parent is None or parent.tag in ('launch', 'group'):
        assert el.tag in JAZZY_XML, f'{where}: no such launch_xml action'
        allowed = JAZZY_XML[el.tag]
    else:
        assert (parent.tag, el.tag) in JAZZY_CHILDREN, f'{where}: not a child of {parent.tag}'
        allowed = JAZZY_CHILDREN[(parent.tag, el.tag)]
    assert set(el.attrib) <= allowed, f'{where}: unknown attributes {set(el.attrib) - allowed}'
    for value in el.attrib.values():
        for kind in re.findall(r'\$\(([a-z-]+)', value):
            assert kind in JAZZY_SUBSTITUTIONS, f'{where}: no substitution $({kind})'
    for c in el:
        _check_jazzy(c, el, where)


def test_there_are_launch_files_and_they_are_installed():
    names = {p.name for p in LAUNCH_FILES}
    assert {'vehicle.launch.xml', 'laptop.launch.xml', 'demo.launch.xml'} <= names
    for p in LAUNCH_FILES:
        installed = INSTALL / 'share' / p.parts[-3] / 'launch' / p.name
        assert installed.read_text() == p.read_text(), installed


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_uses_only_the_jazzy_xml_launch_format(path):
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    assert root.tag == 'launch'
    _check_jazzy(root)


def _vehicle(**args):
    from road2track.bringup import launch_xml

    base = {'plan_file': '/data/plans/route.mcap', 'participant': 'P33',
            'condition': 'test-track', 'session': 2}
    return launch_xml.load(launch_xml.launch_file('road2track', 'vehicle.launch.xml'),
                           {**base, **args})


def test_vehicle_launch_file_starts_the_vehicle_graph_with_its_arguments(tmp_path):
    nodes = {n.name: n for n in _vehicle(mapping='mapping_vw_mqb.yaml')}
    assert list(nodes) == ['recorder', 'can_bridge_node', 'mpc_planner', 'msdv_monitor',
                           'misc_logger', 'experimenter_relay']
    bridge = nodes['can_bridge_node']
    assert bridge.package == 'can_bridge_node' and bridge.executable == 'can_bridge_node'
    assert bridge.params_files == (INSTALL / 'share' / 'can_bridge_node' / 'config'
                                   / 'can_bridge_node.yaml',)
    assert dict(bridge.parameters) == {
        'bus.interface': 'socketcan', 'bus.channel': 'can0',
        'bus.remote_url': 'ws://127.0.0.1:54701/', 'mapping.file': 'mapping_vw_mqb.yaml',
        'plan.expected_file': '/data/plans/route.mcap', 'plan.expected_sha256': '',
        'lifecycle.autostart': True, 'use_sim_time': False}
    misc = nodes['misc_logger']
    assert misc.parameters['session.session_number'] == 2
    assert misc.parameters['session.participant_id'] == 'P33'
    assert misc.prefix == ()   # no terminal by default: it starts on a headless PC too
    assert nodes['experimenter_relay'].parameters == {'use_sim_time': False,
                                                      'experimenter.domain_id': 73}
    assert not nodes['experimenter_relay'].critical and bridge.critical
    cmd = launch.Launcher(tmp_path).command(misc)
    assert cmd[:4] == [str(Path(sys.executable).parent / 'misc_logger_node'), '--ros-args',
                       '-r', '__node:=misc_logger']
    # the terminal UI is an option
    (ui,) = [n for n in _vehicle(misc_prefix='xterm -e') if n.name == 'misc_logger']
    cmd = launch.Launcher(tmp_path).command(ui)
    assert cmd[:3] == ['xterm', '-e', str(Path(sys.executable).parent / 'misc_logger_node')]
    # the documented switches
    names = [n.name for n in _vehicle(with_misc='false', with_relay='false')]
    assert names == ['recorder', 'can_bridge_node', 'mpc_planner', 'msdv_monitor']


@pytest.mark.ros
def test_the_default_misc_logger_starts_and_beats_with_no_terminal(tmp_path):
    """The vehicle file's MISC logger, as its defaults start it, on a PC without a display or
    a terminal (no DISPLAY, no TERM, stdin /dev/null, no controlling terminal): it runs and
    beats on misc/heartbeat, the heartbeat the bridge drives by."""
    import time

    import rclpy

    from road2track_interfaces.msg import SessionInfo
    from road2track_ros import names, qos

    (misc,) = [n for n in _vehicle(misc_dir=str(tmp_path / 'misc'), run_id='P33-headless')
               if n.name == 'misc_logger']
    env = {k: v for k, v in os.environ.items()
           if k not in ('DISPLAY', 'WAYLAND_DISPLAY', 'TERM', 'XAUTHORITY')}
    beats = []
    rclpy.init()
    probe = rclpy.create_node('headless_probe')
    probe.create_subscription(SessionInfo, names.MISC_HEARTBEAT, beats.append, qos.STATUS)
    with launch.Launcher(tmp_path / 'logs', env=env) as lau:
        running = lau.start(misc)
        try:
            deadline = time.monotonic() + 60
            while (len(beats) < 10 and time.monotonic() < deadline
                   and running.process.poll() is None):
                rclpy.spin_once(probe, timeout_sec=0.1)
            assert running.process.poll() is None, lau.tail('misc_logger', 30)
            assert len(beats) >= 10, lau.tail('misc_logger', 30)
            assert beats[-1].run_id == 'P33-headless' and beats[-1].state == 'running'
            assert 'terminal UI off' in lau.tail('misc_logger', 60)
        finally:
            probe.destroy_node()
            rclpy.try_shutdown()
        assert lau.stop_all() == {'misc_logger': 0}, lau.tail('misc_logger', 30)


def test_every_launched_node_is_a_ros2_run_executable_and_its_params_exist():
    """Each <node pkg exec> is ``install/lib/<pkg>/<exec>`` (what ros2 run and ros2 launch
    start), every params file exists, and every parameter set is one the node declares (ROS
    ignores unknown ones silently)."""
    from importlib import import_module
    from importlib.metadata import entry_points

    from road2track.bringup import launch_xml
    from road2track_core.params import Param

    eps = {e.name: e.value for e in entry_points(group='console_scripts')}
    demo_args = {'plan_file': '/p.mcap', 'bus_remote_url': 'ws://127.0.0.1:1/', 'x0_m': 1,
                 'y0_m': 2, 'psi0_rad': 0, 'planned_duration_s': 30, 'recording': '/r',
                 'misc_dir': '/m'}
    nodes = _vehicle() + launch_xml.load(
        launch_xml.launch_file('road2track', 'demo.launch.xml'), demo_args)
    for n in nodes:
        exe = INSTALL / 'lib' / n.package / n.executable
        assert exe.is_file() and os.access(exe, os.X_OK), exe
        for f in n.params_files:
            assert Path(f).is_file(), f
        mod = import_module(eps[n.executable].split(':')[0])
        declared = {p.name for p in mod.PARAMS} | {
            p.name for p in vars(mod).values() if isinstance(p, Param)} | {
            'use_sim_time'}  # every rclpy node declares it
        assert set(n.parameters) <= declared, (n.name, set(n.parameters) - declared)


def test_ros2_run_road2track_layout():
    """``ros2 run road2track road2track`` runs ``install/lib/road2track/road2track``."""
    import subprocess

    exe = INSTALL / 'lib' / 'road2track' / 'road2track'
    assert (INSTALL / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'road2track').is_file()
    proc = subprocess.run([str(exe), 'watch', '--help'], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'usage: road2track watch' in proc.stdout


def test_use_sim_time_argument_reaches_every_node_false_by_default():
    """``use_sim_time`` is a launch argument of the vehicle and demo files (ros2/launch's
    ``<arg name="use_sim_time" default="false"/>``), passed to every node as a bool."""
    from road2track.bringup import launch_xml

    demo_args = {'plan_file': '/p.mcap', 'bus_remote_url': 'ws://127.0.0.1:1/', 'x0_m': 1,
                 'y0_m': 2, 'psi0_rad': 0, 'planned_duration_s': 30, 'recording': '/r',
                 'misc_dir': '/m'}
    demo = launch_xml.launch_file('road2track', 'demo.launch.xml')
    for nodes, want in ((_vehicle(), False), (_vehicle(use_sim_time='true'), True),
                        (launch_xml.load(demo, demo_args), False),
                        (launch_xml.load(demo, {**demo_args, 'use_sim_time': True}), True)):
        assert len(nodes) >= 6
        for n in nodes:
            assert n.parameters['use_sim_time'] is want, (n.name, n.parameters)
    names = [n.name for n in launch_xml.load(demo, {**demo_args, 'use_sim_time': True})]
    assert {'vehicle_sim_node', 'can_bridge_node', 'mpc_planner', 'msdv_monitor',
            'misc_logger', 'recorder', 'scripted_participant'} <= set(names)
    with pytest.raises(launch_xml.LaunchFileError, match="'maybe' is not"):
        _vehicle(use_sim_time='maybe')


def test_laptop_launch_file_runs_the_watch_view(tmp_path):
    from road2track.bringup import launch_xml

    (n,) = launch_xml.load(launch_xml.launch_file('road2track', 'laptop.launch.xml'),
                           {'domain_id': 80})
    assert not n.ros and n.critical
    assert launch.Launcher(tmp_path).command(n) == [
        launch.find_executable('road2track', 'road2track'), 'watch', '--domain-id', '80',
        '--rate', '2.0']


@pytest.mark.parametrize('xml, error', [
    ('<launch><timer period="1"/></launch>', 'tag <timer> is not supported'),
    ('<launch><node pkg="a" exec="b" respawn="true"/></launch>', "'respawn'"),
    ('<launch><node pkg="a" exec="b"><env name="X" value="1"/></node></launch>', '<env>'),
    ('<launch><node pkg="a" exec="$(anon b)"/></launch>', r'\$\(anon'),
    ('<launch><arg name="x"/></launch>', "argument 'x' is required"),
    ('<launch><node pkg="a" exec="$(var y)"/></launch>', "'y' is not set"),
    ('<launch><node pkg="a" exec="b" if="maybe"/></launch>', 'if= expected true/false'),
    ('<launch><node pkg="a" exec="b"><param name="p" value="x" type="int"/></node></launch>',
     "'x' is not a int"),
    ('<root/>', 'root element must be <launch>'),
    ('<launch><node pkg="a"', 'cannot read the launch file'),
])
def test_the_interpreter_refuses_what_it_does_not_implement(tmp_path, xml, error):
    from road2track.bringup import launch_xml

    f = tmp_path / 'x.launch.xml'
    f.write_text(xml)
    with pytest.raises(launch_xml.LaunchFileError, match=error):
        launch_xml.load(f)


def test_the_interpreter_semantics(tmp_path):
    from road2track.bringup import launch_xml

    (tmp_path / 'inner.launch.xml').write_text(
        '<launch><arg name="who" default="inner"/><let name="leak" value="no"/>'
        '<node pkg="p" exec="e" name="$(var who)" namespace="ns" args="--x $(var top)">'
        '<param from="$(dirname)/a.yaml"/><param name="n" value="1.5"/>'
        '<param name="s" value="007" type="str"/><param name="l" value="[1, 2]"/>'
        '<param name="b" value="$(var flag)"/><remap from="a" to="b"/></node></launch>')
    (tmp_path / 'top.launch.xml').write_text(
        '<launch><arg name="top" default="T"/><arg name="flag" default="true"/>'
        '<let name="leak" value="yes"/>'
        '<group><include file="$(dirname)/inner.launch.xml"><arg name="who" value="w1"/>'
        '</include></group>'
        '<include file="$(dirname)/inner.launch.xml" unless="$(var flag)"/>'
        '<node pkg="p" exec="e2" name="$(var leak)" on_exit="shutdown"/></launch>')
    a, b = launch_xml.load(tmp_path / 'top.launch.xml', {'top': 'given'})
    assert (a.name, a.node_name, a.namespace, a.arguments) == ('w1', 'w1', '/ns',
                                                               ('--x', 'given'))
    assert a.params_files == (tmp_path / 'a.yaml',) and a.remaps == (('a', 'b'),)
    assert dict(a.parameters) == {'n': 1.5, 's': '007', 'l': [1, 2], 'b': True}
    assert not a.critical and b.critical and b.name == 'yes'
    with pytest.raises(launch_xml.LaunchFileError, match=r"no launch argument named \['nope'\]"):
        launch_xml.load(tmp_path / 'top.launch.xml', {'nope': 1})
