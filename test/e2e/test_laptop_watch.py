"""The experimenter's laptop: `road2track watch` sees the run only through the one-way relay.

Vehicle graph (this test's ROS_DOMAIN_ID, loopback-only profile): the MSDV monitor fed with
vehicle states. Laptop: `road2track watch` on another domain (subnet discovery). Without the
relay the laptop sees nothing; with it, the running MSDV.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import rclpy

from road2track_interfaces.msg import VehicleState
from road2track_ros import names, qos
from road2track_ros.stamps import to_stamp

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
VEHICLE = int(os.environ['ROS_DOMAIN_ID'])
LAPTOP = (VEHICLE + 37) % 100 + 1


def _popen(*cmd):
    return subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=os.environ)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.communicate()[0]


def _watch(duration_s):
    return _popen(BIN / 'road2track', 'watch', '--domain-id', LAPTOP, '--once', '--duration',
                  duration_s)


def _feed_until_done(node, pub, proc, deadline, state):
    while proc.poll() is None and time.monotonic() < deadline:
        for _ in range(5):
            m = VehicleState(ax_mps2=0.4, ay_mps2=-0.3)
            m.header.stamp = to_stamp(1000.0 + state['i'] / 50.0)
            pub.publish(m)
            state['i'] += 1
        rclpy.spin_once(node, timeout_sec=0.0)
        time.sleep(0.1)


def test_watch_sees_msdv_only_through_the_relay():
    monitor = _popen(BIN / 'msdv_monitor_node', '--ros-args', '-p', 'publish.rate_hz:=2.0')
    relay = None
    rclpy.init()
    node = rclpy.create_node('laptop_test_feeder')
    state = {'i': 0}
    try:
        pub = node.create_publisher(VehicleState, names.VEHICLE_STATE, qos.STREAM)
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert pub.get_subscription_count() > 0, 'the MSDV monitor never subscribed'

        # no relay: the laptop's domain carries nothing of the vehicle graph
        blind = _watch(6)
        _feed_until_done(node, pub, blind, time.monotonic() + 30, state)
        out, _ = blind.communicate(timeout=30)
        assert blind.returncode == 1, out
        assert f'no msdv/state on domain {LAPTOP}' in out

        relay = _popen(BIN / 'experimenter_relay_node', '--ros-args', '-p',
                       f'experimenter.domain_id:={LAPTOP}')
        seeing = _watch(40)
        _feed_until_done(node, pub, seeing, time.monotonic() + 60, state)
        out, _ = seeing.communicate(timeout=30)
        assert seeing.returncode == 0, out
        assert f'domain {LAPTOP}' in out and 'total' in out and 'wf' in out
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if relay is not None:
            _stop(relay)
        _stop(monitor)
