"""CI: a recorded bag replayed onto the default (remote) bus; the bridge NODE's vehicle state
over DDS equals the bag's.

The complement of ``test_replay_vcan.py`` (SocketCAN, the bridge's decoder without ROS):
here the real ``can_bridge_node`` process decodes the frames ``road2track replay --can remote``
puts on a python-can-remote bus, and an independent subscriber compares every
``vehicle/state`` it publishes with the recorded one, field by field.
"""

import json
import math
import os
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest

from road2track_core import io as mcap_io

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent
FIELDS = ('ax_mps2', 'ay_mps2', 'az_mps2', 'roll_rate_radps', 'pitch_rate_radps',
          'yaw_rate_radps', 'speed_mps', 'steering_angle_rad', 'x_m', 'y_m', 'heading_rad')

SUB = textwrap.dedent('''
    import json, math, sys, time, rclpy
    from road2track_interfaces.msg import VehicleState
    from road2track_ros import qos
    fields, out, quiet_s = sys.argv[1].split(','), sys.argv[2], float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('replay_check')
    got = []
    node.create_subscription(VehicleState, 'vehicle/state', got.append, qos.STREAM)
    end = time.monotonic() + 30
    while node.count_publishers('vehicle/state') < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print('ready', flush=True)
    last, n = time.monotonic(), 0
    end = time.monotonic() + 120
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if len(got) != n:
            n, last = len(got), time.monotonic()
        elif n and time.monotonic() - last > quiet_s:
            break
    with open(out, 'w') as f:
        json.dump([[getattr(m, k) for k in fields] for m in got], f, allow_nan=True)
''')


def test_bridge_node_decodes_the_replayed_bag_to_the_recorded_states(bus_bag, tmp_path):
    from road2track_core.can.transport import start_remote_server

    recorded = [[getattr(m, k) for k in FIELDS]
                for _, m, _ in mcap_io.read_messages(bus_bag, ['/vehicle/state'])]
    srv = start_remote_server(port=0)
    out = tmp_path / 'live.json'
    log = open(tmp_path / 'bridge.log', 'w')  # noqa: SIM115
    bridge = subprocess.Popen([str(BIN / 'can_bridge_node'), '--ros-args', '-p',
                               f'bus.remote_url:={srv.url}'], stdout=log,
                              stderr=subprocess.STDOUT, env=os.environ)
    sub = subprocess.Popen([sys.executable, '-c', SUB, ','.join(FIELDS), str(out), '3.0'],
                           stdout=subprocess.PIPE, text=True, env=os.environ)
    try:
        assert sub.stdout.readline().strip() == 'ready'
        play = subprocess.run([str(BIN / 'road2track'), 'replay', str(bus_bag), '--can',
                               'remote', '--can-url', srv.url, '--no-topics', '--delay', '1'],
                              capture_output=True, text=True, timeout=120, env=os.environ)
        sub.wait(timeout=120)
    finally:
        sub.kill()
        bridge.terminate()
        bridge.wait(timeout=20)
        log.close()
        srv.close()
    assert play.returncode == 0, play.stderr
    live = json.loads(out.read_text())
    assert len(live) >= 0.95 * len(recorded), (len(live), len(recorded),
                                               (tmp_path / 'bridge.log').read_text()[-2000:])

    def same(a, b):
        return all((math.isnan(x) and math.isnan(y)) or x == y
                   for x, y in zip(a, b, strict=True))

    # the recorder subscribes to can/rx and vehicle/state a moment apart, either first: align
    # the first live state in the recording, or the first recorded state among the live ones
    start = next((i for i, s in enumerate(recorded) if same(s, live[0])), None)
    if start is None:
        skip = next((j for j, s in enumerate(live[:50]) if same(s, recorded[0])), None)
        assert skip is not None, 'the first state the bridge published is not in the bag'
        live, start = live[skip:], 0
    overlap = min(len(live), len(recorded) - start)
    mismatched = [i for i in range(overlap) if not same(live[i], recorded[start + i])]
    assert mismatched == [], f'{len(mismatched)} of {overlap} states differ'
    assert overlap >= 0.95 * len(recorded) - 5
