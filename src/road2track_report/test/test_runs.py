import math

import numpy as np
import pytest

from road2track_core.io import Writer
from road2track_report import InputError
from road2track_report.runs import collect, find_mcap_files, normalize_condition

T0 = 1_790_000_000.0
VS = 'road2track_interfaces/msg/VehicleState'


def _stamp(t):
    sec = int(math.floor(t))
    return {'sec': sec, 'nanosec': int(round((t - sec) * 1e9)) % 1_000_000_000}


def _session(pid, cond, run_id, planned=60.0):
    return {'participant_id': pid, 'condition': cond, 'session_number': 1,
            'planned_duration_s': planned, 'run_id': run_id}


def write_run(path, pid='P1', cond='on-road', run_id=None, planned=60.0, t_start=0.0,
              t_end=60.0, rate=20.0, metadata=True, session_topic=False, prefix='/',
              ratings=((3.0, 0), (63.0, 1)), abort_at=None, chunk_size=1 << 20,
              speed=3.0):
    run_id = run_id or f'{pid}-{cond}'
    meta = {'road2track.session': {
        'participant_id': pid, 'condition': cond, 'session_number': '1', 'run_id': run_id,
        'planned_duration_s': str(planned), 'suite_version': 'test',
        'start_time_utc': '2026-09-21T00:00:00+00:00'}} if metadata else None
    session = _session(pid, cond, run_id, planned) if session_topic or metadata else \
        _session('', '', '', 0.0)
    with Writer(path, metadata=meta, chunk_size=chunk_size) as w:
        if session_topic:
            w.write(prefix + 'session', 'road2track_interfaces/msg/SessionInfo', session,
                    int(T0 * 1e9))
        w.write(prefix + 'misc/prompt', 'road2track_interfaces/msg/MiscPrompt',
                {'header': {'stamp': _stamp(T0), 'frame_id': ''}, 'minute_index': 0,
                 'run_time_s': 0.0, 'window_s': 10.0, 'session': session}, int(T0 * 1e9))
        for t_r, value in ratings:
            if t_start <= t_r <= t_end:
                w.write(prefix + 'misc/rating', 'road2track_interfaces/msg/MiscRating',
                        {'header': {'stamp': _stamp(T0 + t_r), 'frame_id': ''}, 'value': value,
                         'source': 0, 'run_time_s': t_r, 'minute_index': int(t_r // 60),
                         'session': session}, int((T0 + t_r) * 1e9))
        if abort_at is not None:
            w.write(prefix + 'abort', 'road2track_interfaces/msg/Abort',
                    {'header': {'stamp': _stamp(T0 + abort_at), 'frame_id': ''}, 'source': 1,
                     'reason': 'participant asked', 'session': session},
                    int((T0 + abort_at) * 1e9))
        for t in np.arange(t_start, t_end + 1e-9, 1.0 / rate):
            w.write(prefix + 'vehicle/state', VS, {
                'header': {'stamp': _stamp(T0 + t), 'frame_id': 'base_link'},
                'ax_mps2': math.sin(t), 'ay_mps2': 0.5, 'az_mps2': float('nan'),
                'roll_rate_radps': float('nan'), 'pitch_rate_radps': float('nan'),
                'yaw_rate_radps': 0.01, 'speed_mps': speed, 'steering_angle_rad': 0.0,
                'has_pose': False, 'x_m': 0.0, 'y_m': 0.0, 'heading_rad': 0.0, 'sequence': 0},
                int((T0 + t) * 1e9))
    return path


def kinds(study):
    return sorted((p.participant_id, p.kind) for p in study.problems)


def test_complete_pair_loads_with_identity_and_channels(tmp_path):
    write_run(tmp_path / 'a.mcap', 'P1', 'on-road')
    write_run(tmp_path / 'b.mcap', 'P1', 'test-track')
    study = collect([tmp_path])
    assert [r.label for r in study.runs] == ['P1 / on-road', 'P1 / test-track']
    assert study.problems == []
    road = study.run('P1', 'on-road')
    assert road.identity_source == 'metadata'
    assert road.planned_duration_s == 60.0
    assert road.vehicle.t[0] == pytest.approx(0.0)
    assert road.vehicle.duration_s == pytest.approx(60.0)
    assert road.vehicle.channels['ax'][20] == pytest.approx(math.sin(1.0))
    assert math.isnan(road.vehicle.channels['az'][0])
    assert [(r.t_s, r.value) for r in road.ratings] == [(3.0, 0)]
    assert road.prompts == [(0.0, 0, 10.0)]
    assert study.paired_participants() == ['P1']


def test_namespaced_topics_and_identity_from_the_session_topic(tmp_path):
    write_run(tmp_path / 'a.mcap', 'P2', 'track', metadata=False, session_topic=True,
              prefix='/car/')
    study = collect([tmp_path / 'a.mcap'])
    run = study.run('P2', 'test-track')  # 'track' is normalised
    assert run is not None and run.vehicle is not None
    assert run.identity_source == 'topic session'
    assert ('P2', 'no-metadata') in kinds(study)
    assert ('P2', 'unpaired') in kinds(study)


def test_unidentifiable_and_unknown_condition_runs_are_listed_not_used(tmp_path):
    write_run(tmp_path / 'anon.mcap', metadata=False)
    write_run(tmp_path / 'odd.mcap', 'P3', 'simulator-x')
    write_run(tmp_path / 'ok.mcap', 'P4', 'on-road')
    (tmp_path / 'junk.mcap').write_bytes(b'this is not an MCAP file at all')
    study = collect([tmp_path])
    assert [r.participant_id for r in study.runs] == ['P4']
    by_kind = {p.kind: p for p in study.problems}
    assert 'anon.mcap' in by_kind['no-metadata'].path
    assert by_kind['no-metadata'].consequence.startswith('not used')
    assert "'simulator-x'" in by_kind['unknown-condition'].detail
    assert 'junk.mcap' in by_kind['unreadable'].path


def test_truncated_file_keeps_its_readable_part(tmp_path):
    p = write_run(tmp_path / 'cut.mcap', 'P5', 'on-road', t_end=120.0, planned=120.0,
                  chunk_size=4096)
    data = p.read_bytes()
    p.write_bytes(data[:len(data) // 2])
    study = collect([p])
    run = study.run('P5', 'on-road')
    assert run.truncated
    assert 20.0 < run.vehicle.duration_s < 110.0
    k = kinds(study)
    assert ('P5', 'truncated') in k and ('P5', 'partial') in k


def test_split_run_is_merged_and_duplicates_keep_the_longest(tmp_path):
    write_run(tmp_path / 'part1.mcap', 'P6', 'on-road', run_id='r1', t_end=30.0,
              ratings=((3.0, 1),))
    write_run(tmp_path / 'part2.mcap', 'P6', 'on-road', run_id='r1', t_start=30.05,
              t_end=60.0, ratings=((33.0, 2),))
    write_run(tmp_path / 'retry.mcap', 'P6', 'on-road', run_id='r0', t_end=10.0)
    study = collect([tmp_path])
    run = study.run('P6', 'on-road')
    assert run.run_id == 'r1' and len(run.paths) == 2
    assert run.vehicle.duration_s == pytest.approx(60.0)
    assert np.all(np.diff(run.vehicle.t) > 0)
    assert [r.value for r in run.ratings] == [1, 2]
    k = kinds(study)
    assert ('P6', 'split') in k and ('P6', 'duplicate') in k
    dup = next(p for p in study.problems if p.kind == 'duplicate')
    assert 'retry.mcap' in dup.path and 'r1 is used' in dup.consequence


def test_short_runs_are_aborted_or_partial_and_gaps_are_listed(tmp_path):
    write_run(tmp_path / 'ab.mcap', 'P7', 'on-road', t_end=30.0, abort_at=29.0)
    write_run(tmp_path / 'short.mcap', 'P7', 'test-track', t_end=30.0)
    gap = tmp_path / 'gap.mcap'
    write_run(gap, 'P8', 'on-road', t_end=20.0, run_id='g')
    write_run(tmp_path / 'gap2.mcap', 'P8', 'on-road', run_id='g', t_start=25.0, t_end=60.0,
              ratings=())
    study = collect([tmp_path])
    by = {(p.participant_id, p.condition, p.kind): p for p in study.problems}
    assert 'aborted at 29 s' in by[('P7', 'on-road', 'aborted')].detail
    assert 'participant asked' in by[('P7', 'on-road', 'aborted')].detail
    assert 'ends at 30 s of 60 s' in by[('P7', 'test-track', 'partial')].detail
    assert '5.0 s at 20 s' in by[('P8', 'on-road', 'gap')].detail
    assert ('P8', 'on-road', 'late-start') not in by            # its first part starts at 0


def test_a_recording_that_begins_after_the_run_start_in_motion_is_flagged(tmp_path):
    write_run(tmp_path / 'late.mcap', 'P9', 'test-track', t_start=2.4, t_end=60.0)
    write_run(tmp_path / 'ok.mcap', 'P9', 'on-road', t_start=0.5, t_end=60.0)
    # late, but the car stood still then (the demo's run start comes before its pull-away)
    write_run(tmp_path / 'still.mcap', 'P10', 'test-track', t_start=2.8, t_end=60.0,
              speed=0.0)
    study = collect([tmp_path])
    late = [p for p in study.problems if p.kind == 'late-start']
    assert len(late) == 1 and late[0].condition == 'test-track', late
    assert late[0].participant_id == 'P9'
    assert 'begins 2.4 s after the run start, the car moving (speed 3.0 m/s)' in late[0].detail


def test_find_files_errors(tmp_path):
    with pytest.raises(InputError, match='no such file or folder'):
        find_mcap_files([tmp_path / 'nope'])
    (tmp_path / 'plan.csv').write_text('t\n')
    with pytest.raises(InputError, match='expected an .mcap'):
        find_mcap_files([tmp_path / 'plan.csv'])
    (tmp_path / 'empty').mkdir()
    with pytest.raises(InputError, match='no .mcap files'):
        find_mcap_files([tmp_path / 'empty'])
    with pytest.raises(InputError, match='no runs given'):
        find_mcap_files([])


def test_find_files_keeps_split_order(tmp_path):
    # a run split into 12 files: run_10 and run_11 come after run_9, not after run_1
    d = tmp_path / 'loose'
    d.mkdir()
    for k in (11, 0, 10, 2, 1, 9):
        (d / f'run_{k}.mcap').write_bytes(b'')
    (d / 'other.mcap').write_bytes(b'')
    names = [f.name for f in find_mcap_files([d])]
    assert names == ['other.mcap', 'run_0.mcap', 'run_1.mcap', 'run_2.mcap', 'run_9.mcap',
                     'run_10.mcap', 'run_11.mcap']


def test_nothing_usable_is_an_error_naming_the_files(tmp_path):
    write_run(tmp_path / 'anon.mcap', metadata=False)
    with pytest.raises(InputError, match='no usable run.*anon.mcap'):
        collect([tmp_path])


@pytest.mark.parametrize('text, expected', [
    ('on-road', 'on-road'), ('Road', 'on-road'), ('test track', 'test-track'),
    ('generated', 'generated'), ('lab', None)])
def test_normalize_condition(text, expected):
    assert normalize_condition(text) == expected


def _cdr(type_name, msg):
    from road2track_core.io import normalize_type, type_encoder

    full = normalize_type(type_name)
    return type_encoder(full)(msg)


def test_recorder_output_split_over_files_reads_as_one_run(tmp_path):
    """Files written by road2track's own recorder (split by size) are one complete run."""
    from recorder_node.recorder import McapRecorder, RecorderSettings, session_record

    meta = {'road2track.session': session_record('P9', 'test-track', 2, '', 60.0)}
    rec = McapRecorder(RecorderSettings(output=str(tmp_path / 'rec' / 'run.mcap'),
                                        max_file_bytes=65536, chunk_size_bytes=8192,
                                        fsync=False), metadata=meta)
    rec.add_topic('/vehicle/state', VS)
    rec.add_topic('/misc/rating', 'road2track_interfaces/msg/MiscRating')
    session = _session('P9', 'test-track', '', 60.0)
    for i in range(3001):  # 60 s at 50 Hz
        t = T0 + i * 0.02
        data = _cdr(VS, {'header': {'stamp': _stamp(t), 'frame_id': 'base_link'},
                         'ax_mps2': float(np.sin(i / 50)), 'ay_mps2': 0.1, 'az_mps2': 0.0,
                         'roll_rate_radps': 0.0, 'pitch_rate_radps': 0.0,
                         'yaw_rate_radps': 0.0, 'speed_mps': 2.0, 'steering_angle_rad': 0.0,
                         'has_pose': True, 'x_m': float(i), 'y_m': 0.0, 'heading_rad': 0.0,
                         'sequence': i % 16})
        rec.put('/vehicle/state', data, int(t * 1e9))
        if i in (0, 2600):
            rec.put('/misc/rating', _cdr('road2track_interfaces/msg/MiscRating', {
                'header': {'stamp': _stamp(t), 'frame_id': ''}, 'value': 1 if i else 0,
                'source': 0, 'run_time_s': i * 0.02, 'minute_index': int(i * 0.02 // 60),
                'session': session}), int(t * 1e9))
    stats = rec.close()
    assert len(stats.files) > 1  # really split
    study = collect([tmp_path / 'rec'])
    assert [r.label for r in study.runs] == ['P9 / test-track']
    run = study.runs[0]
    assert len(run.paths) == len(stats.files)
    assert run.vehicle.t.size == 3001
    assert run.vehicle.duration_s == pytest.approx(60.0)
    assert [r.value for r in run.ratings] == [0, 1]
    assert {p.kind for p in study.problems} == {'split', 'unpaired'}


def test_recorder_reports_are_listed(tmp_path):
    write_run(tmp_path / 'drop.mcap', 'P1', 'on-road')
    write_run(tmp_path / 'kill.mcap', 'P1', 'test-track')
    # Add the recorder's own records as it writes them (a finished and an unfinished file).
    from mcap.writer import Writer as RawWriter

    for name, records in (('drop.mcap', {'road2track.recorder': {'x': '1'},
                                         'road2track.recorder.end': {'written': '900',
                                                                     'dropped': '12'}}),
                          ('kill.mcap', {'road2track.recorder': {'x': '1'}})):
        src = tmp_path / name
        out = tmp_path / 'with' / name
        out.parent.mkdir(exist_ok=True)
        from mcap.reader import make_reader

        with open(src, 'rb') as f, open(out, 'wb') as g:
            reader = make_reader(f)
            w = RawWriter(g)
            w.start(profile='ros2')
            schemas, channels = {}, {}
            for md in reader.iter_metadata():
                w.add_metadata(md.name, md.metadata)
            for k, v in records.items():
                w.add_metadata(k, v)
            for schema, channel, message in reader.iter_messages():
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding,
                                                           schema.data)
                if channel.id not in channels:
                    channels[channel.id] = w.register_channel(
                        channel.topic, channel.message_encoding, schemas[schema.id])
                w.add_message(channels[channel.id], message.log_time, message.data,
                              message.publish_time)
            w.finish()
    study = collect([tmp_path / 'with'])
    by = {p.kind: p for p in study.problems}
    assert 'dropped 12 message(s)' in by['recorder-dropped'].detail
    assert by['unfinished'].participant_id == 'P1'
    assert by['unfinished'].condition == 'test-track'


def test_loading_in_processes_gives_the_same_study(tmp_path):
    write_run(tmp_path / 'a.mcap', 'P1', 'on-road')
    write_run(tmp_path / 'b.mcap', 'P1', 'test-track', t_end=30.0)
    write_run(tmp_path / 'c.mcap', metadata=False)
    one = collect([tmp_path], jobs=1)
    two = collect([tmp_path], jobs=2)
    assert [r.label for r in one.runs] == [r.label for r in two.runs]
    assert [p.as_row() for p in one.problems] == [p.as_row() for p in two.problems]
    for a, b in zip(one.runs, two.runs, strict=True):
        assert np.array_equal(a.vehicle.t, b.vehicle.t)
        assert a.ratings == b.ratings
    with pytest.raises(InputError, match='jobs'):
        collect([tmp_path], jobs=-1)
