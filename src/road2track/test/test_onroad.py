"""The demo's on-road recording: deterministic, a suite recording the planner reads."""

import math

import numpy as np
import pytest

from road2track import demo, onroad
from road2track_core import io as mcap_io


def messages(path):
    return [(t, m, ns) for t, m, ns in mcap_io.read_messages(path)]


def test_same_seed_same_drive_and_planner_reads_it(tmp_path):
    a = onroad.write_onroad_mcap(tmp_path / 'a.mcap', duration_s=30, seed=3)
    b = onroad.write_onroad_mcap(tmp_path / 'b.mcap', duration_s=30, seed=3)
    c = onroad.write_onroad_mcap(tmp_path / 'c.mcap', duration_s=30, seed=4)
    ma, mb, mc = messages(a), messages(b), messages(c)
    va = [m.ax_mps2 for t, m, _ in ma if t == '/vehicle/state']
    assert va == [m.ax_mps2 for t, m, _ in mb if t == '/vehicle/state']
    assert va != [m.ax_mps2 for t, m, _ in mc if t == '/vehicle/state']
    states = [m for t, m, _ in ma if t == '/vehicle/state']
    assert len(states) == 30 * 50 + 1
    dt = np.diff([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
    assert np.allclose(dt, 0.02, atol=1e-6)
    assert all(not s.has_pose and math.isnan(s.steering_angle_rad) for s in states)
    az = np.array([s.az_mps2 for s in states])
    assert 0.1 < np.sqrt(np.mean(az ** 2)) < 0.3
    meta = mcap_io.read_metadata(a)['road2track.session']
    assert meta['condition'] == 'on-road' and meta['participant_id'] == 'P00'
    assert float(meta['planned_duration_s']) == 30.0 and 'seed=3' in meta['generator']
    sig = onroad.onroad_signals(30, seed=3)
    assert [s.ax_mps2 for s in states] == pytest.approx(list(sig['ax']))
    from mpc_planner_node.reference import read_reference

    ref = read_reference(a)
    assert len(ref.t_s) > 0 and float(np.max(np.abs(ref.ay_mps2))) > 0.5


def test_trim_recording_keeps_the_start_and_metadata(tmp_path):
    full = onroad.write_onroad_mcap(tmp_path / 'full.mcap', duration_s=40, seed=1)
    cut = demo.trim_recording(full, tmp_path / 'cut.mcap', 25.0)
    states = [m for t, m, _ in mcap_io.read_messages(cut) if t == '/vehicle/state']
    assert len(states) == 25 * 50 + 1
    first = [m for t, m, _ in mcap_io.read_messages(full) if t == '/vehicle/state'][:5]
    assert [s.ax_mps2 for s in states[:5]] == [s.ax_mps2 for s in first]
    meta = mcap_io.read_metadata(cut)['road2track.session']
    assert float(meta['planned_duration_s']) == 25.0 and meta['condition'] == 'on-road'
    (tmp_path / 'empty.mcap').write_bytes(b'')
    with mcap_io.Writer(tmp_path / 'nostate.mcap') as w:
        w.write('/misc/rating', 'road2track_interfaces/msg/MiscRating',
                {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''}, 'value': 1,
                 'source': 0, 'run_time_s': 0.0, 'minute_index': 0,
                 'session': {'participant_id': '', 'condition': '', 'session_number': 0,
                             'planned_duration_s': 0.0, 'run_id': ''}}, 1)
    with pytest.raises(demo.DemoError, match='no vehicle/state'):
        demo.trim_recording(tmp_path / 'nostate.mcap', tmp_path / 'x.mcap', 10)


def test_demo_settings_are_checked(tmp_path):
    with pytest.raises(ValueError, match='duration_s'):
        demo.DemoSettings(out_dir=tmp_path, duration_s=5)
    with pytest.raises(FileNotFoundError, match='nothere.mcap'):
        demo.DemoSettings(out_dir=tmp_path, drive=tmp_path / 'nothere.mcap')


def test_format_table_marks_missing_cases():
    import pandas as pd

    t = pd.DataFrame([{'axis': 'x', 'unit': 'm/s^1.5', 'generated': 1.0, 'generated_pct': -50.0,
                       'test-track': 1.5, 'test-track_pct': -25.0, 'on-road': 2.0},
                      {'axis': 'z', 'unit': 'm/s^1.5', 'generated': float('nan'),
                       'generated_pct': float('nan'), 'test-track': 0.1,
                       'test-track_pct': 0.0, 'on-road': 0.1}])
    text = demo.format_table(t)
    lines = text.splitlines()
    assert 'generated' in lines[0] and 'on-road' in lines[0]
    assert lines[2].split() == ['MSDV_x', 'm/s^1.5', '1.00', '-50%', '1.50', '-25%', '2.00']
    assert lines[3].split()[:4] == ['MSDV_z', 'm/s^1.5', 'x', 'x']


def test_trim_gives_a_foreign_drive_a_session_the_report_uses(tmp_path):
    full = onroad.write_onroad_mcap(tmp_path / 'full.mcap', duration_s=30, seed=2)
    # a drive recorded elsewhere: vehicle/state only, no metadata
    bare = tmp_path / 'bare.mcap'
    with mcap_io.Writer(bare) as w:
        for m in __import__('recorder_node.replay', fromlist=['iter_raw']).iter_raw(full):
            if m.topic == '/vehicle/state':
                w.channel(m.topic, m.type_name, m.qos)
                w.write(m.topic, m.type_name, m.data, m.log_time_ns)
    assert demo.onroad_participant(bare) == 'P00'
    cut = demo.trim_recording(bare, tmp_path / 'cut.mcap', 20.0, 'P42')
    meta = mcap_io.read_metadata(cut)['road2track.session']
    assert meta['participant_id'] == 'P42' and meta['condition'] == 'on-road'
    assert float(meta['planned_duration_s']) == 20.0
    from road2track_report.runs import collect

    study = collect([str(cut)])
    assert [(r.participant_id, r.condition) for r in study.runs] == [('P42', 'on-road')]
