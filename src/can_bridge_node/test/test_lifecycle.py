"""The bridge as a managed node: every transition, driven over the lifecycle_msgs services.

A bridge started with ``lifecycle.autostart:=false`` is taken through configure, activate,
deactivate, activate, cleanup, configure, activate and shutdown by a test client calling
``/can_bridge_node/change_state`` (what ``ros2 lifecycle set`` calls), while an independent
python-can client on the same remote bus captures every frame and sends frames of its own.
"""

import os
import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

TX_IDS = {0x200, 0x201, 0x202, 0x210, 0x211}   # the bridge's frames (path, command, heartbeat)
COMMAND = 0x200


class Capture(threading.Thread):
    """An independent client of the remote bus recording every frame."""

    def __init__(self, url):
        super().__init__(daemon=True)
        from road2track_core.can.transport import BusSettings, open_bus

        self.bus = open_bus(BusSettings(interface='remote', remote_url=url))
        self.frames = []
        self.running = True

    def run(self):
        while self.running:
            m = self.bus.recv(0.1)
            if m is not None:
                self.frames.append(m)

    def bridge_frames(self):
        return [m for m in list(self.frames) if m.arbitration_id in TX_IDS]


@pytest.fixture
def graph():
    from road2track_core.can.transport import close_bus, start_remote_server

    srv = start_remote_server(port=0)
    cap = Capture(srv.url)
    cap.start()
    rclpy.init()
    node = rclpy.create_node('lifecycle_test')
    yield srv, cap, node
    cap.running = False
    cap.join(2)
    close_bus(cap.bus)
    node.destroy_node()
    rclpy.try_shutdown()
    srv.close()


def _start(url, *extra):
    exe = os.path.join(os.path.dirname(sys.executable), 'can_bridge_node')
    return subprocess.Popen(
        [exe, '--ros-args', '-p', f'bus.remote_url:={url}', '-p', 'lifecycle.autostart:=false',
         '-p', 'publish.diagnostics_rate_hz:=5.0', '-p', 'plan.allow_unverified:=true',
         *extra], env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _finish(proc):
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode, proc.stdout.read()


def _call(node, client, request, timeout=20):
    assert client.wait_for_service(timeout_sec=timeout), client.srv_name
    future = client.call_async(request)
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    assert future.done(), f'no answer from {client.srv_name}'
    return future.result()


def _spin(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def test_every_lifecycle_transition(graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from std_srvs.srv import Trigger

    from road2track_core.can.codec import suite_codec
    from road2track_interfaces.msg import CanFrame
    from road2track_ros import names, qos

    srv, cap, node = graph
    C = suite_codec()
    change = node.create_client(ChangeState, '/can_bridge_node/change_state')
    get = node.create_client(GetState, '/can_bridge_node/get_state')
    stop_srv = node.create_client(Trigger, '/' + names.BRIDGE_STOP)
    rearm_srv = node.create_client(Trigger, '/' + names.BRIDGE_REARM)
    diag, tx = [], []
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, diag.append, qos.STATUS)
    node.create_subscription(CanFrame, names.CAN_TX, tx.append, qos.STREAM)

    def state():
        return _call(node, get, GetState.Request()).current_state.label

    def transition(tid):
        return _call(node, change, ChangeState.Request(transition=Transition(id=tid))).success

    def status(name, after):
        for arr in reversed(diag[after:]):
            for s in arr.status:
                if s.name == name:
                    return {kv.key: kv.value for kv in s.values}
        return None

    def commands(frames):
        return [C.decode(m.arbitration_id, m.data)[1] for m in frames
                if m.arbitration_id == COMMAND]

    def keypad_frames(n):  # frames the bridge receives when its bus is open
        import can

        for i in range(n):
            cap.bus.send(can.Message(arbitration_id=0x320, is_extended_id=False,
                                     data=C.encode('R2T_Keypad', {'MiscValue': 2},
                                                   counter=i % 16)))
            time.sleep(0.01)

    bridge = _start(srv.url)
    try:
        # unconfigured: no bus open, nothing on the wire; the operator stop says so
        assert state() == 'unconfigured'
        _spin(node, 1.0)
        assert cap.bridge_frames() == []
        r = _call(node, stop_srv, Trigger.Request())
        assert not r.success and 'not configured' in r.message
        # configure: the bus is open (frames are received) but nothing is streamed
        assert transition(Transition.TRANSITION_CONFIGURE)
        assert state() == 'inactive'
        end = time.monotonic() + 20
        while time.monotonic() < end and (status('can_bridge: bus', 0) or {}).get(
                'connected') != 'True':
            _spin(node, 0.2)
        assert status('can_bridge: bus', 0)['connected'] == 'True'
        n = len(diag)
        keypad_frames(5)
        _spin(node, 1.5)
        assert int(status('can_bridge: bus', n)['frames_rx']) >= 5
        assert cap.bridge_frames() == [] and tx == []
        # activate: command and heartbeat frames on the bus and on can/tx, no stop request
        assert transition(Transition.TRANSITION_ACTIVATE)
        assert state() == 'active'
        _spin(node, 1.5)
        cmds = commands(cap.bridge_frames())
        assert len(cmds) >= 10 and all(c['StopRequest'] == 0 for c in cmds)
        assert tx and all(f.id in TX_IDS for f in tx)
        # deactivate: a stop request on the bus at once, then silence
        before = len(cap.bridge_frames())
        assert transition(Transition.TRANSITION_DEACTIVATE)
        assert state() == 'inactive'
        _spin(node, 0.5)
        after = cap.bridge_frames()
        assert commands(after[before:])[-1]['StopRequest'] == 1
        _spin(node, 1.0)
        assert len(cap.bridge_frames()) == len(after)       # nothing streams while inactive
        # activate again: the stop stays latched until the operator rearms
        assert transition(Transition.TRANSITION_ACTIVATE)
        _spin(node, 1.0)
        assert all(c['StopRequest'] == 1 for c in commands(cap.bridge_frames()[len(after):]))
        assert _call(node, rearm_srv, Trigger.Request()).success
        mark = len(cap.bridge_frames())
        _spin(node, 1.0)
        assert commands(cap.bridge_frames()[mark:])[-1]['StopRequest'] == 0
        # the operator stop keeps its meaning while active
        assert _call(node, stop_srv, Trigger.Request()).success
        mark = len(cap.bridge_frames())
        _spin(node, 0.5)
        assert commands(cap.bridge_frames()[mark:])[-1]['StopRequest'] == 1
        # deactivate + cleanup: the bus is closed (no bus status any more), nothing streams
        assert transition(Transition.TRANSITION_DEACTIVATE)
        assert transition(Transition.TRANSITION_CLEANUP)
        assert state() == 'unconfigured'
        n = len(diag)
        _spin(node, 1.0)
        assert status('can_bridge: bus', n) is None
        assert status('can_bridge: lifecycle', n) == {'state': 'unconfigured'}
        mark = len(cap.bridge_frames())
        _spin(node, 0.5)
        assert len(cap.bridge_frames()) == mark
        # configure + activate again (the bus reopens), then shutdown from active
        assert transition(Transition.TRANSITION_CONFIGURE)
        assert transition(Transition.TRANSITION_ACTIVATE)
        _spin(node, 1.0)
        # the abort of the operator stop above is still in the (transient local) abort
        # history: the new configuration latches it again, like any bridge joining late
        assert commands(cap.bridge_frames())[-1]['StopRequest'] == 1
        assert _call(node, rearm_srv, Trigger.Request()).success
        _spin(node, 0.5)
        mark = len(cap.bridge_frames())
        assert commands(cap.bridge_frames())[-1]['StopRequest'] == 0
        assert transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert state() == 'finalized'
        _spin(node, 0.5)
        final = cap.bridge_frames()
        assert commands(final[mark:])[-1]['StopRequest'] == 1
        _spin(node, 1.0)
        assert len(cap.bridge_frames()) == len(final)
    finally:
        code, out = _finish(bridge)
    assert code == 0, out
    for line in ('configured: CAN bridge', 'active: streaming', 'inactive: stop request sent',
                 'unconfigured: bus closed', 'finalized: bus closed'):
        assert line in out, out


def test_a_failed_configure_stays_unconfigured(graph, tmp_path):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    srv, _cap, node = graph
    bridge = _start(srv.url, '-p', f'mapping.file:={tmp_path / "missing.yaml"}')
    change = node.create_client(ChangeState, '/can_bridge_node/change_state')
    get = node.create_client(GetState, '/can_bridge_node/get_state')
    try:
        r = _call(node, change, ChangeState.Request(
            transition=Transition(id=Transition.TRANSITION_CONFIGURE)))
        assert not r.success
        assert _call(node, get, GetState.Request()).current_state.label == 'unconfigured'
    finally:
        code, out = _finish(bridge)
    assert code == 0 and 'configure failed' in out and 'missing.yaml' in out, out


def test_autostart_with_a_bad_mapping_exits_2(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), 'can_bridge_node')
    proc = subprocess.run([exe, '--ros-args', '-p', f'mapping.file:={tmp_path / "nope.yaml"}'],
                          env=os.environ, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'configuration error' in proc.stderr and 'nope.yaml' in proc.stderr
