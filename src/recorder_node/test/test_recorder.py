"""The recorder core (no ROS): MCAP layout, crash safety, splitting, back-pressure, disk full."""

import os
from pathlib import Path
import time

from mcap.reader import NonSeekingReader, make_reader
import pytest
from rosbags.highlevel import AnyReader

from recorder_node import recorder as rec
from road2track_core.io import (
    is_complete,
    iter_records,
    qos_profiles_yaml,
    read_metadata,
    type_encoder,
)
from road2track_core.vocabulary import EventLevel

CAN = 'road2track_interfaces/msg/CanFrame'
VS = 'road2track_interfaces/msg/VehicleState'


def _encoder(type_name):
    return type_encoder(type_name)


ENC_CAN = _encoder(CAN)
ENC_VS = _encoder(VS)


def can_bytes(i):
    return ENC_CAN({'header': {'stamp': {'sec': i // 100, 'nanosec': (i % 100) * 10_000_000},
                               'frame_id': 'vcan0'},
                    'id': 0x100 + i % 16, 'is_extended_id': False, 'is_fd': False,
                    'is_error_frame': False, 'is_remote_frame': False, 'is_rx': True, 'dlc': 8,
                    'data': bytes([(i + k) % 256 for k in range(8)])})


def vs_bytes(i):
    return ENC_VS({'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': 'base_link'},
                   'ax_mps2': 0.01 * i, 'ay_mps2': -0.02 * i, 'az_mps2': float('nan'),
                   'roll_rate_radps': 0.0, 'pitch_rate_radps': 0.0, 'yaw_rate_radps': 0.001 * i,
                   'speed_mps': 5.0, 'steering_angle_rad': 0.0, 'has_pose': False, 'x_m': 0.0,
                   'y_m': 0.0, 'heading_rad': 0.0, 'sequence': i})


def rosbags_messages(path):
    with AnyReader([Path(path)]) as reader:
        out = []
        for conn, t, raw in reader.messages():
            out.append((conn.topic, t, reader.deserialize(raw, conn.msgtype)))
        return out, {c.topic: c.msgtype for c in reader.connections}


def streaming_messages(path):
    """Messages a streaming reader gets from a (possibly cut-off) file, up to the damage."""
    out = []
    with open(path, 'rb') as f:
        try:
            for _schema, channel, msg in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append((channel.topic, msg.log_time))
        except Exception:  # noqa: BLE001 - the cut-off end
            pass
    return out


def make(tmp_path, name='run.mcap', events=None, **kw):
    settings = rec.RecorderSettings(output=str(tmp_path / name), **kw)
    meta = {rec.SESSION_RECORD: rec.session_record('P33', 'test-track', 2, 'P33-s2', 300.0)}
    r = rec.McapRecorder(settings, metadata=meta,
                         on_event=(lambda lvl, txt: events.append((lvl, txt)))
                         if events is not None else None)
    r.add_topic('/can/rx', CAN, qos_profiles_yaml(
        [{'depth': 200, 'reliability': 'reliable', 'durability': 'volatile'}]))
    r.add_topic('/vehicle/state', VS)
    return r


def test_file_is_ros2_mcap_with_definitions_zstd_and_session(tmp_path):
    r = make(tmp_path)
    t0 = 1_700_000_000_000_000_000
    for i in range(500):
        r.put('/can/rx', can_bytes(i), t0 + i * 10_000_000)
        if i % 5 == 0:
            r.put('/vehicle/state', vs_bytes(i), t0 + i * 10_000_000 + 1)
    stats = r.close()
    path = tmp_path / 'run.mcap'
    assert stats.received == stats.written == 600 and stats.dropped == 0
    assert stats.files == [str(path)]
    assert is_complete(path)

    with open(path, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {CAN, VS}
        assert all(s.encoding == 'ros2msg' for s in schemas.values())
        assert 'MSG: std_msgs/Header' in schemas[CAN].data.decode()
        assert {ci.compression for ci in summary.chunk_indexes} == {'zstd'}
        counts = {summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items()}
        assert counts == {'/can/rx': 500, '/vehicle/state': 100}
        qos = {c.topic: c.metadata.get('offered_qos_profiles', '')
               for c in summary.channels.values()}
        assert 'depth: 200' in qos['/can/rx']

    msgs, types = rosbags_messages(path)
    assert types == {'/can/rx': CAN, '/vehicle/state': VS}
    can = [m for topic, _, m in msgs if topic == '/can/rx']
    assert [m.id for m in can[:3]] == [0x100, 0x101, 0x102]
    assert bytes(can[7].data) == bytes([(7 + k) % 256 for k in range(8)])
    vs = [m for topic, _, m in msgs if topic == '/vehicle/state']
    assert vs[-1].sequence == 495 and vs[-1].ax_mps2 == pytest.approx(4.95)

    meta = read_metadata(path)
    session = meta[rec.SESSION_RECORD]
    assert session['participant_id'] == 'P33' and session['condition'] == 'test-track'
    assert session['session_number'] == '2' and float(session['planned_duration_s']) == 300.0
    assert set(rec.SESSION_KEYS) <= set(session)
    assert meta['road2track.recorder.end']['written'] == '600'


def test_topics_without_messages_are_listed(tmp_path):
    r = make(tmp_path)
    r.put('/can/rx', can_bytes(0), 1_000)
    r.close()
    with open(tmp_path / 'run.mcap', 'rb') as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics == {'/can/rx', '/vehicle/state'}


def test_open_file_is_durable_within_the_chunk_interval(tmp_path):
    """What a kill -9 or power loss leaves: every message older than one interval is there."""
    r = make(tmp_path, chunk_interval_s=0.2)
    sent = []
    start = time.monotonic()
    i = 0
    while time.monotonic() - start < 1.5:
        t = time.time_ns()
        r.put('/can/rx', can_bytes(i), t)
        sent.append(t)
        i += 1
        time.sleep(0.002)
    time.sleep(0.45)  # > 2 intervals: everything sent must now be on disk
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes((tmp_path / 'run.mcap').read_bytes())  # the file as a crash leaves it
    r.close()
    assert not is_complete(snapshot)
    on_disk = streaming_messages(snapshot)
    assert len(on_disk) == len(sent)
    result = rec.recover(snapshot)
    assert result['messages'] == len(sent) and not result['complete']
    assert read_metadata(result['output'])[rec.SESSION_RECORD]['participant_id'] == 'P33'
    msgs, _ = rosbags_messages(result['output'])
    assert [t for _, t, _ in msgs] == sent


@pytest.mark.parametrize('fraction', [0.15, 0.5, 0.77, 0.99])
def test_recover_truncated_file_keeps_every_complete_chunk(tmp_path, fraction):
    r = make(tmp_path, chunk_size_bytes=4096)
    for i in range(3000):
        r.put('/can/rx', can_bytes(i), 1_000_000 + i * 1000)
    r.close()
    data = (tmp_path / 'run.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * fraction)])
    result = rec.recover(cut, tmp_path / 'fixed.mcap')
    assert not result['complete'] and result['stopped_at'].startswith('truncated')
    assert result['output'] == str(tmp_path / 'fixed.mcap')
    msgs, types = rosbags_messages(tmp_path / 'fixed.mcap')
    # a prefix of what was written, nothing invented, nothing reordered
    assert [t for _, t, _ in msgs] == [1_000_000 + i * 1000 for i in range(len(msgs))]
    assert len(msgs) == result['messages'] == len(streaming_messages(cut))
    assert len(msgs) >= int(3000 * fraction) - 400  # at most about one chunk lost
    assert types == {'/can/rx': CAN, '/vehicle/state': VS}
    assert is_complete(tmp_path / 'fixed.mcap')


def test_recover_complete_file_and_bad_inputs(tmp_path):
    r = make(tmp_path)
    r.put('/can/rx', can_bytes(1), 5)
    r.close()
    result = rec.recover(tmp_path / 'run.mcap', tmp_path / 'copy.mcap')
    assert result['complete'] and result['messages'] == 1
    with pytest.raises(ValueError, match='must differ'):
        rec.recover(tmp_path / 'run.mcap', tmp_path / 'run.mcap')
    (tmp_path / 'notes.txt').write_text('not a recording')
    with pytest.raises(ValueError, match='not an MCAP file'):
        rec.recover(tmp_path / 'notes.txt', tmp_path / 'x.mcap')
    with pytest.raises(FileNotFoundError, match='nothere.mcap'):
        rec.recover(tmp_path / 'nothere.mcap')


def test_split_by_size_numbers_files_and_loses_nothing(tmp_path):
    r = make(tmp_path, max_file_bytes=64 * 1024, chunk_size_bytes=8192, chunk_interval_s=0.05,
             compression='none')
    n = 6000
    for i in range(n):
        r.put('/can/rx', can_bytes(i), 1_000 + i)
        if i % 500 == 0:
            time.sleep(0.06)  # let chunks (and size checks) happen
    stats = r.close()
    files = [Path(f) for f in stats.files]
    assert len(files) >= 2
    assert [f.name for f in files] == [f'run_{k:03d}.mcap' for k in range(len(files))]
    total = []
    for f in files:
        assert is_complete(f)
        assert read_metadata(f)[rec.SESSION_RECORD]['run_id'] == 'P33-s2'
        msgs, _ = rosbags_messages(f)
        total += [t for _, t, _ in msgs]
    assert total == [1_000 + i for i in range(n)]
    assert not (tmp_path / 'run.mcap').exists()


def test_split_by_duration(tmp_path):
    clock = [0]
    settings = rec.RecorderSettings(output=str(tmp_path / 'd.mcap'), max_file_duration_s=2.0,
                                    chunk_interval_s=0.05)
    r = rec.McapRecorder(settings, clock_ns=lambda: clock[0])
    r.add_topic('/can/rx', CAN)
    for second in range(5):
        clock[0] = second * 1_000_000_000
        for i in range(10):
            r.put('/can/rx', can_bytes(i), clock[0] + i)
        time.sleep(0.15)
    stats = r.close()
    assert [Path(f).name for f in stats.files] == ['d_000.mcap', 'd_001.mcap', 'd_002.mcap']
    counts = [len(rosbags_messages(f)[0]) for f in stats.files]
    assert counts == [20, 20, 10]


@pytest.fixture
def small_disk(tmp_path):
    """A 512 kB tmpfs (root only), unmounted afterwards."""
    import subprocess

    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    disk = tmp_path / 'disk'
    disk.mkdir()
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=512k', 'tmpfs', str(disk)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs: {r.stderr.strip()}')
    try:
        yield disk
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)


def _put_until(r, start, done, timeout_s=20.0):
    i, deadline = start, time.monotonic() + timeout_s
    while time.monotonic() < deadline and not done(r.stats()):
        for _ in range(100):
            r.put('/can/rx', can_bytes(i), 1_000 + i)
            i += 1
        time.sleep(0.01)
    return i


def test_disk_full_is_reported_and_recording_resumes(small_disk):
    """A real ENOSPC (a small tmpfs fills up); space freed: recording resumes by itself."""
    filler = small_disk / 'filler'
    with open(filler, 'wb') as f:
        f.write(b'\0' * (300 << 10))
    events = []
    r = make(small_disk, events=events, max_file_bytes=64 * 1024, chunk_size_bytes=8192,
             chunk_interval_s=0.05, disk_retry_s=0.2, compression='none')
    i = _put_until(r, 0, lambda s: s.disk_full)
    assert r.stats().disk_full, events
    filler.unlink()  # space freed
    i = _put_until(r, i, lambda s: not s.disk_full and s.dropped_write_error > 0)
    written_after = r.stats().written
    _put_until(r, i, lambda s: s.written > written_after + 1000)
    stats = r.close()
    errors = [t for lvl, t in events if lvl == 'error']
    assert any('disk full' in t and str(small_disk) in t for t in errors), events
    assert any('continues in' in t for _, t in events), events
    assert 'disk full' in stats.last_error and not stats.disk_full  # resumed
    assert stats.dropped_write_error > 0
    assert stats.received == stats.written + stats.dropped
    # every message reported as written is readable, before and after the full disk
    readable = sum(1 for f in stats.files for _ in iter_records(
        f, on_damage=lambda text: None, log_time_order=False))
    # a chunk that reached the disk just before the write that failed is readable, though
    # counted as lost: the count errs on the safe side
    assert stats.written <= readable <= stats.received


def test_a_split_never_overwrites_a_file(tmp_path):
    """A file where the next split would go (a user's, a symlink) is skipped, never written."""
    (tmp_path / 'run_001.mcap').symlink_to('/dev/full')
    (tmp_path / 'run_002.mcap').write_bytes(b'the user\'s file')
    events = []
    r = make(tmp_path, events=events, max_file_bytes=64 * 1024, chunk_size_bytes=8192,
             chunk_interval_s=0.05, disk_retry_s=0.2, compression='none')
    _put_until(r, 0, lambda s: len(s.files) >= 2 and s.written > 3000)
    stats = r.close()
    assert stats.files[:2] == [str(tmp_path / 'run_000.mcap'), str(tmp_path / 'run_003.mcap')]
    assert (tmp_path / 'run_002.mcap').read_bytes() == b'the user\'s file'
    assert any('run_001.mcap' in t for lvl, t in events if lvl == 'error'), events


def test_full_queue_drops_are_counted_and_reported(tmp_path):
    events = []
    r = make(tmp_path, events=events, queue_warn_messages=50, queue_max_messages=100)
    data = can_bytes(0)
    for i in range(200_000):
        r.put('/can/rx', data, i)
    stats = r.close()
    assert stats.dropped_queue_full > 0
    assert stats.received == 200_000 == stats.written + stats.dropped_queue_full
    assert any(lvl == EventLevel.WARNING and 'back-pressure' in t for lvl, t in events)
    assert any(lvl == 'error' and 'dropped' in t for lvl, t in events)
    assert len(rosbags_messages(tmp_path / 'run.mcap')[0]) == stats.written


def test_session_metadata_update_supersedes(tmp_path):
    r = make(tmp_path)
    r.put('/can/rx', can_bytes(0), 1)
    r.add_metadata(rec.SESSION_RECORD, rec.session_record('P07', 'on-road', 1, 'P07-s1', 1500))
    r.close()
    assert read_metadata(tmp_path / 'run.mcap')[rec.SESSION_RECORD][
        'participant_id'] == 'P07'


def test_first_file_that_cannot_be_created_raises(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    with pytest.raises(OSError, match='cannot create'):
        rec.McapRecorder(rec.RecorderSettings(output=str(blocker / 'sub' / 'x.mcap')))


@pytest.mark.parametrize('kw, message', [
    ({'output': ''}, 'output'),
    ({'compression': 'gzip'}, 'compression'),
    ({'chunk_interval_s': 2.0}, 'chunk_interval_s'),
    ({'max_file_bytes': 10}, 'max_file_bytes'),
    ({'max_file_duration_s': 0.5}, 'max_file_duration_s'),
    ({'queue_max_messages': 5, 'queue_warn_messages': 10}, 'queue_max_messages'),
])
def test_settings_errors_name_the_setting(kw, message):
    args = {'output': 'x.mcap', **kw}
    with pytest.raises(rec.ConfigError, match=message):
        rec.RecorderSettings(**args)


def test_helpers():
    assert rec.split_path('/d/run.mcap', 3) == Path('/d/run_003.mcap')
    assert rec.split_path('/d/run', 0) == Path('/d/run_000.mcap')
    assert rec.topic_matches('/can/rx', [], [])
    assert rec.topic_matches('/can/rx', ['can/rx'], [])
    assert not rec.topic_matches('/can/tx', ['can/rx'], [])
    assert not rec.topic_matches('/can/rx', [], ['re:/can/.*'])
    assert rec.topic_matches('/misc/rating', ['re:/misc/.*'], ['/misc/ndrt'])
    assert rec.flatten_parameters({'a': {'b': 1, 'c': [1, 2]}, 'd': 'x'}) == {
        'a.b': '1', 'a.c': '[1, 2]', 'd': 'x'}
    with pytest.raises(rec.ConfigError, match='planned_duration_s'):
        rec.session_record(planned_duration_s=-1)


# -- rosbag2 bags -----------------------------------------------------------------------------
LATCHED_QOS = qos_profiles_yaml(
    [{'depth': 1, 'reliability': 'reliable', 'durability': 'transient_local'}])


def bag_reader(path):
    from rosbags.rosbag2 import Reader

    return Reader(Path(path))


def test_bag_is_a_rosbag2_directory_with_metadata_and_qos(tmp_path):
    from road2track_core.io import bag

    r = make(tmp_path, name='run')
    r.add_topic('/plan', 'std_msgs/msg/String', LATCHED_QOS)
    t0 = 1_700_000_000_000_000_000
    for i in range(300):
        r.put('/can/rx', can_bytes(i), t0 + i * 10_000_000)
    r.put('/plan', ENC_STR({'data': 'plan'}), t0 + 5)
    stats = r.close()
    d = tmp_path / 'run'
    assert sorted(p.name for p in d.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    assert stats.files == [str(d / 'run_0.mcap')] and bag.mcap_files(d) == [d / 'run_0.mcap']
    info = bag.read_metadata(d)
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run_0.mcap'] and info['message_count'] == 301
    assert info['starting_time']['nanoseconds_since_epoch'] == t0
    assert info['duration']['nanoseconds'] == 299 * 10_000_000
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {'/can/rx': 300, '/vehicle/state': 0, '/plan': 1}
    with bag_reader(d) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == {'/can/rx', '/vehicle/state', '/plan'}
        (plan_qos,) = conns['/plan'].ext.offered_qos_profiles
        assert plan_qos.durability.name == 'TRANSIENT_LOCAL' and plan_qos.depth == 1
        assert conns['/can/rx'].ext.offered_qos_profiles[0].depth == 200
        n = sum(1 for _ in reader.messages())
        assert n == reader.message_count == 301
    # the session metadata is in the MCAP file as before
    assert read_metadata(d / 'run_0.mcap')[rec.SESSION_RECORD]['participant_id'] == 'P33'


ENC_STR = _encoder('std_msgs/msg/String')


def test_bag_splits_are_one_bag(tmp_path):
    from road2track_core.io import bag

    r = make(tmp_path, name='split', max_file_bytes=64 * 1024, chunk_size_bytes=4096,
             compression='none')
    for i in range(6000):
        r.put('/can/rx', can_bytes(i), 1_000_000_000 + i * 1_000_000)
    stats = r.close()
    d = tmp_path / 'split'
    files = bag.mcap_files(d)
    assert len(files) >= 3 and [f.name for f in files] == [f'split_{k}.mcap'
                                                            for k in range(len(files))]
    assert [str(f) for f in files] == stats.files
    # a split comes when due, however many messages wait (a full queue is written in batches
    # of thousands): a file outgrows the limit by at most a chunk and SPLIT_CHECK messages
    assert all(f.stat().st_size <= 64 * 1024 + 4096 + 128 * 200 for f in files[:-1])
    info = bag.read_metadata(d)
    assert sum(f['message_count'] for f in info['files']) == info['message_count'] == 6000
    assert all(f['message_count'] > 0 for f in info['files'][:-1])  # a split may end it
    with bag_reader(d) as reader:
        times = [t for _, t, _ in reader.messages()]
    assert times == [1_000_000_000 + i * 1_000_000 for i in range(6000)]
    # the rebuilt metadata (ros2 bag reindex) equals the one the recorder kept
    rebuilt = bag.metadata_from_files(d)['rosbag2_bagfile_information']
    for key in ('relative_file_paths', 'message_count', 'starting_time', 'duration', 'files'):
        assert rebuilt[key] == info[key], key


def test_a_killed_recording_leaves_a_bag_and_recover_completes_it(tmp_path):
    """kill -9 mid-recording: metadata.yaml names the files and counts what is on the disk;
    record --recover rewrites the bag complete, for every reader."""
    import shutil

    from road2track_core.io import bag

    r = make(tmp_path, name='crash', chunk_interval_s=0.1, metadata_interval_s=0.2)
    r.add_topic('/plan', 'std_msgs/msg/String', LATCHED_QOS)
    r.put('/plan', ENC_STR({'data': 'plan'}), time.time_ns())
    sent = 1
    start = time.monotonic()
    while time.monotonic() - start < 1.2:
        r.put('/can/rx', can_bytes(sent), time.time_ns())
        sent += 1
        time.sleep(0.002)
    time.sleep(0.6)  # several flush and metadata intervals: everything is on the disk
    snap = tmp_path / 'snap' / 'crash'
    shutil.copytree(tmp_path / 'crash', snap)  # the bag as a kill -9 leaves it
    r.close()
    info = bag.read_metadata(snap)
    (f,) = bag.mcap_files(snap)
    assert not is_complete(f)
    assert info['message_count'] == len(streaming_messages(f)) == sent
    result = rec.recover(snap)
    out = tmp_path / 'snap' / 'crash_recovered'
    assert result['output'] == str(out) and result['messages'] == sent
    assert not result['complete']
    with bag_reader(out) as reader:
        assert sum(1 for _ in reader.messages()) == sent
        plan = next(c for c in reader.connections if c.topic == '/plan')
        assert plan.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
    with pytest.raises(FileExistsError):
        rec.recover(snap)


def test_bag_output_must_be_new(tmp_path):
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'x').write_text('x')
    with pytest.raises(rec.ConfigError, match='exists and is not empty'):
        rec.RecorderSettings(output=str(tmp_path / 'old'))
    assert rec.is_bag_output('recordings/run') and not rec.is_bag_output('run.mcap')
    assert rec.default_output_path().suffix == '' and rec.default_output_path().parent.name == (
        'recordings')


def test_a_second_session_or_plan_is_refused():
    ident = rec.RunIdentity()
    assert ident.check_session({'participant_id': 'P01', 'condition': 'test-track',
                                'session_number': 1, 'run_id': ''}) is None
    # the same session again, its run id filled in later, its state changing: this run's
    assert ident.check_session({'participant_id': 'P01', 'condition': 'test-track',
                                'session_number': 1, 'run_id': 'P01-s1'}) is None
    assert ident.check_session({'participant_id': 'P01', 'run_id': 'P01-s1'}) is None
    why = ident.check_session({'participant_id': 'P02', 'condition': 'test-track',
                               'session_number': 1, 'run_id': 'P02-s1'})
    assert why is not None and 'a second session' in why and 'P02' in why and 'P01' in why
    assert ident.check_session({'participant_id': 'P01', 'run_id': 'P01-s2'}) is not None
    assert ident.check_plan('a' * 64, 'plan-A') is None
    assert ident.check_plan('a' * 64, 'plan-A') is None  # latched again: the same plan
    why = ident.check_plan('b' * 64, 'plan-B')
    assert why is not None and 'a second plan' in why and 'plan-B' in why and 'plan-A' in why
    assert len(ident.refused) == 3


@pytest.mark.parametrize('output', ['run', 'run.mcap'])
def test_repair_makes_a_crashed_recording_readable_in_place(tmp_path, output):
    """What the launcher does after a recorder crash: every tool then opens the recording."""
    r = make(tmp_path, name=output, chunk_size_bytes=4096, chunk_interval_s=0.05)
    _put_until(r, 0, lambda s: s.written > 2000)
    written = r.close().written
    (f,) = rec.recording_files(tmp_path / output)
    # as a kill -9 leaves it: cut inside the data section (no summary, no footer)
    raw = f.read_bytes()
    cut = raw[:len(raw) // 2]
    f.write_bytes(cut)
    assert not is_complete(f)
    with pytest.raises(Exception):  # noqa: B017, PT011 - rosbags: "File end magic is invalid"
        rosbags_messages(tmp_path / output if output == 'run' else f)
    streamed = sum(1 for _ in iter_records(f, on_damage=lambda t: None))
    assert 0 < streamed < written
    fixed = rec.repair(tmp_path / output)
    assert [x['messages'] for x in fixed] == [streamed] and is_complete(f)
    msgs, _ = rosbags_messages(tmp_path / output if output == 'run' else f)
    assert len([m for m in msgs if m[0] == '/can/rx']) == streamed
    assert rec.repair(tmp_path / output) == []  # complete now: nothing to do
    assert sorted(p.name for p in f.parent.iterdir() if p.name.startswith('.')) == []
