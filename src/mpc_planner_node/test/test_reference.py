import numpy as np
import pytest

from mpc_planner_node.config import StandstillSettings
from mpc_planner_node.reference import (
    Reference,
    ReferenceDataError,
    average,
    find_stops,
    preprocess,
    read_csv,
    read_mcap,
    read_reference,
)
from mpc_planner_node.urban import urban_drive, write_csv


def test_csv_with_aliases_and_extra_columns(tmp_path):
    f = tmp_path / 'r.csv'
    f.write_text('# a comment\nt_s,other,ay_mps2,ax_mps2,speed_mps\n0,9,0.1,0.2,3\n'
                 '0.02,9,0.2,0.3,3.1\n0.04,9,0.3,0.4,3.2\n')
    r = read_csv(f)
    np.testing.assert_allclose(r.ax_mps2, [0.2, 0.3, 0.4])
    np.testing.assert_allclose(r.v_mps, [3, 3.1, 3.2])
    assert r.yaw_rate_radps is None and r.sources == ('r.csv',)


@pytest.mark.parametrize('text, match', [
    ('t,ax\n0,1\n1,2\n', "no column 'ay'"),
    ('t,ax,ay\n0,1,2\n0.1,x,2\n', 'data row 3'),
    ('t,ax,ay\n0,1,2\n0,1,2\n', 'strictly increasing'),
    ('t,ax,ay\n0,1,2\n0.1,nan,2\n', 'not finite at t = 0.100'),
])
def test_bad_csv(tmp_path, text, match):
    f = tmp_path / 'bad.csv'
    f.write_text(text)
    with pytest.raises(ReferenceDataError, match=match):
        read_csv(f)


def test_preprocess_resamples_50_to_10_hz_and_low_passes():
    t = np.arange(0, 120, 0.02)
    slow = 0.8 * np.sin(2 * np.pi * 0.02 * t)          # well inside the pass band
    fast = 0.5 * np.sin(2 * np.pi * 3.0 * t)           # above the stop band edge
    r = preprocess(Reference(t, slow + fast, slow, v_mps=np.full(t.size, 5.0)), 0.1,
                   drift_highpass_hz=0.0)
    assert np.allclose(np.diff(r.t_s), 0.1) and r.t_s[0] == 0
    ref = 0.8 * np.sin(2 * np.pi * 0.02 * r.t_s)
    mid = slice(100, -100)
    assert np.max(np.abs(r.ax_mps2[mid] - ref[mid])) < 0.02   # 3 Hz removed, 0.02 Hz kept
    assert np.max(np.abs(r.ay_mps2[mid] - ref[mid])) < 0.02
    # the unfiltered signal is kept beside, resampled
    raw = 0.8 * np.sin(2 * np.pi * 0.02 * r.t_s) + 0.5 * np.sin(2 * np.pi * 3.0 * r.t_s)
    assert np.std(r.ax_raw_mps2[mid] - ref[mid]) > 0.1  # 3 Hz still there (aliased by design)
    assert np.max(np.abs(r.ay_raw_mps2[mid] - ref[mid])) < 0.02
    assert raw.shape == r.ax_raw_mps2.shape


def test_preprocess_removes_slow_offsets_by_default_and_keeps_the_ms_band():
    from motion_sickness.msdv import compute_msdv

    t = np.arange(0, 300, 0.05)
    motion = 0.6 * np.sin(2 * np.pi * 0.15 * t) + 0.3 * np.sin(2 * np.pi * 0.4 * t)
    tilt = -0.3 - 1.2 * ((t > 100) & (t < 160))  # a phone's tilt, then a hill
    r = preprocess(Reference(t, motion + tilt, motion, v_mps=np.full(t.size, 5.0)), 0.1)
    mid = slice(200, -200)
    assert abs(np.mean(r.ax_mps2[mid])) < 0.05  # the offsets are gone
    assert abs(np.mean(r.ax_raw_mps2[mid]) - np.mean(tilt)) < 0.05  # the raw keeps them
    m_raw = compute_msdv(r.t_s, {'x': r.ax_raw_mps2}).axes['x'].msdv
    m_ref = compute_msdv(r.t_s, {'x': r.ax_mps2}).axes['x'].msdv
    assert 0.95 < m_ref / m_raw <= 1.01  # Wf hardly sees them: the dose is kept
    kept = preprocess(Reference(t, motion + tilt, motion, v_mps=np.full(t.size, 5.0)), 0.1,
                      drift_highpass_hz=0.0)
    assert abs(np.mean(kept.ax_mps2[mid]) - np.mean(tilt)) < 0.05


def test_preprocess_rejects_short_or_slow_drives():
    t = np.arange(0, 1, 0.1)
    with pytest.raises(ReferenceDataError, match='too short'):
        preprocess(Reference(t, t, t), 0.1)
    t = np.arange(0, 100, 0.5)
    with pytest.raises(ReferenceDataError, match='slower'):
        preprocess(Reference(t, t * 0, t * 0), 0.1)


def test_average_aligns_shifted_drives_by_cross_correlation():
    d = urban_drive(200, seed=4)
    base = preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps), 0.1)
    shift = 37  # samples = 3.7 s later
    # "later" starts 3.7 s into the drive of "base"
    later = Reference(base.t_s[:-shift], base.ax_mps2[shift:], base.ay_mps2[shift:],
                      base.v_mps[shift:])
    avg, lags = average([base, later])
    assert lags[0] == 0 and lags[1] == pytest.approx(3.7)
    np.testing.assert_allclose(avg.ay_mps2, base.ay_mps2[shift:shift + len(avg.t_s)],
                               atol=1e-12)
    avg_t, lags_t = average([base, later], align='time')
    assert lags_t == [0.0, 0.0]
    assert not np.allclose(avg_t.ay_mps2, base.ay_mps2[:len(avg_t.t_s)])


def test_find_stops_matches_the_generated_standstills():
    d = urban_drive(300, seed=1)
    r = preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps), 0.1)
    stops = find_stops(r, StandstillSettings(), 4.1, 2.5)
    truth = [s for s in d.stops if s[0] > 0 and s[1] < 299]
    assert len(stops) == len(truth) >= 1
    for ev, (a, b) in zip(stops, truth, strict=True):
        assert abs(ev.t_start_s - a) < 1.5 and abs(ev.t_end_s - b) < 1.5
        assert 0.5 <= ev.decel_mps2 <= 4.1 and 0.5 <= ev.accel_mps2 <= 2.5
    assert find_stops(r, StandstillSettings(enabled=False), 4.1, 2.5) == []
    no_v = Reference(r.t_s, r.ax_mps2, r.ay_mps2)
    assert find_stops(no_v, StandstillSettings(), 4.1, 2.5) == []
    assert 'cannot be detected' in preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2)).notes[0]


def test_urban_drive_is_seeded_and_urban():
    a, b, c = urban_drive(120, seed=7), urban_drive(120, seed=7), urban_drive(120, seed=8)
    np.testing.assert_array_equal(a.ay_mps2, b.ay_mps2)
    assert not np.array_equal(a.ay_mps2, c.ay_mps2)
    assert a.v_mps.max() <= 13.9 + 0.5 and a.v_mps.min() >= 0
    assert np.abs(a.ax_mps2).max() < 4 and np.abs(a.ay_mps2).max() < 4


def test_mcap_and_csv_readers(tmp_path):
    from road2track_core.io import Writer
    d = urban_drive(30, seed=2)
    csv = write_csv(d, tmp_path / 'u.csv')
    r = read_reference(csv)
    np.testing.assert_allclose(r.ay_mps2, d.ay_mps2, atol=1e-6)
    path = tmp_path / 'drive.mcap'
    with Writer(path) as w:
        for i in range(0, len(d.t_s), 1):
            ns = int(round((1000 + d.t_s[i]) * 1e9))
            w.write('vehicle/state', 'road2track_interfaces/msg/VehicleState', {
                'header': {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9},
                           'frame_id': ''},
                'ax_mps2': d.ax_mps2[i], 'ay_mps2': d.ay_mps2[i], 'az_mps2': float('nan'),
                'roll_rate_radps': float('nan'), 'pitch_rate_radps': float('nan'),
                'yaw_rate_radps': d.yaw_rate_radps[i], 'speed_mps': d.v_mps[i],
                'steering_angle_rad': float('nan'), 'has_pose': False, 'x_m': 0.0, 'y_m': 0.0,
                'heading_rad': 0.0, 'sequence': i}, log_time_ns=ns)
    m = read_mcap(path)
    np.testing.assert_allclose(m.t_s, d.t_s, atol=1e-6)
    np.testing.assert_allclose(m.v_mps, d.v_mps)
    assert m.yaw_rate_radps is not None and not m.notes
    empty = tmp_path / 'empty.mcap'
    with Writer(empty):
        pass
    with pytest.raises(ReferenceDataError, match='VehicleState'):
        read_mcap(empty)


def _states(path, n, yaw, speed):
    from road2track_core.io import Writer
    with Writer(path) as w:
        for i in range(n):
            ns = int(round((1000 + 0.05 * i) * 1e9))
            w.write('vehicle/state', 'road2track_interfaces/msg/VehicleState', {
                'header': {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9},
                           'frame_id': ''},
                'ax_mps2': 0.1, 'ay_mps2': 0.2, 'az_mps2': float('nan'),
                'roll_rate_radps': float('nan'), 'pitch_rate_radps': float('nan'),
                'yaw_rate_radps': yaw(i), 'speed_mps': speed(i),
                'steering_angle_rad': float('nan'), 'has_pose': False, 'x_m': 0.0, 'y_m': 0.0,
                'heading_rad': 0.0, 'sequence': i}, log_time_ns=ns)
    return path


def test_mcap_of_a_car_without_yaw_rate_or_speed_reads_them_as_absent(tmp_path):
    nan = float('nan')
    m = read_mcap(_states(tmp_path / 'a.mcap', 40, lambda i: nan, lambda i: 3.0))
    assert m.yaw_rate_radps is None and m.v_mps is not None
    assert m.notes == ('a.mcap: yaw_rate_radps is NaN in every state: not used',)
    m = read_mcap(_states(tmp_path / 'b.mcap', 40, lambda i: 0.01, lambda i: nan))
    assert m.v_mps is None and m.yaw_rate_radps is not None
    # NaN in some states only is bad data, named by its time
    with pytest.raises(ReferenceDataError, match=r'yaw_rate_radps is not finite at t = 0.500'):
        read_mcap(_states(tmp_path / 'c.mcap', 40, lambda i: nan if i == 10 else 0.0,
                          lambda i: 3.0))
