"""``road2track foxglove``: the outline and topic rows (pure), the layout, and the live server.

The server tests run the command as a process against a small graph fed by the test and talk
to it with a WebSocket client as the Foxglove app does (``foxglove_client.py``). The end-to-end
test against a live demo is ``test/e2e/test_foxglove_demo.py``.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
from pathlib import Path
import re
import signal
import struct
import subprocess
import sys
import threading
import time
import types

import numpy as np
import pytest

from road2track import foxglove_view as fv

HERE = Path(__file__).resolve().parent
LAYOUT = HERE.parent / 'foxglove' / 'road2track.json'
_spec = importlib.util.spec_from_file_location('foxglove_client', HERE / 'foxglove_client.py')
fc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fc)


# --- pure: outline, topics, poses ---------------------------------------------------------

def test_outline_defaults_to_the_papers_area():
    for config in (None, {}, {'vehicle': {}}, {'track': 'not a section'}):
        assert fv.area_outline(config) == [(0, 0), (175, 0), (175, 70), (0, 70)]


def test_outline_is_the_plans_rectangle_or_polygon():
    assert fv.area_outline({'track': {'length_x_m': 120, 'width_y_m': 45.5}}) == [
        (0, 0), (120, 0), (120, 45.5), (0, 45.5)]
    assert fv.area_outline({'track': {'width_y_m': 50}})[2] == (175, 50)
    poly = [[0, 0], [100, 0], [130, 40], [60, 70], [0, 50]]
    assert fv.area_outline({'track': {'polygon': poly, 'length_x_m': 1}}) == [
        tuple(map(float, p)) for p in poly]   # the polygon wins over the rectangle
    ring = [[0, 0], [10, 0], [10, 10], [0, 0]]
    assert fv.area_outline({'track': {'outline': ring}}) == [(0, 0), (10, 0), (10, 10)]


@pytest.mark.parametrize('track, words', [
    ({'polygon': [[0, 0], [1, 1]]}, 'track.polygon: expected a polygon'),
    ({'polygon': [[0, 0], [1, 1], [2, 'x']]}, 'track.polygon'),
    ({'outline': [[0, 0], [1, 1], [2, float('nan')]]}, 'track.outline'),
    ({'polygon': [[0, 0, 0], [1, 1, 1], [2, 0, 1]]}, 'track.polygon'),
    ({'polygon': 'square'}, 'track.polygon'),
    ({'length_x_m': -3}, 'track.length_x_m: expected a positive number'),
    ({'width_y_m': True}, 'track.width_y_m'),
])
def test_a_bad_outline_is_a_config_error_naming_the_key(track, words):
    from road2track_core.errors import ConfigError

    with pytest.raises(ConfigError, match=re.escape(words)):
        fv.area_outline({'track': track})


def test_forwarded_topics_resolve_the_namespace_and_add_standard_messages_if_named():
    bare = types.SimpleNamespace()
    rows = fv.forwarded_topics(bare, '/car/')
    topics = [t for t, _, _ in rows]
    assert '/car/msdv/state' in topics and '/car/plan/path' in topics
    assert '/diagnostics' in topics and '/car/diagnostics' not in topics
    assert not any('Odometry' in ty for _, ty, _ in rows)
    named = types.SimpleNamespace(VEHICLE_ODOMETRY='vehicle/odometry', VEHICLE_IMU='')
    extra = fv.forwarded_topics(named)
    assert ('/vehicle/odometry', 'nav_msgs/msg/Odometry', 'STREAM') in extra
    assert not any('Imu' in ty for _, ty, _ in extra)   # an empty name is no topic
    assert len(set(t for t, _, _ in extra)) == len(extra)
    # nothing that commands the car
    assert not {'/plan', '/can/tx', '/vehicle/engage', '/misc/submit'} & set(topics)


def test_poses_and_quaternions():
    for yaw in (0.0, 0.7, -2.5, math.pi - 1e-9):
        assert fv.yaw_from_quaternion(*fv.yaw_quaternion(yaw)) == pytest.approx(yaw)
    assert fv.car_pose({'has_pose': True, 'x_m': 3, 'y_m': 4, 'heading_rad': 1}) == (3, 4, 1)
    assert fv.car_pose({'has_pose': False, 'x_m': 3, 'y_m': 4, 'heading_rad': 1}) is None
    assert fv.car_pose({'has_pose': True, 'x_m': math.nan, 'y_m': 4, 'heading_rad': 1}) is None


@pytest.mark.parametrize('n', [0, 1, 10, 5000, 5001, 12345])
def test_path_thinning_keeps_both_ends_and_the_bound(n):
    xy = [(float(i), 0.0) for i in range(n)]
    out = fv.path_points(xy, max_points=5000)
    assert len(out) <= 5001 and (n <= 5000) == (out == xy)
    if n:
        assert out[0] == xy[0] and out[-1] == xy[-1]


def test_the_scene_reader_matches_the_sdks_encoder():
    from road2track.commands.foxglove import car_update, static_update

    outline = [(0.0, 0.0), (100.0, 0.0), (120.0, 60.0)]
    scene = fc.scene_entities(static_update(outline, [(1.0, 2.0), (3.0, 4.0)]).encode())
    assert scene['area']['frame_id'] == 'track'
    assert scene['area']['lines'][0] == {'type': 1, 'points': outline}   # a line loop
    assert scene['plan']['lines'][0]['points'] == [(1.0, 2.0), (3.0, 4.0)]
    car = fc.scene_entities(car_update((50.0, 20.0, 0.5)).encode())['car']
    assert car['cubes'] == [(50.0, 20.0, 0.75)]
    assert 'plan' not in fc.scene_entities(static_update(outline, []).encode())


# --- the layout ---------------------------------------------------------------------------

def _layout_topics(layout: dict) -> set[str]:
    """Every topic a panel of the layout reads (message paths and topic settings)."""
    found = set()

    def walk(value):
        if isinstance(value, dict):
            for k, v in value.items():
                if k == 'topics' and isinstance(v, dict):
                    found.update(v)
                walk(v)
        elif isinstance(value, list):
            for v in value:
                walk(v)
        elif isinstance(value, str) and value.startswith('/'):
            found.add(re.split(r'[.\[{]', value, maxsplit=1)[0])

    walk(layout['configById'])
    return found


def test_layout_reads_only_served_topics_and_has_the_three_views():
    from road2track_ros import names

    layout = json.loads(LAYOUT.read_text())
    served = {t for t, _, _ in fv.forwarded_topics(names)} | {fv.SCENE_TOPIC}
    topics = _layout_topics(layout)
    assert topics and topics <= served, sorted(topics - served)
    panels = layout['configById']
    msdv = [p['value'] for p in panels['Plot!msdv']['paths']]
    assert [f'/msdv/state.axes[:]{{axis=="{a}"}}.msdv' for a in 'xyz'] == msdv[:3]
    assert panels['Plot!misc']['paths'][0]['value'] == '/misc/rating.value'
    assert panels['Plot!map']['xAxisPath']['value'] == '/vehicle/state.x_m'
    # the car in a recording too: the bridge's odometry (the live scene draws it as a box)
    assert {'/plan/path', fv.SCENE_TOPIC, '/vehicle/odometry'} <= set(panels['3D!track']['topics'])

    def ids(node):
        return [node] if isinstance(node, str) else ids(node['first']) + ids(node['second'])

    assert sorted(ids(layout['layout'])) == sorted(panels)   # every panel placed, once


def test_layout_is_installed_in_the_share_folder():
    from ament_index_python.packages import get_package_share_directory

    installed = Path(get_package_share_directory('road2track')) / 'foxglove' / 'road2track.json'
    assert installed.is_file(), 'run scripts/setup.sh (setup.py data_files)'
    assert json.loads(installed.read_text()) == json.loads(LAYOUT.read_text())


# --- the command's bad input --------------------------------------------------------------

@pytest.mark.parametrize('argv, words', [
    (['--port', '70000'], 'argument --port: expected an integer'),
    (['--vehicle', '--domain-id', '5'], '--vehicle and --domain-id exclude each other'),
    (['--domain-id', '102'], '--domain-id expected 0-101'),
    (['--plan', '/nonexistent/plan.mcap'], 'no such plan file: /nonexistent/plan.mcap'),
    (['--duration', 'nan'], 'argument --duration'),
])
def test_bad_input_is_one_line_and_exit_2(argv, words):
    r = subprocess.run([sys.executable, '-m', 'road2track.cli', 'foxglove', *argv],
                       capture_output=True, text=True, env=os.environ, timeout=60)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and 'Traceback' not in r.stderr


def test_a_plan_with_a_broken_outline_is_named(tmp_path):
    plan = _plan_file(tmp_path, 'track: {polygon: [[0, 0], [5, 5]]}\n')
    r = subprocess.run([sys.executable, '-m', 'road2track.cli', 'foxglove', '--plan', str(plan)],
                       capture_output=True, text=True, env=os.environ, timeout=60)
    assert r.returncode == 2 and f'{plan}: track.polygon: expected a polygon' in r.stderr


def test_a_port_in_use_is_one_line_and_exit_2():
    import socket

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run([sys.executable, '-m', 'road2track.cli', 'foxglove', '--vehicle',
                            '--port', str(port), '--duration', '5'],
                           capture_output=True, text=True, env=os.environ, timeout=60)
    assert r.returncode == 2, r.stderr
    assert f'cannot serve on 127.0.0.1:{port}' in r.stderr and 'Traceback' not in r.stderr


def _plan_file(tmp_path: Path, config_yaml: str) -> Path:
    from road2track_core.io import save_plan
    from road2track_core.plan import TrackPlan

    n = 50
    t = np.arange(n) * 0.1
    plan = TrackPlan(t_s=t, x_m=20 + 5 * t, y_m=np.full(n, 30.0), psi_rad=np.zeros(n),
                     v_mps=np.full(n, 5.0), ax_mps2=np.zeros(n), ay_mps2=np.zeros(n),
                     curvature_1pm=np.zeros(n), stop=np.zeros(n, bool), ts_s=0.1)
    path = tmp_path / 'plan.mcap'
    save_plan(plan, path, config_yaml=config_yaml)
    return path


# --- the live server ----------------------------------------------------------------------

class _Feeder:
    """A test node on the vehicle graph: vehicle states with a pose, MSDV, MISC and a path."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from road2track_interfaces.msg import (
            Abort,
            MiscRating,
            MsdvAxis,
            MsdvState,
            VehicleState,
        )
        from road2track_ros import names, qos

        rclpy.init()
        self.node = rclpy.create_node('foxglove_test_feeder')
        self.got_abort = []
        pub = {n: self.node.create_publisher(ty, n, q) for n, ty, q in (
            (names.VEHICLE_STATE, VehicleState, qos.STREAM), (names.MSDV_STATE, MsdvState,
                                                               qos.STATUS),
            (names.MISC_RATING, MiscRating, qos.EVENTS))}
        self.node.create_subscription(Abort, names.ABORT, self.got_abort.append, qos.EVENTS)
        self._publish_path()
        state = VehicleState(has_pose=True, x_m=50.0, y_m=20.0, heading_rad=0.5, speed_mps=6.0)
        msdv = MsdvState(duration_s=12.0, msdv_total=2.5, axes=[
            MsdvAxis(axis='x', weighting='wf', k=1.0, msdv=1.25),
            MsdvAxis(axis='y', weighting='wf', k=1.0, msdv=2.0)])
        self.node.create_timer(0.05, lambda: pub[names.VEHICLE_STATE].publish(state))
        self.node.create_timer(0.5, lambda: pub[names.MSDV_STATE].publish(msdv))
        self.node.create_timer(0.5, lambda: pub[names.MISC_RATING].publish(MiscRating(value=4)))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _publish_path(self):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg

        from road2track_ros import names, qos

        self.path_pub = self.node.create_publisher(PathMsg, names.PLAN_PATH, qos.LATCHED)
        path = PathMsg()
        path.header.frame_id = 'track'
        for x, y in ((10.0, 10.0), (60.0, 15.0), (90.0, 40.0)):
            p = PoseStamped()
            p.pose.position.x, p.pose.position.y = x, y
            path.poses.append(p)
        self.path_pub.publish(path)

    def close(self):
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


@pytest.fixture
def live(tmp_path):
    """The feeder graph and ``road2track foxglove --vehicle --port 0 --plan`` (a polygon)."""
    plan = _plan_file(tmp_path, 'track: {polygon: [[0, 0], [150, 0], [160, 60], [0, 70]]}\n')
    feeder = _Feeder()
    proc = subprocess.Popen([sys.executable, '-m', 'road2track.cli', 'foxglove', '--vehicle',
                             '--port', '0', '--plan', str(plan)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=os.environ)
    try:
        port, _ = fc.wait_for_port(proc)
        client = fc.Client(port)
        yield feeder, proc, client
        client.close()
    finally:
        rc = _stop(proc)
        feeder.close()
    assert rc == 0, proc.stdout.read()


def _receive(client, topics, timeout_s=60.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not all(client.messages.get(t) for t in topics):
        client.pump(0.3)
    missing = [t for t in topics if not client.messages.get(t)]
    assert not missing, f'no message on {missing}; got {sorted(client.messages)}'


@pytest.mark.ros
def test_server_advertises_forwards_and_draws_the_track(live):
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message

    from road2track_core.io import message_definition
    from road2track_interfaces.msg import MiscRating, MsdvState, VehicleState

    _feeder, _proc, client = live
    assert client.info['op'] == 'serverInfo' and client.info['capabilities'] == []
    served = [t for t, _, _ in fv.forwarded_topics(types.SimpleNamespace())]
    client.wait_channels(set(served) | {fv.SCENE_TOPIC})
    state = client.channels['/vehicle/state']
    assert state['encoding'] == 'cdr' and state['schemaEncoding'] == 'ros2msg'
    assert state['schemaName'] == 'road2track_interfaces/msg/VehicleState'
    assert state['schema'] == message_definition('road2track_interfaces/msg/VehicleState')
    topics = ['/vehicle/state', '/msdv/state', '/misc/rating', '/plan/path', fv.SCENE_TOPIC]
    client.subscribe(topics)
    _receive(client, topics)
    # the latched path reached a client that subscribed after it was published
    path = deserialize_message(client.messages['/plan/path'][-1], PathMsg)
    assert [(p.pose.position.x, p.pose.position.y) for p in path.poses][-1] == (90.0, 40.0)
    v = deserialize_message(client.messages['/vehicle/state'][-1], VehicleState)
    assert (v.x_m, v.y_m, v.heading_rad, v.speed_mps) == (50.0, 20.0, 0.5, 6.0)
    m = deserialize_message(client.messages['/msdv/state'][-1], MsdvState)
    assert [(a.axis, a.msdv) for a in m.axes] == [('x', 1.25), ('y', 2.0)]
    assert deserialize_message(client.messages['/misc/rating'][-1], MiscRating).value == 4
    end = time.monotonic() + 30
    scene = {}
    while time.monotonic() < end and not {'area', 'plan', 'car'} <= set(scene):
        for update in client.messages[fv.SCENE_TOPIC]:
            scene.update(fc.scene_entities(update))
        client.pump(0.3)
    assert scene['area']['lines'][0]['points'] == [(0, 0), (150, 0), (160, 60), (0, 70)]
    assert scene['plan']['lines'][0]['points'][-1] == (90.0, 40.0)   # plan/path, not --plan
    assert scene['car']['cubes'] == [(50.0, 20.0, 0.75)]


@pytest.mark.ros
def test_server_is_read_only(live):
    feeder, _proc, client = live
    client.wait_channels({'/msdv/state'})
    refused = [
        ({'op': 'advertise', 'channels': [{'id': 7, 'topic': '/abort', 'encoding': 'json',
                                           'schemaName': 'road2track_interfaces/msg/Abort'}]},
         'clientPublish'),
        ({'op': 'getParameters', 'parameterNames': [], 'id': 'p'}, 'parameters'),
        ({'op': 'setParameters', 'parameters': [{'name': 'use_sim_time', 'value': True}]},
         'parameters'),
        ({'op': 'subscribeConnectionGraph'}, 'connection graph'),
        ({'op': 'fetchAsset', 'uri': 'file:///etc/passwd', 'requestId': 3}, 'assets'),
    ]
    for op, what in refused:
        before = len(client.statuses)
        client.send(op)
        end = time.monotonic() + 10
        while len(client.statuses) == before and time.monotonic() < end:
            client.pump(0.2)
        new = client.statuses[before:]
        assert new and new[0]['level'] == 2 and what in new[0]['message'], (op, new)
    # a message on the channel it tried to advertise, and a service call: nothing gets through
    client.send(b'\x01' + struct.pack('<I', 7) + b'{"reason": "client"}')
    client.send(b'\x02' + struct.pack('<III', 1, 1, 3) + b'cdr' + b'\x00' * 8)
    client.pump(2.0)
    assert any(o.get('op') == 'serviceCallFailure' for o in client.other)
    assert feeder.got_abort == []
    # and the ROS side of the command has no service and publishes nothing of its own (the
    # log and parameter events every rclpy node has are all)
    node = feeder.node
    end = time.monotonic() + 15
    while 'road2track_foxglove' not in node.get_node_names() and time.monotonic() < end:
        time.sleep(0.2)
    assert node.get_service_names_and_types_by_node('road2track_foxglove', '/') == []
    pubs = {t for t, _ in node.get_publisher_names_and_types_by_node('road2track_foxglove', '/')}
    assert pubs <= {'/rosout', '/parameter_events'}, pubs
