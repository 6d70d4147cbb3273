"""``road2track watch``: the rendered screen (pure) and ``--once`` against a live monitor."""

import os
import subprocess
import sys
import time

import pytest
from rich.console import Console

from msdv_monitor_node.watch_view import AxisView, WatchModel, render


def text_of(renderable):
    console = Console(record=True, width=120, force_terminal=False)
    console.print(renderable)
    return console.export_text()


def test_render_shows_msdv_misc_and_bus_status():
    m = WatchModel(domain_id=7)
    m.set_msdv([AxisView('x', 'wf', 1.0, 7.28, 0.21), AxisView('y', 'wf', 1.0, 21.94, 0.6)],
               23.19, 754.0, 37700, 2, 1, now=100.0)
    m.set_misc(4, 0, 12, 745.0, 'P07 test-track run r1', now=95.0)
    m.set_status('can_bridge', 0, 'bus ok, 50.0 Hz', {}, now=99.5)
    m.set_status('misc_logger: r1', 1, 'late rating', {}, now=90.0)
    out = text_of(render(m, now=100.5))
    assert 'domain 7' in out
    assert '7.280' in out and '21.940' in out and '23.190' in out and 'm/s^1.5' in out
    assert 'exposure 12:34' in out and 'rejected 2' in out and 'restarts 1' in out
    assert 'MISC  latest 4  (prompt, minute 12' in out and 'P07' in out
    assert out.index('can_bridge') < out.index('misc_logger')  # the bus first
    assert 'OK' in out and 'STALE' in out  # misc_logger's status is 10.5 s old
    assert 'updated 0.5 s ago' in out and 'STALE' not in out.splitlines()[1]


def test_render_before_anything_arrived():
    out = text_of(render(WatchModel()))
    assert 'no msdv/state received yet' in out and 'no rating yet' in out
    assert 'no /diagnostics received yet' in out


@pytest.mark.ros
def test_watch_once_against_running_monitor():
    rclpy = pytest.importorskip('rclpy')
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from road2track_interfaces.msg import MiscRating, VehicleState
    from road2track_ros import names, qos
    from road2track_ros.stamps import to_stamp

    monitor = subprocess.Popen(
        [sys.executable, '-m', 'msdv_monitor_node.node', '--ros-args', '-p',
         'publish.rate_hz:=2.0'], env=os.environ, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    node = rclpy.create_node('watch_test_feeder')
    watch = None
    try:
        pub = node.create_publisher(VehicleState, names.VEHICLE_STATE, qos.STREAM)
        misc = node.create_publisher(MiscRating, names.MISC_RATING, qos.EVENTS)
        diag = node.create_publisher(DiagnosticArray, names.DIAGNOSTICS, qos.STATUS)
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        rating = MiscRating(value=3, source=MiscRating.SOURCE_KEYPAD, minute_index=2,
                            run_time_s=130.0)
        rating.session.participant_id = 'P11'
        misc.publish(rating)
        watch = subprocess.Popen(
            [sys.executable, '-m', 'road2track.cli', 'watch', '--vehicle', '--once',
             '--duration', '25'],
            env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0, i = 1000.0, 0
        while watch.poll() is None and time.monotonic() < deadline:
            for _ in range(5):
                m = VehicleState(ax_mps2=0.3, ay_mps2=-0.2)
                m.header.stamp = to_stamp(t0 + i / 50.0)
                pub.publish(m)
                i += 1
            # every cycle: the watch waits only ~1.5 s after the first MSDV
            st = DiagnosticStatus(level=DiagnosticStatus.OK, name='can_bridge',
                                  message='bus ok')
            diag.publish(DiagnosticArray(status=[st]))
            rclpy.spin_once(node, timeout_sec=0.0)
            time.sleep(0.1)
        out, err = watch.communicate(timeout=30)
    finally:
        if watch is not None and watch.poll() is None:
            watch.kill()
        node.destroy_node()
        rclpy.try_shutdown()
        monitor.terminate()
        monitor.wait(timeout=10)
    assert watch.returncode == 0, err
    assert 'total' in out and 'wf' in out
    assert 'MISC  latest 3  (keypad, minute 2' in out and 'P11' in out
    assert 'can_bridge' in out and 'bus ok' in out and 'msdv_monitor' in out
