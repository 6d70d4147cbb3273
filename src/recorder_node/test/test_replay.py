"""Replay: the pacer, CAN frames onto python-can buses, and topics back onto DDS."""

import os
from pathlib import Path
import subprocess
import sys
import textwrap
import time

import can
import pytest

from recorder_node import replay
from road2track_core.io import Writer, qos_profiles_yaml

CAN = 'road2track_interfaces/msg/CanFrame'
VS = 'road2track_interfaces/msg/VehicleState'
SESSION = 'road2track_interfaces/msg/SessionInfo'
T0 = 1_800_000_000_000_000_000


def frame(i, is_rx=True):
    return {'header': {'stamp': {'sec': 7, 'nanosec': i * 1000}, 'frame_id': 'can0'},
            'id': 0x200 + (i % 3), 'is_extended_id': False, 'is_fd': False,
            'is_error_frame': False, 'is_remote_frame': False, 'is_rx': is_rx, 'dlc': 8,
            'data': bytes([i % 256] * 8)}


def vehicle_state(i):
    return {'header': {'stamp': {'sec': 1, 'nanosec': i}, 'frame_id': 'base_link'},
            'ax_mps2': 0.1 * i, 'ay_mps2': 0.0, 'az_mps2': 0.0, 'roll_rate_radps': 0.0,
            'pitch_rate_radps': 0.0, 'yaw_rate_radps': 0.0, 'speed_mps': 3.0,
            'steering_angle_rad': 0.0, 'has_pose': False, 'x_m': 0.0, 'y_m': 0.0,
            'heading_rad': 0.0, 'sequence': i}


@pytest.fixture
def bag(tmp_path):
    """A 2 s recording: 100 rx frames (50 Hz), 10 tx frames, 40 vehicle states, a session."""
    path = tmp_path / 'bag.mcap'
    latched = qos_profiles_yaml([{'depth': 1, 'durability': 'transient_local'}])
    with Writer(path) as w:
        w.channel('/session', SESSION, latched)
        w.write('/session', SESSION, {'participant_id': 'P33', 'condition': 'test-track',
                                      'session_number': 1, 'planned_duration_s': 60.0,
                                      'run_id': 'r'}, T0)
        for i in range(100):
            w.write('/can/rx', CAN, frame(i), T0 + i * 20_000_000)
            if i % 10 == 0:
                w.write('/can/tx', CAN, frame(i, is_rx=False), T0 + i * 20_000_000 + 1)
            if i % 5 == 0:
                w.write('/vehicle/state', VS, vehicle_state(i // 5), T0 + i * 20_000_000 + 2)
        w.write('/vehicle/state', VS, vehicle_state(20), T0 + 2_000_000_000)
    return path


class FakeClock:
    def __init__(self):
        self.t = 100.0
        self.sleeps = []

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.sleeps.append(dt)
        self.t += dt


def test_pacer_scales_recorded_time():
    clock = FakeClock()
    p = replay.Pacer(rate=2.0, clock=clock, sleep=clock.sleep)
    assert p.wait(5_000_000_000) == 0.0  # the origin
    p.wait(7_000_000_000)                # 2 s recorded = 1 s at rate 2
    assert clock.t == pytest.approx(101.0)
    clock.t += 0.3                        # the caller was slow: reported as lateness
    assert p.wait(7_500_000_000) == pytest.approx(0.05)
    fast = replay.Pacer(rate=0, clock=clock, sleep=clock.sleep)
    fast.wait(0)
    before = clock.t
    fast.wait(10**12)
    assert clock.t == before
    p.stop()
    assert p.wait(9 * 10**9) == -1.0
    with pytest.raises(replay.ReplayError, match='rate'):
        replay.Pacer(rate=-1)
    with pytest.raises(replay.ReplayError, match='rate'):
        replay.Pacer(rate=float('nan'))


def test_can_frames_reads_rx_in_time_order(bag):
    frames = list(replay.can_frames(bag))
    assert len(frames) == 100
    assert [f.t_ns for f in frames] == [T0 + i * 20_000_000 for i in range(100)]
    assert frames[4].arbitration_id == 0x201 and frames[4].data == bytes([4] * 8)
    assert all(f.is_rx and f.channel == 'can0' for f in frames)
    stamped = list(replay.can_frames(bag, time_source='stamp'))
    assert stamped[3].t_ns == 7_000_000_000 + 3000
    both = list(replay.can_frames(bag, topics=('can/rx', '/can/tx')))
    assert len(both) == 110 and sum(not f.is_rx for f in both) == 10
    with pytest.raises(replay.ReplayError, match='not recorded'):
        list(replay.can_frames(bag, topics=('can/other',)))


def test_replay_frames_onto_virtual_bus_at_recorded_timing(bag):
    channel = f'replay-test-{os.getpid()}'
    rx = can.Bus(interface='virtual', channel=channel, ignore_config=True)
    tx = can.Bus(interface='virtual', channel=channel, ignore_config=True)
    try:
        frames = list(replay.can_frames(bag, topics=('can/rx', 'can/tx')))
        stats = replay.replay_frames(frames, tx, rate=4.0)
        got = []
        while (m := rx.recv(timeout=0.5)) is not None:
            got.append(m)
    finally:
        rx.shutdown()
        tx.shutdown()
    assert stats.sent == 100 and stats.skipped == 10 and stats.errors == 0
    assert [m.arbitration_id for m in got] == [0x200 + i % 3 for i in range(100)]
    assert [bytes(m.data) for m in got[:3]] == [bytes([i] * 8) for i in range(3)]
    span = got[-1].timestamp - got[0].timestamp
    assert stats.recorded_s == pytest.approx(1.98)
    # 2 s recorded at rate 4: never early (the pacer waits for each frame's time); late only
    # by what the machine takes away (a virtual machine's host can stall it for 100+ ms)
    assert 1.98 / 4 - 0.01 <= span <= 1.98 / 4 + 1.0
    gaps = [b.timestamp - a.timestamp for a, b in zip(got, got[1:], strict=False)]
    assert sorted(gaps)[len(gaps) // 2] == pytest.approx(0.005, abs=0.003)


def test_replay_frames_onto_the_remote_default_bus(bag):
    transport = pytest.importorskip('road2track_core.can.transport')
    import socket

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    server = transport.start_remote_server(port=port)
    try:
        url = f'ws://127.0.0.1:{port}/'
        rx = transport.open_bus(transport.BusSettings(interface='remote', remote_url=url))
        tx = transport.open_bus(transport.BusSettings(interface='remote', remote_url=url))
        try:
            stats = replay.replay_frames(replay.can_frames(bag), tx, rate=0)
            got = []
            deadline = time.monotonic() + 10
            while len(got) < 100 and time.monotonic() < deadline:
                m = rx.recv(timeout=0.5)
                if m is not None:
                    got.append(m)
        finally:
            transport.close_bus(rx)
            transport.close_bus(tx)
    finally:
        server.close()
    assert stats.sent == 100
    assert [m.arbitration_id for m in got] == [0x200 + i % 3 for i in range(100)]


def test_bad_frames_are_refused_with_the_reason():
    with pytest.raises(replay.ReplayError, match='out of range'):
        replay.ReplayFrame(t_ns=0, arbitration_id=0x800, data=b'')
    with pytest.raises(replay.ReplayError, match='9 data bytes'):
        replay.ReplayFrame(t_ns=0, arbitration_id=0x10, data=bytes(9))
    assert replay.ReplayFrame(t_ns=0, arbitration_id=0x10, data=bytes(12), is_fd=True)


def test_iter_raw_reads_a_cut_off_file_up_to_the_damage(bag, tmp_path):
    data = bag.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    damage = []
    # the bag above is one chunk; a file cut in its only chunk yields nothing but says so
    got = list(replay.iter_raw(cut, on_damage=damage.append))
    assert damage and 'recover' in damage[0]
    assert len(got) < 151
    full = list(replay.iter_raw(bag))
    assert len(full) == 1 + 100 + 10 + 21
    assert [m.log_time_ns for m in full] == sorted(m.log_time_ns for m in full)
    only = list(replay.iter_raw(bag, topics=['vehicle/state']))
    assert len(only) == 21 and only[0].type_name == VS


SUB = textwrap.dedent('''
    import sys, time, rclpy
    from road2track_interfaces.msg import SessionInfo, VehicleState, CanFrame
    from road2track_ros import qos
    rclpy.init()
    node = rclpy.create_node('replay_sub')
    got, sessions, frames = [], [], []
    node.create_subscription(VehicleState, 'vehicle/state', got.append, qos.STREAM)
    node.create_subscription(CanFrame, 'can/rx', frames.append, qos.STREAM)
    # a transient-local subscription matches only a transient-local publisher
    node.create_subscription(SessionInfo, 'session', sessions.append, qos.LATCHED)
    t_end = time.monotonic() + 30  # the player is up: its publishers are discovered
    while time.monotonic() < t_end and (node.count_publishers('vehicle/state') < 1
                                        or node.count_publishers('session') < 1):
        rclpy.spin_once(node, timeout_sec=0.05)
    print('ready', flush=True)
    deadline = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < deadline and (len(got) < 21 or len(frames) < 100):
        rclpy.spin_once(node, timeout_sec=0.05)
    print(' '.join(str(m.sequence) for m in got))
    print(sessions[0].participant_id if sessions else '-')
    print(len(frames))
''')


@pytest.mark.ros
def test_replay_command_publishes_topics_at_recorded_timing(bag):
    t0 = time.monotonic()
    player = subprocess.Popen([str(Path(sys.executable).parent / 'road2track'), 'replay',
                               str(bag), '--rate', '2', '--delay', '8'],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=os.environ)
    sub = subprocess.Popen([sys.executable, '-c', SUB, '40'], stdout=subprocess.PIPE,
                           text=True, env=os.environ)
    try:
        assert sub.stdout.readline().strip() == 'ready'
        out, err = player.communicate(timeout=60)
        wall = time.monotonic() - t0
        got = sub.communicate(timeout=60)[0]
    finally:
        sub.kill()
        player.kill()
    assert player.returncode == 0, err
    assert 'replayed 132 messages' in out
    seqs, session, frames = got.splitlines()[-3:]
    assert seqs.split() == [str(i) for i in range(21)], out + err
    assert session == 'P33'
    assert int(frames) == 100
    assert wall >= 8.0 + 1.0  # the delay, then 2 s recorded at rate 2


def test_replay_list_and_errors(bag, tmp_path):
    exe = str(Path(sys.executable).parent / 'road2track')
    out = subprocess.run([exe, 'replay', '--list', str(bag)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0
    assert '/can/rx' in out.stdout and '100' in out.stdout and VS in out.stdout
    missing = subprocess.run([exe, 'replay', str(tmp_path / 'none.mcap')], capture_output=True,
                             text=True, timeout=60)
    assert missing.returncode == 2 and 'none.mcap' in missing.stderr
    csv = tmp_path / 'drive.csv'
    csv.write_text('t,ax,ay\n0,0,0\n')
    wrong = subprocess.run([exe, 'replay', str(csv)], capture_output=True, text=True,
                           timeout=60)
    assert wrong.returncode == 2 and 'drive.csv is not an MCAP file' in wrong.stderr


@pytest.mark.ros
def test_replay_command_puts_frames_on_the_remote_bus(bag):
    transport = pytest.importorskip('road2track_core.can.transport')
    srv = transport.start_remote_server(port=0)
    got = []
    try:
        rx = transport.open_bus(transport.BusSettings(interface='remote', remote_url=srv.url))
        try:
            proc = subprocess.Popen(
                [str(Path(sys.executable).parent / 'road2track'), 'replay', str(bag), '--can',
                 'remote', '--can-url', srv.url, '--no-topics', '--delay', '0.2'],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and (proc.poll() is None or len(got) < 100):
                m = rx.recv(0.2)
                if m is not None:
                    got.append(m)
                elif proc.poll() is not None:
                    break
            out, err = proc.communicate(timeout=30)
        finally:
            transport.close_bus(rx)
    finally:
        srv.close()
    assert proc.returncode == 0, err
    assert 'replayed 0 messages and 100 CAN frames' in out
    assert [m.arbitration_id for m in got] == [0x200 + i % 3 for i in range(100)]
    span = got[-1].timestamp - got[0].timestamp
    assert span == pytest.approx(1.98, abs=0.4)  # recorded timing at rate 1


@pytest.mark.ros
def test_replay_plays_split_files_as_one_recording(bag, tmp_path):
    parts = [tmp_path / 'run_000.mcap', tmp_path / 'run_001.mcap']
    writers = [Writer(p) for p in parts]
    for m in replay.iter_raw(bag):
        w = writers[0 if m.log_time_ns < T0 + 1_000_000_000 else 1]
        w.channel(m.topic, m.type_name, m.qos)
        w.write(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
    for w in writers:
        w.close()
    player = subprocess.Popen([str(Path(sys.executable).parent / 'road2track'), 'replay',
                               *map(str, parts), '--rate', '4', '--delay', '8'],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=os.environ)
    sub = subprocess.Popen([sys.executable, '-c', SUB, '40'], stdout=subprocess.PIPE,
                           text=True, env=os.environ)
    try:
        assert sub.stdout.readline().strip() == 'ready'
        stdout, stderr = player.communicate(timeout=60)
        got = sub.communicate(timeout=60)[0]
    finally:
        sub.kill()
        player.kill()
    assert player.returncode == 0, stderr
    out = subprocess.CompletedProcess([], 0, stdout, stderr)
    assert 'replayed 132 messages' in out.stdout
    seqs, session, frames = got.splitlines()[-3:]
    assert seqs.split() == [str(i) for i in range(21)], out.stdout + out.stderr
    assert session == 'P33' and int(frames) == 100
