"""Every node starts with its shipped params file, and the file names only real parameters.

Every node executable (and ``road2track record``) refuses, in one line with exit status 2 and
before it starts anything: a missing, garbage or not-a-parameters ``--params-file``, one with a
key given twice, an argument that is not a ROS argument (``--ros-arg``), and a parameter it does
not declare (given with ``-p`` or in a params file).

ROS silently ignores a params-file entry whose node name or parameter name is wrong, so a typo
in ``config/<node>.yaml`` would quietly run the default. Here each node is started as a plain
executable with ``--params-file`` (installed share path, as ``ros2 run`` users pass it) plus
``-p`` overrides, its parameters are listed over its ``list_parameters`` service, and every key
of the file must be among them with the file's value; then SIGINT must end it with status 0.

Each node is started renamed (``-r __node:=...``) and in a namespace (``-r __ns:=...``): a file
keyed by the node's default name (``can_bridge_node:``) would silently give it no values at all,
so every shipped file is keyed ``/**:`` (any node name, any namespace).
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, ListParameters
import rclpy
from rclpy.parameter import parameter_value_to_python

from road2track_core import yamlio

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SHARE = ROOT / 'ros2_ws' / 'install' / 'share'
#: every node is started in this namespace, under a name of its own (see the module docstring)
NAMESPACE = '/config_test'


def _flatten(d, prefix=''):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


@pytest.fixture(scope='module')
def remote_bus():
    from road2track_core.can.transport import start_remote_server

    srv = start_remote_server(port=0)
    yield srv.url
    srv.close()


@pytest.fixture(scope='module')
def plan_file(tmp_path_factory):
    from road2track_core.io import save_plan
    from road2track_core.plan import TrackPlan

    n = 100
    t = np.arange(n) * 0.1
    plan = TrackPlan(t_s=t, x_m=20 + 3 * t, y_m=np.full(n, 35.0), psi_rad=np.zeros(n),
                     v_mps=np.full(n, 3.0), ax_mps2=np.zeros(n), ay_mps2=np.zeros(n),
                     curvature_1pm=np.zeros(n), stop=np.zeros(n, bool), ts_s=0.1,
                     plan_id='config-test')
    return save_plan(plan, tmp_path_factory.mktemp('plan') / 'plan.mcap')


@pytest.fixture(scope='module')
def bag_file(tmp_path_factory):
    """A 60 s recording with one message a second: the player is still playing when asked."""
    from road2track_core import io as mcap_io

    path = tmp_path_factory.mktemp('bag') / 'run.mcap'
    t0 = time.time_ns()
    with mcap_io.Writer(path) as w:
        for i in range(61):
            w.write('/config_test/chatter', 'std_msgs/msg/String', {'data': f'tick {i}'},
                    t0 + i * 1_000_000_000)
    return path


def _cases(tmp, bus_url, plan, bag):
    # (executable, package, config file, overrides needed to start here)
    return [
        ('mpc_planner_node', 'mpc_planner_node', 'mpc_planner_node.yaml',
         [f'plan_file:={plan}']),
        ('can_bridge_node', 'can_bridge_node', 'can_bridge_node.yaml',
         [f'bus.remote_url:={bus_url}', f'plan.expected_file:={plan}']),
        ('vehicle_sim_node', 'vehicle_sim_node', 'vehicle_sim_node.yaml',
         [f'bus.remote_url:={bus_url}']),
        ('msdv_monitor_node', 'msdv_monitor_node', 'msdv_monitor_node.yaml', []),
        ('misc_logger_node', 'misc_logger_node', 'misc_logger_node.yaml',
         ['session.participant_id:=P01', 'session.condition:=test-track',
          f'output.dir:={tmp / "misc"}', 'ui.mode:=none', 'beep.mode:=none']),
        ('recorder_node', 'recorder_node', 'recorder_node.yaml',
         [f'output.path:={tmp / "run"}']),  # a rosbag2 bag directory
        ('experimenter_relay_node', 'experimenter_relay_node', 'experimenter_relay_node.yaml',
         [f'experimenter.domain_id:={(int(os.environ["ROS_DOMAIN_ID"]) + 20) % 100 + 1}']),
        ('player_node', 'recorder_node', 'player_node.yaml', [f'bag.path:={bag}']),
    ]


def _call(node, client, request, timeout=20.0, resend_s=5.0):
    """Call a (read-only) parameter service; resend when no answer came within ``resend_s``.

    A request sent just after the service appeared can be lost while the reply's endpoints
    are still matching (one loaded CI run: no answer in 20 s); asking again is harmless.
    """
    assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} never appeared'
    deadline = time.monotonic() + 2 * timeout
    futures = []
    while time.monotonic() < deadline:
        futures.append(client.call_async(request))
        resend = time.monotonic() + resend_s
        while not any(f.done() for f in futures) and time.monotonic() < min(resend, deadline):
            rclpy.spin_once(node, timeout_sec=0.05)
        done = [f for f in futures if f.done()]
        if done:
            return done[0].result()
    raise AssertionError(f'{client.srv_name} did not answer ({len(futures)} requests)')


@pytest.mark.parametrize('index', range(8))
def test_shipped_params_file_is_complete_and_accepted(index, tmp_path, remote_bus, plan_file,
                                                      bag_file):
    exe, pkg, cfg, overrides = _cases(tmp_path, remote_bus, plan_file, bag_file)[index]
    path = SHARE / pkg / 'config' / cfg
    assert path.is_file(), f'{cfg} is not installed in share/{pkg}/config (setup.py data_files)'
    doc = yamlio.load_file(path)  # strict: a key given twice in a shipped file is an error
    assert list(doc) == ['/**'], f'{cfg}: expected one "/**" section, got {list(doc)}'
    expected = _flatten(doc['/**']['ros__parameters'])
    node_name = f'{NAMESPACE}/{exe}_renamed'
    cmd = [str(BIN / exe), '--ros-args', '-r', f'__node:={exe}_renamed', '-r',
           f'__ns:={NAMESPACE}', '--params-file', str(path)]
    for o in overrides:
        cmd += ['-p', o]
    overridden = {o.split(':=')[0] for o in overrides}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=os.environ)
    rclpy.init()
    probe = rclpy.create_node('config_probe')
    try:
        lister = probe.create_client(ListParameters, f'{node_name}/list_parameters')
        names = set(_call(probe, lister, ListParameters.Request()).result.names)
        unknown = sorted(set(expected) - names)
        assert not unknown, f'{cfg} sets parameters {exe} does not declare: {unknown}'
        getter = probe.create_client(GetParameters, f'{node_name}/get_parameters')
        keys = sorted(set(expected) - overridden)
        values = _call(probe, getter, GetParameters.Request(names=keys)).values
        for key, value in zip(keys, values, strict=True):
            got = parameter_value_to_python(value)
            want = expected[key]
            if isinstance(want, float) or isinstance(got, float):
                assert got == pytest.approx(want), f'{cfg}: {key} = {got!r}, file has {want!r}'
            elif isinstance(want, list) and not want:
                assert not got, f'{cfg}: {key} = {got!r}, file has []'
            else:
                assert got == want, f'{cfg}: {key} = {got!r}, file has {want!r}'
        assert proc.poll() is None, 'the node exited while being asked for its parameters'
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    assert proc.returncode == 0, f'{exe} exited {proc.returncode}:\n{out[-3000:]}'
    assert 'Traceback' not in out, out[-3000:]


@pytest.mark.parametrize('key', ['/**', 'msdv_monitor'])
def test_a_renamed_namespaced_node_keeps_its_file_only_under_the_wildcard_key(key, tmp_path):
    """The shipped file's structure, one value changed: a renamed node in a namespace takes it
    under ``/**``; under its default name ROS would drop the whole file without a word, so the
    node refuses to start, naming the file's sections (why the shipped files use ``/**``)."""
    text = (SHARE / 'msdv_monitor_node' / 'config' / 'msdv_monitor_node.yaml').read_text()
    # edited as text: yaml.safe_dump would write axes [x, y] as a list of YAML 1.1 booleans
    text, n_rate = re.subn(r'(?m)^(\s+publish\.rate_hz:) [0-9.]+', r'\1 4.0', text)
    text, n_key = re.subn(r'(?m)^/\*\*:$', f'"{key}":', text)
    assert (n_rate, n_key) == (1, 1)
    assert yamlio.loads(text, "monitor.yaml")[key]['ros__parameters']['publish.rate_hz'] == 4.0
    path = tmp_path / 'monitor.yaml'
    path.write_text(text)
    cmd = [str(BIN / 'msdv_monitor_node'), '--ros-args', '-r', '__node:=monitor_b', '-r',
           f'__ns:={NAMESPACE}/car', '--params-file', str(path)]
    if key != '/**':
        code, out = _run(cmd)
        _one_line_exit_2(code, out, f'--params-file {path}: no section for the node '
                         f'{NAMESPACE}/car/monitor_b', 'the file has msdv_monitor')
        return
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=os.environ)
    rclpy.init()
    probe = rclpy.create_node('config_probe')
    try:
        getter = probe.create_client(GetParameters, f'{NAMESPACE}/car/monitor_b/get_parameters')
        values = _call(probe, getter, GetParameters.Request(names=['publish.rate_hz'])).values
        got = parameter_value_to_python(values[0])
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert got == 4.0, f'{key}: publish.rate_hz = {got}'


#: Every node executable of the suite: (executable, overrides it needs to get as far as its
#: parameters; filled in by :func:`_start_overrides`).
EXECUTABLES = ['mpc_planner_node', 'can_bridge_node', 'vehicle_sim_node', 'clock_node',
               'msdv_monitor_node', 'misc_logger_node', 'scripted_participant',
               'recorder_node', 'player_node', 'experimenter_relay_node']


def _start_overrides(exe, tmp, bus_url, plan, bag):
    known = {c[0]: c[3] for c in _cases(tmp, bus_url, plan, bag)}
    return known.get(exe, [])


def _run(cmd, timeout=120):
    p = subprocess.run(cmd, capture_output=True, text=True, env=os.environ, timeout=timeout,
                       stdin=subprocess.DEVNULL)
    return p.returncode, p.stdout + p.stderr


def _one_line_exit_2(code, out, *needles):
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert code == 2, f'exit {code}:\n{out[-2000:]}'
    assert 'Traceback' not in out, out[-2000:]
    assert len(lines) == 1, lines
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture(scope='module')
def bad_params_files(tmp_path_factory):
    d = tmp_path_factory.mktemp('bad_params')
    (d / 'garbage.yaml').write_bytes(bytes(range(256)) * 4)
    (d / 'broken.yaml').write_text('/**:\n  ros__parameters: {a: [1, 2\n')
    (d / 'scalar.yaml').write_text('just a line of text\n')
    (d / 'dup.yaml').write_text('/**:\n  ros__parameters:\n    rate_hz: 1.0\n'
                                '    rate_hz: 2.0\n')
    return d


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_a_bad_params_file_or_stray_argument_is_one_line_and_exit_2(exe, bad_params_files):
    d = bad_params_files
    cases = [
        (['--params-file', str(d / 'missing.yaml')], [str(d / 'missing.yaml'), 'no such file']),
        (['--params-file', str(d / 'garbage.yaml')], ['garbage.yaml', 'not UTF-8']),
        (['--params-file', str(d / 'broken.yaml')], ['broken.yaml:', 'not valid YAML']),
        (['--params-file', str(d / 'scalar.yaml')], ['scalar.yaml', 'not a ROS parameters']),
        (['--params-file', str(d / 'dup.yaml')], ['dup.yaml:4', "duplicate key 'rate_hz'"]),
    ]
    for args, needles in cases:
        code, out = _run([str(BIN / exe), '--ros-args', *args])
        _one_line_exit_2(code, out, 'configuration error', *needles)
    # a missing s: ROS would take every -p after it as a program argument and drop it
    code, out = _run([str(BIN / exe), '--ros-arg', '-p', 'rate_hz:=5.0'])
    _one_line_exit_2(code, out, '--ros-arg', 'did you mean --ros-args?')


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_an_unknown_parameter_is_refused_by_every_node(exe, tmp_path, remote_bus, plan_file,
                                                       bag_file):
    typo = tmp_path / 'typo.yaml'
    typo.write_text('/**:\n  ros__parameters:\n    output.dri: /tmp/nowhere\n')
    cmd = [str(BIN / exe), '--ros-args', '-p', 'safety.max_sped_mps:=5.0',
           '--params-file', str(typo)]
    for o in _start_overrides(exe, tmp_path, remote_bus, plan_file, bag_file):
        cmd += ['-p', o]
    code, out = _run(cmd)
    line = _one_line_exit_2(code, out, 'configuration error', 'unknown parameters',
                            'safety.max_sped_mps', 'output.dri')
    if exe == 'can_bridge_node':
        assert 'did you mean safety.max_speed_mps?' in line
    if exe == 'misc_logger_node':
        assert 'did you mean output.dir?' in line
    assert not (tmp_path / 'run').exists(), 'the recorder started a bag before refusing'


def test_record_refuses_a_bad_params_file_in_one_line(tmp_path, bad_params_files):
    exe = str(BIN / 'road2track')
    for name, needle in (('missing.yaml', 'no such file'), ('garbage.yaml', 'not UTF-8'),
                         ('dup.yaml', 'dup.yaml:4: duplicate key')):
        code, out = _run([exe, 'record', '-o', str(tmp_path / 'run'), '--params-file',
                          str(bad_params_files / name)])
        _one_line_exit_2(code, out, 'road2track record', needle)
    typo = tmp_path / 'typo.yaml'
    typo.write_text('/**:\n  ros__parameters:\n    storage.chunk_intervall_s: 0.2\n')
    code, out = _run([exe, 'record', '-o', str(tmp_path / 'run'), '--params-file', str(typo)])
    _one_line_exit_2(code, out, 'unknown parameter storage.chunk_intervall_s',
                     'did you mean storage.chunk_interval_s?')
    assert not (tmp_path / 'run').exists()


def test_a_params_file_with_no_section_for_the_node_is_refused(tmp_path):
    # ROS applies a section only to the node it names: a typo in the name drops the whole file
    f = tmp_path / 'monitor.yaml'
    f.write_text('msdv_monitr:\n  ros__parameters:\n    input.fs_hz: 100.0\n')
    code, out = _run([str(BIN / 'msdv_monitor_node'), '--ros-args', '--params-file', str(f)])
    _one_line_exit_2(code, out, f'--params-file {f}: no section for the node /msdv_monitor',
                     'the file has msdv_monitr')
    # a file for several nodes is fine as long as one section is the node's (or /**)
    f.write_text('other_node:\n  ros__parameters: {a: 1}\n'
                 'msdv_monitor:\n  ros__parameters:\n    input.fs_hz: 100.0\n')
    log = tmp_path / 'monitor.log'
    with open(log, 'w') as fh:
        proc = subprocess.Popen([str(BIN / 'msdv_monitor_node'), '--ros-args', '--params-file',
                                 str(f), '-r', '__node:=msdv_monitor'], stdout=fh,
                                stderr=subprocess.STDOUT, env=os.environ)
    try:
        end = time.monotonic() + 90
        while 'MSDV of' not in log.read_text():
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    assert proc.returncode == 0 and 'MSDV of x, y at 100 Hz' in log.read_text(), log.read_text()
