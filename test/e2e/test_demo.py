"""End to end: ``road2track demo`` on a short drive, started from the suite's launch files
(demo.launch.xml including vehicle.launch.xml); its rosbag2 bag, the metadata and the table."""

import json
import math
import os
from pathlib import Path
import subprocess
import sys

from mcap.reader import make_reader
import pytest
from rosbags.highlevel import AnyReader

from road2track_core import io as mcap_io
from road2track_core.io import bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

TOPICS = {'/vehicle/state', '/vehicle/odometry', '/vehicle/imu', '/can/rx', '/can/tx', '/plan',
          '/plan/path', '/plan/target', '/msdv/state', '/misc/rating', '/misc/prompt',
          '/misc/ndrt', '/misc/heartbeat', '/session', '/abort', '/diagnostics', '/rosout'}


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo') / 'run'
    exe = Path(sys.executable).parent / 'road2track'
    proc = subprocess.run([str(exe), 'demo', '--duration', '30', '-o', str(out)],
                          capture_output=True, text=True, timeout=420, env=os.environ)
    return out, proc


def test_demo_drives_the_plan_to_its_end(demo):
    out, proc = demo
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for step in ('[1/4]', '[2/4]', '[3/4]', '[4/4]', 'reached the end of the plan'):
        assert step in proc.stdout
    assert f'recording (rosbag2 bag):  {out / "run"}' in proc.stdout
    # the graph came from the launch files: the nodes are named as vehicle.launch.xml names them
    for name in ('recorder', 'can_bridge_node', 'mpc_planner', 'msdv_monitor', 'misc_logger',
                 'vehicle_sim_node', 'scripted_participant'):
        assert f'started {name} (' in proc.stdout, name
    log = (out / 'logs' / 'can_bridge_node.log').read_text()
    assert '__node:=can_bridge_node' in log and 'active: streaming' in log
    png = out / 'path.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'driven path on the track: {png}' in proc.stdout


def test_demo_bag_is_read_by_the_rosbag2_reader_with_every_topic_and_qos(demo):
    from rosbags.rosbag2 import Reader

    out, _ = demo
    run = out / 'run'
    files = bag.mcap_files(run)
    assert files == [run / 'run_0.mcap'] and mcap_io.is_complete(files[0])
    info = bag.read_metadata(run)
    assert info['storage_identifier'] == 'mcap' and info['version'] >= 5
    meta_counts = {t['topic_metadata']['name']: t['message_count']
                   for t in info['topics_with_message_count']}
    counts = {}
    with Reader(run) as reader:  # rosbags' rosbag2 reader: needs metadata.yaml
        conns = {c.topic: c for c in reader.connections}
        assert TOPICS <= set(conns), TOPICS - set(conns)
        for topic in ('/plan', '/session'):  # latched: recorded with the publisher's QoS
            qos = conns[topic].ext.offered_qos_profiles
            assert qos and all(q.durability.name == 'TRANSIENT_LOCAL' for q in qos), topic
        assert conns['/vehicle/state'].ext.offered_qos_profiles[0].durability.name == 'VOLATILE'
        for conn, _, _raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
        assert reader.message_count == sum(counts.values()) == info['message_count']
    with AnyReader([run]) as reader:  # every type decodes with the embedded definition
        seen = set()
        for conn, _, raw in reader.messages():
            if conn.topic not in seen:
                reader.deserialize(raw, conn.msgtype)
                seen.add(conn.topic)
    with open(files[0], 'rb') as f:
        summary = make_reader(f).get_summary()
        by_topic = {summary.channels[c].topic: n
                    for c, n in summary.statistics.channel_message_counts.items()}
    assert by_topic == counts == {t: n for t, n in meta_counts.items() if n}
    assert counts['/vehicle/state'] >= 0.8 * 30 * 50       # the 50 Hz bus for the whole drive
    assert counts['/can/rx'] >= 4 * counts['/vehicle/state'] * 0.9
    assert counts['/plan'] == 1 and counts['/session'] >= 1
    states = [m for t, m, _ in mcap_io.read_messages(files[0], ['/vehicle/state'])]
    assert all(0 <= s.x_m <= 175 and 0 <= s.y_m <= 70 for s in states if s.has_pose)
    plan = next(m for _, m, _ in mcap_io.read_messages(files[0], ['/plan']))
    from road2track_core.io import load_plan

    assert plan.sha256 == load_plan(out / 'plan.mcap').sha256


def test_demo_bag_holds_odometry_and_imu_that_agree_with_the_drive(demo):
    """nav_msgs/Odometry and sensor_msgs/Imu of every state, read back with rosbags: frames,
    the state's values, and the twist (base_link) integrating to the pose (track frame)."""
    import numpy as np

    out, _ = demo
    msgs = {'/vehicle/state': [], '/vehicle/odometry': [], '/vehicle/imu': []}
    with AnyReader([out / 'run']) as reader:
        conns = [c for c in reader.connections if c.topic in msgs]
        assert {c.topic: c.msgtype for c in conns} == {
            '/vehicle/state': 'road2track_interfaces/msg/VehicleState',
            '/vehicle/odometry': 'nav_msgs/msg/Odometry', '/vehicle/imu': 'sensor_msgs/msg/Imu'}
        for conn, _, raw in reader.messages(connections=conns):
            msgs[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    states, odom, imu = msgs['/vehicle/state'], msgs['/vehicle/odometry'], msgs['/vehicle/imu']
    assert {s.header.frame_id for s in states} == {'track'}         # the pose's frame
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {('track', 'base_link')}
    assert {m.header.frame_id for m in imu} == {'base_link'}

    def t(m):
        return (m.header.stamp.sec, m.header.stamp.nanosec)

    # one of each per state, none lost, from the moment the recorder subscribed (it discovers
    # topics every 0.5 s, so it may join them a few states apart)
    # (topics one by one, so either stream may start first; and the recording may end between a
    # state and its odometry): over the stretch both were recorded, one of each per state
    assert len(states) >= 0.8 * 30 * 50 and min(len(odom), len(imu)) >= len(states) - 100

    def matching(ms):
        stamps = [t(s) for s in states]
        common = sorted(set(stamps) & {t(m) for m in ms})
        first, last = stamps.index(common[0]), stamps.index(common[-1])
        ms = [m for m in ms if common[0] <= t(m) <= common[-1]]
        assert [t(m) for m in ms] == stamps[first:last + 1]      # none lost, none extra
        assert len(ms) >= len(states) - 100
        return states[first:last + 1], ms

    states_o, odom = matching(odom)
    imu_states, imu = matching(imu)
    states = states_o
    x = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in odom])
    assert x == pytest.approx(np.array([[s.x_m, s.y_m] for s in states]))
    yaw = np.unwrap([2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w)
                     for m in odom])
    v = np.array([m.twist.twist.linear.x for m in odom])
    r = np.array([m.twist.twist.angular.z for m in odom])
    dt = np.diff([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in odom])
    # the body-frame twist integrates to the track-frame pose (REP 103 signs, SI units)
    turned = float(np.sum(0.5 * (r[1:] + r[:-1]) * dt))
    assert abs(yaw[-1] - yaw[0]) > 0.5 and turned == pytest.approx(yaw[-1] - yaw[0], abs=0.1)
    driven = float(np.sum(0.5 * (v[1:] + v[:-1]) * dt))
    # the path in 0.5 s chords: per sample, the 2 cm position noise would lengthen it
    path = float(np.sum(np.hypot(*np.diff(x[::25], axis=0).T)))
    assert driven > 30 and path == pytest.approx(driven, rel=0.03)
    fz = np.array([m.linear_acceleration.z for m in imu])
    assert fz.mean() == pytest.approx(9.80665, abs=0.05)          # specific force: +g up
    assert np.array([m.linear_acceleration.y for m in imu]) == pytest.approx(
        np.array([s.ay_mps2 for s in imu_states]))
    assert {m.orientation_covariance[0] for m in imu} == {-1.0}


def test_demo_bag_records_every_topics_type_hash(demo):
    """metadata.yaml's type_description_hash (rosbags' Connection.digest) is the RIHS01 hash
    of the definition the bag embeds, for every topic, as ros2 bag record (Jazzy) writes it."""
    from rosbags.rosbag2 import Reader

    out, _ = demo
    with Reader(out / 'run') as reader:
        digest = {c.topic: c.digest for c in reader.connections}
    with AnyReader([out / 'run']) as reader:
        for c in reader.connections:
            assert digest[c.topic] == reader.typestore.hash_rihs01(c.msgtype), c.topic
    assert all(h.startswith('RIHS01_') for h in digest.values()), digest


def test_demo_mcap_metadata(demo):
    out, _ = demo
    meta = mcap_io.read_metadata(out / 'run' / 'run_0.mcap')
    s = meta['road2track.session']
    assert s['participant_id'] == 'P00' and s['condition'] == 'test-track'
    assert float(s['planned_duration_s']) == pytest.approx(30.0, abs=0.5)
    assert s['suite_version'] and s['run_id'] and s['start_time_utc']
    params = meta['road2track.parameters']
    nodes = {k.split('.')[0] for k in params}
    assert {'can_bridge_node', 'vehicle_sim_node', 'mpc_planner', 'msdv_monitor',
            'misc_logger', 'recorder'} <= nodes
    assert params['recorder.output.path'] == str(out / 'run')
    assert meta['road2track.recorder.end']['dropped'] == '0'
    onroad = mcap_io.read_metadata(out / 'onroad.mcap')['road2track.session']
    assert onroad['condition'] == 'on-road' and onroad['participant_id'] == 'P00'


def test_demo_msdv_table(demo):
    out, proc = demo
    summary = json.loads((out / 'demo_summary.json').read_text())
    rows = {r['axis']: r for r in summary['msdv_table']}
    assert set(rows) >= {'x', 'y', 'z', 'yaw', 'roll', 'pitch', 'total'}
    for axis in ('x', 'y', 'total'):
        r = rows[axis]
        for case in ('generated', 'test-track', 'on-road'):
            assert r[case] is not None and math.isfinite(r[case]) and r[case] > 0
        assert r['test-track_pct'] == pytest.approx(
            100 * (r['test-track'] - r['on-road']) / r['on-road'], rel=1e-6)
    # the simulated vehicle follows the plan: during the plan its exposure is the plan's
    # within a factor 2 (a 30 s excerpt is dominated by the start; see the README). The
    # table's whole recording also holds the car's stop after the plan's end: a 30 s excerpt
    # ends at the road's speed there (the plan ends as the road does, and this road goes on),
    # and unfiltered (ISO 2631-1, the report's default) that braking is most of the excerpt's
    # MSDV_x, so the table's x is only bounded from below
    from mpc_planner_node.pilot import read_pilot_run, ride_during_plan

    ride = ride_during_plan(read_pilot_run(out / 'run'))
    for axis in ('x', 'y', 'total'):
        assert 0.5 < ride[axis] / rows[axis]['generated'] < 2.0, (axis, ride, rows[axis])
        assert rows[axis]['test-track'] >= 0.9 * ride[axis], (axis, ride, rows[axis])
    assert rows['y']['test-track'] / rows['y']['generated'] < 2.0, rows['y']
    for axis in ('z', 'roll', 'pitch'):
        assert rows[axis]['generated'] is None  # the plan has no such motion: "x"
    assert 'MSDV_total (x, y)' in proc.stdout and 'on-road' in proc.stdout


def test_every_mcap_the_demo_writes_is_read_by_rosbags_and_the_mcap_reader(demo):
    from rosbags.rosbag2 import Reader

    out, _ = demo
    files = sorted(out.glob('*.mcap'))
    assert {f.name for f in files} == {'onroad.mcap', 'plan.mcap'}
    with Reader(out / 'plan.mcap') as reader:  # the plan file carries the latched QoS
        (conn,) = reader.connections
        (qos,) = conn.ext.offered_qos_profiles
        assert conn.topic == 'plan' and qos.durability.name == 'TRANSIENT_LOCAL'
        assert qos.depth == 1 and qos.reliability.name == 'RELIABLE'
    for f in files + bag.mcap_files(out / 'run'):
        with AnyReader([f]) as reader:
            n = 0
            for conn, _, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
                n += 1
        with open(f, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        assert n > 0 and n == summary.statistics.message_count, f


@pytest.mark.parametrize('content, expected', [
    ('hello\n', 'is not an MCAP file'),
    ('t,ax,ay\n0,100,0\n0.1,100,0\n0.2,1,0\n', 'check the units'),
    ('t,foo\n0,1\n0.1,2\n0.2,3\n', "no column 'ax'"),
])
def test_a_bad_drive_file_gets_a_clear_error_before_anything_starts(tmp_path, content,
                                                                    expected):
    src = tmp_path / ('drive.csv' if content.startswith('t,') else 'drive.txt')
    src.write_text(content)
    exe = Path(sys.executable).parent / 'road2track'
    proc = subprocess.run([str(exe), 'demo', '--drive', str(src), '--duration', '30',
                           '-o', str(tmp_path / 'out')], capture_output=True, text=True,
                          timeout=120, env=os.environ)
    assert proc.returncode == 1, proc.stderr
    assert expected in proc.stderr and str(src) in proc.stderr, proc.stderr
    assert 'Traceback' not in proc.stderr and '--drive' in proc.stderr
    assert not (tmp_path / 'out' / 'logs').exists()          # no node was started
