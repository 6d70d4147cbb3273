import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from road2track_core.status import Level, Status, status_name
from road2track_ros import names, qos
from road2track_ros.diagnostics import Diagnostics, from_msg, to_msg


def test_levels_are_the_message_levels_and_order_by_severity():
    assert [bytes([int(lv)]) for lv in (Level.OK, Level.WARN, Level.ERROR, Level.STALE)] == [
        DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
        DiagnosticStatus.STALE]
    assert max(Level.OK, Level.ERROR, Level.WARN) is Level.ERROR
    assert Status('a: b', 1, '').level is Level.WARN
    with pytest.raises(ValueError):
        Status('a: b', 7, '')


def test_names_are_component_colon_task():
    assert status_name('can_bridge', 'plan stream') == 'can_bridge: plan stream'
    for component, task in (('', 'bus'), ('can_bridge', ''), ('a: b', 'bus'), ('a', 'b: c')):
        with pytest.raises(ValueError, match='expected a non-empty name'):
            status_name(component, task)


def test_values_become_strings_and_round_trip():
    st = Status('misc_logger: session', Level.ERROR, 'beep failed',
                {'ratings': 3, 'last_misc': None, 'running': True, 'run_time_s': '12.5'},
                'P01')
    msg = to_msg(st)
    assert msg.level == DiagnosticStatus.ERROR and msg.name == 'misc_logger: session'
    assert msg.hardware_id == 'P01' and msg.message == 'beep failed'
    assert [(kv.key, kv.value) for kv in msg.values] == [
        ('ratings', '3'), ('last_misc', 'None'), ('running', 'True'), ('run_time_s', '12.5')]
    back = from_msg(msg)
    assert back.level is Level.ERROR and back.values['ratings'] == '3'
    assert back.name == st.name and back.hardware_id == 'P01'


@pytest.fixture
def node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node('diag_test', context=ctx)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_node_diagnostics_name_stamp_and_publish(node):
    diag = Diagnostics(node, 'recorder')
    st = diag.status('recording', Level.WARN, 'back-pressure', {'queued': 5})
    assert st.name == 'recorder: recording' and st.hardware_id == '/diag_test'
    assert diag.status('x', 0, '', hardware_id='f.mcap').hardware_id == 'f.mcap'
    arr = diag.array([st, Status('recorder: disk', Level.OK, 'ok')])
    assert [s.name for s in arr.status] == ['recorder: recording', 'recorder: disk']
    assert arr.header.stamp.sec > 0
    # a status of another component (or without a task) is refused: names stay stable
    for bad in ('can_bridge: bus', 'recorder: ', 'recorder'):
        with pytest.raises(ValueError, match='expected a status named "recorder: <task>"'):
            diag.array([Status(bad, Level.OK, '')])
    with pytest.raises(ValueError):
        Diagnostics(node, 'a: b')

    got = []
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, got.append, qos.STATUS)
    end = time.monotonic() + 10
    while not got and time.monotonic() < end:
        diag.publish(st)
        executor.spin_once(timeout_sec=0.1)
    assert got and [from_msg(s) for s in got[-1].status] == [
        Status('recorder: recording', Level.WARN, 'back-pressure', {'queued': '5'},
               '/diag_test')]


def test_the_status_rows_need_neither_rclpy_nor_the_messages():
    import subprocess
    import sys

    code = ('import sys; from road2track_ros.diagnostics import Level, Status; '
            'Status("a: b", Level.WARN, "m"); '
            'print("rclpy" in sys.modules, "diagnostic_msgs" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.split() == ['False', 'False']
