"""The monitor as a process over DDS: a known sine in, the predicted MSDV out; reset; errors."""

import math
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'msdv_monitor_node.yaml'


def spin_until(node, cond, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return cond()


def start(*params):
    cmd = [sys.executable, '-m', 'msdv_monitor_node.node', '--ros-args',
           '--params-file', str(CONFIG)]
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, env=os.environ, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.stdout.read()


@pytest.fixture
def ros():
    rclpy.init()
    node = rclpy.create_node('msdv_monitor_test')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def vehicle_state(t, ax, ay, yaw):
    from road2track_interfaces.msg import VehicleState
    from road2track_ros.stamps import to_stamp

    m = VehicleState()
    m.header.stamp = to_stamp(t)
    m.ax_mps2, m.ay_mps2, m.yaw_rate_radps = float(ax), float(ay), float(yaw)
    m.az_mps2 = m.roll_rate_radps = m.pitch_rate_radps = float('nan')
    return m


def test_sine_msdv_reset_and_diagnostics(ros):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import Trigger

    from motion_sickness import weighting as W
    from motion_sickness.msdv import compute_msdv
    from road2track_interfaces.msg import MsdvState, VehicleState
    from road2track_ros import names, qos

    proc = start('axes:=["x", "y", "yaw"]', 'publish.rate_hz:=5.0', 'k.y:=2.0')
    try:
        states, diags = [], []
        ros.create_subscription(MsdvState, names.MSDV_STATE, states.append, qos.STATUS)
        ros.create_subscription(DiagnosticArray, names.DIAGNOSTICS,
                                lambda m: diags.extend(s for s in m.status
                                                       if s.name == 'msdv_monitor: msdv'),
                                qos.STATUS)
        pub = ros.create_publisher(VehicleState, names.VEHICLE_STATE, qos.STREAM)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and states, 60.0), \
            'monitor never came up'
        fs, seconds = 50.0, 120.0
        n = int(fs * seconds)
        t0 = 1_700_000_000.0
        t = np.arange(n) / fs
        env = np.where(t < 20.0, 0.5 - 0.5 * np.cos(np.pi * t / 20.0), 1.0)  # fade-in
        ax = 1.0 * env * np.sin(2 * np.pi * 0.2 * t)
        ay = 0.5 * np.sin(2 * np.pi * 0.16 * t)
        yaw = 0.05 * np.sin(2 * np.pi * 0.1 * t)
        for i in range(n):
            pub.publish(vehicle_state(t0 + t[i], ax[i], ay[i], yaw[i]))
            if i == 1000:  # one bad sample: rejected and counted
                pub.publish(vehicle_state(t0 + t[i] + 0.01, float('nan'), 0.0, 0.0))
            if i % 20 == 0:  # pace the burst (~1000/s): the STREAM history is 200 deep
                rclpy.spin_once(ros, timeout_sec=0.0)
                time.sleep(0.02)
        assert spin_until(ros, lambda: states and states[-1].samples == n), \
            f'got {states[-1].samples if states else None} of {n} samples'
        last = states[-1]
        ref = compute_msdv(t, {'x': ax, 'y': ay, 'yaw': yaw})
        got = {a.axis: a for a in last.axes}
        assert set(got) == {'x', 'y', 'yaw'}
        for a in ('x', 'y', 'yaw'):
            assert got[a].msdv == pytest.approx(ref.axes[a].msdv, rel=1e-9)
            assert got[a].weighting == 'wf'
        # the (faded-in) sine gives what |Wf| predicts (the envelope lags by the group delay:
        # -0.6 % over 120 s)
        expect_x = abs(W.analog_response('wf', 0.2)) / math.sqrt(2) * math.sqrt(
            np.sum(env ** 2) / fs)
        assert got['x'].msdv == pytest.approx(expect_x, rel=0.01)
        assert got['y'].k == 2.0
        assert last.msdv_total == pytest.approx(
            math.sqrt(ref.axes['x'].msdv ** 2 + 4 * ref.axes['y'].msdv ** 2
                      + ref.axes['yaw'].msdv ** 2), rel=1e-9)
        assert last.duration_s == pytest.approx(seconds)
        assert last.rejected_samples == 1 and last.restarts == 0
        assert spin_until(ros, lambda: any(
            {kv.key: kv.value for kv in d.values}.get('rejected_nonfinite') == '1'
            for d in diags))
        assert any('not finite: ax_mps2 x1' in d.message for d in diags)
        # one status, under its stable name, about this node instance
        assert {(d.name, d.hardware_id) for d in diags} == {('msdv_monitor: msdv',
                                                             '/msdv_monitor')}

        client = ros.create_client(Trigger, names.MSDV_RESET)
        assert client.wait_for_service(timeout_sec=10.0)
        fut = client.call_async(Trigger.Request())
        assert spin_until(ros, fut.done)
        assert fut.result().success and 'reset' in fut.result().message
        states.clear()
        assert spin_until(ros, lambda: states)
        assert states[-1].samples == 0 and states[-1].msdv_total == 0.0
    finally:
        out = stop(proc)
    assert 'MSDV of x, y, yaw at 50 Hz' in out


def test_wrong_input_rate_is_an_error_in_diagnostics(ros):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from road2track_interfaces.msg import MsdvState, VehicleState
    from road2track_ros import names, qos

    proc = start('input.rate_window_s:=2.0')
    try:
        diags, states = [], []
        ros.create_subscription(DiagnosticArray, names.DIAGNOSTICS,
                                lambda m: diags.extend(s for s in m.status
                                                       if s.name == 'msdv_monitor: msdv'),
                                qos.STATUS)
        ros.create_subscription(MsdvState, names.MSDV_STATE, states.append, qos.STATUS)
        pub = ros.create_publisher(VehicleState, names.VEHICLE_STATE, qos.STREAM)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and states, 60.0)
        for i in range(200):  # 25 Hz into a 50 Hz monitor
            pub.publish(vehicle_state(1000.0 + i / 25.0, 0.1, 0.1, 0.0))
        assert spin_until(ros, lambda: any(d.level == DiagnosticStatus.ERROR for d in diags))
        err = [d for d in diags if d.level == DiagnosticStatus.ERROR][-1]
        assert 'sample-rate mismatch' in err.message and '25 Hz' in err.message
        n = len(states)
        assert spin_until(ros, lambda: len(states) > n)
        assert not states[-1].valid and 'sample-rate mismatch' in states[-1].status
        assert states[0].valid and states[0].status == ''
    finally:
        stop(proc)


def test_bad_parameter_exits_2():
    proc = start('axes:=[x, q]')
    out = stop_after(proc)
    assert proc.returncode == 2 and "axis: expected one of" in out


def stop_after(proc, timeout=30):
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        return stop(proc)
    return out
