"""The process launcher (no ROS): commands, parameter files, dead nodes, stop order."""

import os
from pathlib import Path
import stat
import sys
import textwrap

import pytest
import yaml

from road2track.bringup import launch

FAKE = textwrap.dedent('''\
    #!{python}
    import signal, sys, time
    print('args', ' '.join(sys.argv[1:]), flush=True)
    if '--die' in sys.argv:
        print('fatal: cannot open the bus', flush=True)
        sys.exit(3)
    def bye(*_):
        print('stopped by', sys.argv[0].rsplit('/', 1)[-1], flush=True)
        with open({order!r}, 'a') as f:
            f.write(sys.argv[0].rsplit('/', 1)[-1] + '\\n')
        sys.exit(0)
    signal.signal(signal.SIGINT, bye)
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


@pytest.mark.parametrize('module, node, file', [
    ('road2track.recorder_node', 'recorder', 'recorder_node.yaml'),
    ('road2track.player_node', 'player', 'player_node.yaml')])
def test_shipped_node_config_lists_every_parameter_with_its_default(module, node, file):
    import importlib

    params = {p.name: p.default for p in importlib.import_module(module).PARAMS}
    cfg = Path(launch.config_dir('demo')).parent / file
    doc = yaml.safe_load(cfg.read_text())[node]['ros__parameters']
    assert doc == params
