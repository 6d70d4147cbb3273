"""The recorder node over DDS: QoS matching, session metadata, parameters, and kill -9."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

from mcap.reader import NonSeekingReader
import pytest
from rosbags.highlevel import AnyReader

from road2track_core.io import is_complete, read_messages, read_metadata

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent

# Publishes the latched session at once, then can/rx frames at RATE Hz whose data is the
# sequence number (so gaps are visible), and prints "sent <seq> <time_ns>" every frame.
PUB = textwrap.dedent('''
    import struct, sys, time, rclpy
    from road2track_interfaces.msg import CanFrame, SessionInfo
    from road2track_ros import qos
    rate, duration = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('pubnode')
    node.declare_parameter('test.gain', 2.5)
    session = node.create_publisher(SessionInfo, 'session', qos.LATCHED)
    can = node.create_publisher(CanFrame, 'can/rx', qos.STREAM)
    session.publish(SessionInfo(participant_id='P33', condition='test-track', session_number=2,
                                run_id='P33-s2-test', planned_duration_s=300.0))
    print('ready', flush=True)
    t0 = time.monotonic()
    seq = 0
    while time.monotonic() - t0 < duration:
        m = CanFrame(id=0x120, is_rx=True, dlc=4, data=struct.pack('<I', seq))
        m.header.frame_id = 'vcan0'
        now = time.time_ns()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(now, 1_000_000_000)
        can.publish(m)
        seq += 1
        rclpy.spin_once(node, timeout_sec=0)
        time.sleep(max(0.0, t0 + seq / rate - time.monotonic()))
    print('done', seq, flush=True)
    time.sleep(1.0)
''')


def start_publisher(rate, duration):
    p = subprocess.Popen([sys.executable, '-c', PUB, str(rate), str(duration)],
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == 'ready'
    return p


def start_recorder(path, *extra):
    return subprocess.Popen(
        [str(BIN / 'recorder_node'), '--ros-args', '-p', f'output.path:={path}',
         '-p', 'discovery.interval_s:=0.2', *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for_messages(path, minimum, timeout=20.0):
    """Wait until a streaming reader sees ``minimum`` can/rx messages in the open file."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and len(seqs_streaming(path)) >= minimum:
            return
        time.sleep(0.2)
    raise AssertionError(f'recorder wrote fewer than {minimum} messages in {timeout} s')


def seqs_streaming(path):
    out = []
    with open(path, 'rb') as f:
        try:
            for _s, ch, msg in NonSeekingReader(f).iter_messages(log_time_order=False):
                if ch.topic == '/can/rx':
                    out.append(msg.log_time)
        except Exception:  # noqa: BLE001 - the end of an open or cut-off file
            pass
    return out


def read_rosbags(path):
    with AnyReader([Path(path)]) as reader:
        msgs = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages()]
        return msgs, {c.topic for c in reader.connections}


def test_records_latched_session_stream_and_parameters(tmp_path):
    path = tmp_path / 'run.mcap'
    # long enough for the recorder's start-up: its check that no other recorder is on the
    # domain (node_main.graph_guard) takes up to a few seconds on a loaded machine
    pub = start_publisher(rate=100, duration=25)
    try:
        time.sleep(0.5)  # the session is published before the recorder exists
        recorder = start_recorder(path, '-p', 'session.condition:=test-track')
        try:
            wait_for_messages(path, 150)
        finally:
            recorder.send_signal(signal.SIGINT)
            out, _ = recorder.communicate(timeout=30)
    finally:
        pub.kill()
        pub.wait()
    assert recorder.returncode == 0, out
    assert is_complete(path), out
    msgs, topics = read_rosbags(path)
    assert {'/can/rx', '/session', '/rosout'} <= topics
    sessions = [m for t, _, m in msgs if t == '/session']
    assert len(sessions) == 1 and sessions[0].participant_id == 'P33'  # transient local
    seqs = [int.from_bytes(bytes(m.data), 'little') for t, _, m in msgs if t == '/can/rx']
    assert len(seqs) >= 150
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # nothing lost once subscribed
    meta = read_metadata(path)
    session = meta['road2track.session']
    assert session['participant_id'] == 'P33' and session['run_id'] == 'P33-s2-test'
    assert session['condition'] == 'test-track' and session['session_number'] == '2'
    assert session['suite_version'] and session['start_time_utc'].endswith('Z')
    params = meta['road2track.parameters']
    assert params['pubnode.test.gain'] == '2.5'
    assert params['recorder.output.path'] == str(path)
    # the recorder's own status, recorded from /diagnostics under its stable name
    diags = [st for t, _, m in msgs if t == '/diagnostics' for st in m.status]
    assert diags and {(st.name, st.hardware_id) for st in diags} == {
        ('recorder: recording', str(path))}
    assert all(int(st.level) == 0 for st in diags)
    last = {kv.key: kv.value for kv in diags[-1].values}
    assert int(last['topics']) >= 2
    # subscribed topics with nothing written yet (what the demo waits on before it drives)
    assert '/can/rx' not in last['silent_topics'].split(',')


def test_kill_9_loses_at_most_one_second_and_recovers(tmp_path):
    path = tmp_path / 'crash.mcap'
    pub = start_publisher(rate=100, duration=12)
    recorder = start_recorder(path, '-p', 'storage.chunk_interval_s:=0.5')
    try:
        wait_for_messages(path, 200)
        time.sleep(1.0)
        t_kill = time.time_ns()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        recorder.kill()
        pub.kill()
        pub.wait()
    assert not is_complete(path)
    on_disk = seqs_streaming(path)  # readable as it is, up to the cut
    assert on_disk and t_kill - on_disk[-1] <= 1_000_000_000

    fixed = tmp_path / 'fixed.mcap'
    out = subprocess.run([str(BIN / 'road2track'), 'record', '--recover', str(path), '-o',
                          str(fixed)], capture_output=True, text=True, timeout=60,
                         env=os.environ)
    assert out.returncode == 0, out.stderr
    assert 'cut short' in out.stdout and str(fixed) in out.stdout
    msgs, topics = read_rosbags(fixed)
    can = [(t, m) for topic, t, m in msgs if topic == '/can/rx']
    assert len(can) == len(on_disk)
    last_log = can[-1][0]
    assert t_kill - last_log <= 1_000_000_000, f'{(t_kill - last_log) / 1e9:.2f} s lost'
    seqs = [int.from_bytes(bytes(m.data), 'little') for _, m in can]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    meta = read_metadata(fixed)
    assert meta['road2track.session']['participant_id'] == 'P33'


def test_kill_9_of_a_bag_recording_leaves_a_bag_that_recover_completes(tmp_path):
    """The default output, a rosbag2 bag: after kill -9 its metadata.yaml names the file and
    counts no more than is on the disk; record --recover makes it a complete bag."""
    from rosbags.rosbag2 import Reader

    from road2track_core.io import bag

    path = tmp_path / 'crash'
    pub = start_publisher(rate=100, duration=12)
    recorder = start_recorder(path, '-p', 'storage.chunk_interval_s:=0.2')
    try:
        wait_for_messages(path / 'crash_0.mcap', 200)
        time.sleep(1.5)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        recorder.kill()
        pub.kill()
        pub.wait()
    (f,) = bag.mcap_files(path)
    assert f == path / 'crash_0.mcap' and not is_complete(f)
    on_disk = seqs_streaming(f)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in bag.read_metadata(path)['topics_with_message_count']}
    assert 0 <= len(on_disk) - counts['/can/rx'] <= 150  # at most ~1 s of 100 Hz behind
    assert {'/can/rx', '/session'} <= set(counts)
    out = subprocess.run([str(BIN / 'road2track'), 'record', '--recover', str(path)],
                         capture_output=True, text=True, timeout=60, env=os.environ)
    assert out.returncode == 0, out.stderr
    fixed = tmp_path / 'crash_recovered'
    with Reader(fixed) as reader:
        got = {}
        for c, _t, _raw in reader.messages():
            got[c.topic] = got.get(c.topic, 0) + 1
        session = next(c for c in reader.connections if c.topic == '/session')
        assert session.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
    assert got['/can/rx'] == len(on_disk) and got['/session'] == 1


def test_bad_parameter_is_a_clear_error(tmp_path):
    out = subprocess.run([str(BIN / 'recorder_node'), '--ros-args', '-p',
                          f'output.path:={tmp_path / "x.mcap"}', '-p',
                          'storage.compression:=gzip'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'compression' in out.stderr and 'gzip' in out.stderr


def test_record_command_topic_filter_split_and_session_options(tmp_path):
    out = tmp_path / 'cmd.mcap'
    pub = start_publisher(rate=50, duration=12)
    try:
        rec = subprocess.run(
            [str(BIN / 'road2track'), 'record', '-o', str(out), '/can/rx', '--duration', '6',
             '--split-duration', '2', '--condition', 'on-road', '--planned-duration', '60',
             '-q'], capture_output=True, text=True, timeout=90, env=os.environ)
    finally:
        pub.kill()
        pub.wait()
    assert rec.returncode == 0, rec.stderr[-3000:]
    files = [Path(p) for p in rec.stdout.split()]
    assert len(files) >= 2
    assert [f.name for f in files] == [f'cmd_{k:03d}.mcap' for k in range(len(files))]
    seqs = []
    for f in files:
        assert is_complete(f)
        msgs, topics = read_rosbags(f)
        assert topics <= {'/can/rx'}
        seqs += [int.from_bytes(bytes(m.data), 'little') for _, _, m in msgs]
        meta = read_metadata(f)['road2track.session']
        # the topic's session fills what the options leave empty; the options' values stay
        assert meta['participant_id'] in ('', 'P33') and float(meta['planned_duration_s']) == 60
    assert seqs and seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # no gap across files


BURST = textwrap.dedent('''
    import struct, sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from road2track_interfaces.msg import CanFrame
    n = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('burst')
    pub = node.create_publisher(CanFrame, 'burst/can', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    m = CanFrame(id=0x10, dlc=4)
    for i in range(n):
        m.data = struct.pack('<I', i)
        pub.publish(m)
    print('sent', n, flush=True)
    time.sleep(3.0)
''')


def test_messages_lost_before_the_recorder_are_counted_not_silent(tmp_path):
    """A depth-1 publisher bursting: whatever DDS cannot deliver is reported as lost."""
    path = tmp_path / 'burst.mcap'
    recorder = start_recorder(path, '-p', 'topics:=[/burst/can]')
    try:
        pub = subprocess.run([sys.executable, '-c', BURST, '30000'], capture_output=True,
                             text=True, timeout=90, env=os.environ)
        assert 'sent 30000' in pub.stdout, pub.stderr
    finally:
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, out
    recorded = sum(1 for t, _, _ in read_messages(path) if t == '/burst/can')
    lost = int(read_metadata(path)['road2track.recorder.end']['lost_before_recorder'])
    assert recorded + lost == 30000, (recorded, lost)
    if lost:
        assert 'lost before the recorder got them' in out


def test_the_launcher_repairs_its_recorders_bag_after_kill_9(tmp_path):
    """A recorder killed under the suite's launcher (the demo's, launch_xml's): its bag is
    made complete in place, so rosbags opens it as it is, without record --recover."""
    from rosbags.rosbag2 import Reader

    from road2track.bringup import launch
    from road2track_core.io import bag

    path = tmp_path / 'run'
    pub = start_publisher(rate=100, duration=12)
    lau = launch.Launcher(tmp_path / 'logs')
    try:
        rec = lau.start(launch.NodeSpec(
            'recorder', 'recorder_node', 'road2track',
            parameters={'output.path': str(path), 'discovery.interval_s': 0.2,
                        'storage.chunk_interval_s': 0.2}))
        wait_for_messages(path / 'run_0.mcap', 200)
        time.sleep(1.0)
        t_kill = time.time_ns()
        rec.process.send_signal(signal.SIGKILL)
        rec.process.wait(timeout=10)
        on_disk = seqs_streaming(path / 'run_0.mcap')
        with pytest.raises(Exception):  # noqa: B017, PT011 - "File end magic is invalid"
            with Reader(path) as reader:
                list(reader.messages())
        with pytest.raises(launch.LaunchError, match=r'exited with status -9; its recording '
                           r'.*run was repaired in place \(1 file\(s\) without an end'):
            lau.check()
    finally:
        lau.stop_all()
        pub.kill()
        pub.wait()
    (f,) = bag.mcap_files(path)
    assert is_complete(f)
    with Reader(path) as reader:
        got = [t for c, t, _ in reader.messages() if c.topic == '/can/rx']
    assert len(got) == len(on_disk) > 200
    assert got == on_disk  # every message that had reached the disk, nothing else
    lost_s = (t_kill - got[-1]) / 1e9
    print(f'kill -9 under the launcher: {lost_s:.3f} s of 100 Hz lost, {len(got)} kept')
    assert lost_s <= 1.0


PUB_RUN = textwrap.dedent('''
    import sys, time, rclpy
    from road2track_interfaces.msg import Plan, SessionInfo
    from road2track_ros import qos
    who, sha = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node(f'run_{who}')
    session = node.create_publisher(SessionInfo, 'session', qos.LATCHED)
    plan = node.create_publisher(Plan, 'plan', qos.LATCHED)
    session.publish(SessionInfo(participant_id=who, condition='test-track', session_number=1,
                                run_id=f'{who}-s1'))
    plan.publish(Plan(plan_id=f'plan-{who}', sha256=sha * 64))
    print('ready', flush=True)
    time.sleep(float(sys.argv[3]))
''')


def test_a_second_runs_session_and_plan_are_refused(tmp_path):
    """Two runs on one graph: the recorder keeps the first run's session and plan only."""
    path = tmp_path / 'run.mcap'
    first = subprocess.Popen([sys.executable, '-c', PUB_RUN, 'P01', 'a', '12'],
                             stdout=subprocess.PIPE, text=True)
    assert first.stdout.readline().strip() == 'ready'
    recorder = start_recorder(path, '-p', 'diagnostics.period_s:=0.5')
    try:
        wait_for_topic(path, '/plan')
        second = subprocess.Popen([sys.executable, '-c', PUB_RUN, 'P02', 'b', '4'],
                                  stdout=subprocess.PIPE, text=True)
        assert second.stdout.readline().strip() == 'ready'
        # DDS discovery of the second run can take seconds on a loaded machine: wait for a
        # recorded diagnostics status that counts both refusals (chunks close every 0.5 s)
        wait_for_refusals(path, 2)
        second.kill()
        second.wait()
    finally:
        recorder.send_signal(signal.SIGINT)
        log, _ = recorder.communicate(timeout=30)
        first.kill()
        first.wait()
    assert 'a second session on the session topic (P02' in log, log
    assert 'a second plan on the plan topic (plan-P02' in log, log
    msgs = list(read_messages(path))
    assert {m.participant_id for t, m, _ in msgs if t == '/session'} == {'P01'}
    assert {m.plan_id for t, m, _ in msgs if t == '/plan'} == {'plan-P01'}
    diags = [{kv.key: kv.value for kv in st.values} for t, m, _ in msgs
             if t == '/diagnostics' for st in m.status if st.name == 'recorder: recording']
    assert int(diags[-1]['refused']) >= 2 and 'a second' in diags[-1]['last_refused']
    assert [int(d['refused']) for d in diags] == sorted(int(d['refused']) for d in diags)
    assert read_metadata(path)['road2track.session']['participant_id'] == 'P01'


def _refused(path):
    """The recorder's ``refused`` counts in its recorded diagnostics so far (an open file)."""
    return [int(kv.value) for t, m, _ in read_messages(path, on_damage=lambda _text: None)
            if t == '/diagnostics' for st in m.status if st.name == 'recorder: recording'
            for kv in st.values if kv.key == 'refused']


def wait_for_refusals(path, count, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and max(_refused(path), default=0) >= count:
            return
        time.sleep(0.3)
    raise AssertionError(f'no diagnostics with {count} refusals recorded in {timeout} s')


def wait_for_topic(path, topic, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            with open(path, 'rb') as f:
                try:
                    for _s, ch, _m in NonSeekingReader(f).iter_messages(log_time_order=False):
                        if ch.topic == topic:
                            return
                except Exception:  # noqa: BLE001, S110 - the end of an open file
                    pass
        time.sleep(0.2)
    raise AssertionError(f'no {topic} recorded in {timeout} s')
