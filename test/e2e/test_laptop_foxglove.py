"""The experimenter's laptop: `road2track foxglove` on the experimenter domain, via the relay.

Vehicle graph (this test's ROS_DOMAIN_ID, loopback-only profile): the MSDV monitor fed with
vehicle states that carry a pose, and the one-way relay. Laptop: `road2track foxglove
--domain-id N --plan PLAN` on another domain (subnet discovery), as the experimenter runs it.
The Foxglove client sees the running MSDV and the vehicle state, and the scene draws the plan
file's path and the car.
"""

import importlib.util
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message

from road2track import foxglove_view as fv
from road2track_interfaces.msg import MsdvState, VehicleState
from road2track_ros import names, qos
from road2track_ros.stamps import to_stamp

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
VEHICLE = int(os.environ['ROS_DOMAIN_ID'])
LAPTOP = (VEHICLE + 41) % 100 + 1
PKG = Path(__file__).resolve().parents[2] / 'src' / 'road2track'
_spec = importlib.util.spec_from_file_location('foxglove_client',
                                               PKG / 'test' / 'foxglove_client.py')
fc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fc)


def _popen(*cmd, **kw):
    return subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=os.environ, **kw)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


def _plan(path):
    from road2track_core.io import save_plan
    from road2track_core.plan import TrackPlan

    t = np.arange(40) * 0.1
    save_plan(TrackPlan(t_s=t, x_m=30 + 4 * t, y_m=np.full(40, 35.0), psi_rad=np.zeros(40),
                        v_mps=np.full(40, 4.0), ax_mps2=np.zeros(40), ay_mps2=np.zeros(40),
                        curvature_1pm=np.zeros(40), stop=np.zeros(40, bool), ts_s=0.1), path)
    return path


def _feed(node, pub, state):
    for _ in range(5):
        m = VehicleState(ax_mps2=0.4, ay_mps2=-0.3, has_pose=True, x_m=42.0, y_m=35.5,
                         heading_rad=0.25)
        m.header.stamp = to_stamp(1000.0 + state['i'] / 50.0)
        pub.publish(m)
        state['i'] += 1
    rclpy.spin_once(node, timeout_sec=0.0)


def _integrating(client):
    """True once an MSDV state with samples arrived."""
    return any(deserialize_message(m, MsdvState).samples > 0
               for m in client.messages.get('/msdv/state', [])[-3:])


def test_foxglove_on_the_laptop_sees_the_run_through_the_relay(tmp_path):
    plan = _plan(tmp_path / 'plan.mcap')
    monitor = _popen(BIN / 'msdv_monitor_node', '--ros-args', '-p', 'publish.rate_hz:=2.0')
    relay = _popen(BIN / 'experimenter_relay_node', '--ros-args', '-p',
                   f'experimenter.domain_id:={LAPTOP}')
    server = _popen(BIN / 'road2track', 'foxglove', '--domain-id', LAPTOP, '--port', '0',
                    '--plan', plan)
    rclpy.init()
    node = rclpy.create_node('laptop_foxglove_feeder')
    client, state = None, {'i': 0}
    try:
        pub = node.create_publisher(VehicleState, names.VEHICLE_STATE, qos.STREAM)
        port, printed = fc.wait_for_port(server)
        assert f'experimenter domain {LAPTOP}' in printed
        client = fc.Client(port)
        topics = ['/msdv/state', '/vehicle/state', fv.SCENE_TOPIC]
        client.wait_channels(set(topics))
        client.subscribe(topics)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and not (_integrating(client)
                                                   and client.messages.get('/vehicle/state')):
            _feed(node, pub, state)
            client.pump(0.1)
        assert _integrating(client), 'no running MSDV reached the laptop'
        assert client.messages.get('/vehicle/state'), 'no vehicle state reached the laptop'
        msdv = deserialize_message(client.messages['/msdv/state'][-1], MsdvState)
        assert msdv.samples > 0 and {'x', 'y'} <= {a.axis for a in msdv.axes}
        v = deserialize_message(client.messages['/vehicle/state'][-1], VehicleState)
        assert (v.x_m, v.y_m, v.heading_rad) == (42.0, 35.5, 0.25)
        scene, end = {}, time.monotonic() + 20
        while time.monotonic() < end and not {'area', 'plan', 'car'} <= set(scene):
            _feed(node, pub, state)
            client.pump(0.2)
            for update in client.messages.get(fv.SCENE_TOPIC, []):
                scene.update(fc.scene_entities(update))
        assert scene['car']['cubes'] == [(42.0, 35.5, 0.75)]
        assert scene['plan']['lines'][0]['points'][0] == (30.0, 35.0)   # from --plan
        assert scene['area']['lines'][0]['points'][2] == (175.0, 70.0)
    finally:
        if client is not None:
            client.close()
        node.destroy_node()
        rclpy.try_shutdown()
        codes = [_stop(p) for p in (server, relay, monitor)]
    assert codes[0] == 0, server.stdout.read()[-2000:]
