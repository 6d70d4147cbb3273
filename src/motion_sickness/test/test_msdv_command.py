"""``road2track msdv`` on CSV and MCAP files (the command lives in road2track.commands.msdv)."""

import json
import math

import numpy as np
import pytest

from motion_sickness import weighting as W
from motion_sickness.msdv import compute_msdv
from road2track import cli


def write_csv(path, t, cols):
    names = list(cols)
    with open(path, 'w') as f:
        f.write(','.join(['t'] + names) + '\n')
        for i in range(len(t)):
            f.write(','.join([repr(float(t[i]))] + [repr(float(cols[n][i])) for n in names]))
            f.write('\n')


def run_cli(capsys, *argv):
    code = cli.main(['msdv', *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_csv_json_matches_library(tmp_path, capsys):
    fs = 50.0
    t = np.arange(int(300 * fs)) / fs
    ax = 0.8 * np.sin(2 * np.pi * 0.2 * t)
    ay = 1.2 * np.sin(2 * np.pi * 0.1 * t + 0.3)
    yaw = 0.05 * np.sin(2 * np.pi * 0.15 * t)
    p = tmp_path / 'drive.csv'
    write_csv(p, t, {'ax': ax, 'ay': ay, 'yaw_rate': yaw})
    code, out, _ = run_cli(capsys, str(p), '--json')
    assert code == 0
    d = json.loads(out)
    ref = compute_msdv(t, {'x': ax, 'y': ay, 'yaw': yaw}).to_dict()
    assert set(d) == {'duration_s', 'axes', 'msdv_total'} and set(d['axes']) == {'x', 'y', 'yaw'}
    for a in ('x', 'y', 'yaw'):
        assert d['axes'][a]['msdv'] == pytest.approx(ref['axes'][a]['msdv'], rel=1e-12)
    assert d['msdv_total'] == pytest.approx(ref['msdv_total'], rel=1e-12)
    assert d['duration_s'] == pytest.approx(300.0)
    code, out, _ = run_cli(capsys, str(p))
    assert code == 0 and 'total' in out and 'm/s^1.5' in out and 'rad/s^1.5' in out


def test_csv_options_and_errors(tmp_path, capsys):
    fs = 20.0
    t = np.arange(2000) / fs
    p = tmp_path / 'a.csv'
    write_csv(p, t, {'ax': np.sin(t), 'az': np.cos(t)})
    code, out, _ = run_cli(capsys, str(p), '--json', '--axes', 'z', '--weighting', 'z=wk',
                           '-k', 'z=1.4')
    d = json.loads(out)
    assert code == 0 and list(d['axes']) == ['z']
    assert d['msdv_total'] == pytest.approx(1.4 * d['axes']['z']['msdv'])
    code, out, _ = run_cli(capsys, str(p))
    assert 'vomiting incidence' in out
    code, _, err = run_cli(capsys, str(p), '--axes', 'yaw')
    assert code == 2 and "'yaw' is not in" in err
    code, _, err = run_cli(capsys, str(p), '--weighting', 'x=w9')
    assert code == 2 and 'weighting' in err
    g = tmp_path / 'g.csv'
    g.write_text('t,ax_g\n0,1\n0.1,1\n')
    code, _, err = run_cli(capsys, str(g))
    assert code == 2 and "unknown column 'ax_g'" in err
    code, _, err = run_cli(capsys, str(tmp_path / 'missing.csv'))
    assert code == 2 and 'no such file' in err


def test_non_uniform_csv_is_resampled_and_gap_refused(tmp_path, capsys):
    rng = np.random.default_rng(5)
    fs = 50.0
    t = np.arange(int(200 * fs)) / fs
    tj = t + rng.uniform(-0.006, 0.006, len(t))  # 30 % jitter: not uniform
    tj[0] = 0.0
    x = np.sin(2 * np.pi * 0.2 * tj)
    p = tmp_path / 'j.csv'
    write_csv(p, tj, {'ax': x})
    code, out, _ = run_cli(capsys, str(p), '--json')
    assert code == 0
    expected = abs(W.analog_response('wf', 0.2)) / math.sqrt(2) * math.sqrt(200.0)
    assert json.loads(out)['axes']['x']['msdv'] == pytest.approx(expected, rel=0.02)
    tg = np.concatenate([t[:100], t[100:] + 2.0])
    write_csv(p, tg, {'ax': x})
    code, _, err = run_cli(capsys, str(p))
    assert code == 2 and 'gap' in err


def test_mcap_vehicle_state(tmp_path, capsys):
    from road2track_core.io import Writer

    fs = 50.0
    n = int(120 * fs)
    t0 = 1_700_000_000.0
    ax = 0.5 * np.sin(2 * np.pi * 0.2 * np.arange(n) / fs)
    path = tmp_path / 'run.mcap'
    meta = {'road2track.session': {'participant_id': 'P33', 'condition': 'test-track',
                                   'session_number': '2', 'run_id': 'r33'}}
    with Writer(path, metadata=meta) as w:
        for i in range(n):
            ts = t0 + i / fs
            sec = int(ts)
            msg = {'header': {'stamp': {'sec': sec, 'nanosec': int(round((ts - sec) * 1e9))},
                              'frame_id': 'base_link'},
                   'ax_mps2': float(ax[i]), 'ay_mps2': 0.1, 'az_mps2': float('nan'),
                   'roll_rate_radps': float('nan'), 'pitch_rate_radps': float('nan'),
                   'yaw_rate_radps': 0.01, 'speed_mps': 5.0, 'steering_angle_rad': 0.0,
                   'has_pose': False, 'x_m': 0.0, 'y_m': 0.0, 'heading_rad': 0.0,
                   'sequence': i}
            w.write('/vehicle/state', 'road2track_interfaces/msg/VehicleState', msg,
                    int(ts * 1e9))
    code, out, _ = run_cli(capsys, str(path), '--json')
    assert code == 0
    d = json.loads(out)
    assert set(d['axes']) == {'x', 'y', 'yaw'}
    t = np.arange(n) / fs
    ref = compute_msdv(t, {'x': ax})
    assert d['axes']['x']['msdv'] == pytest.approx(ref.axes['x'].msdv, rel=1e-6)
    assert d['axes']['y']['msdv'] < 1e-6  # a constant: no exposure
    code, out, _ = run_cli(capsys, str(path))
    assert 'not reported in the record: z, roll, pitch' in out
    assert 'session: participant_id P33, condition test-track' in out
    # the offline number equals the live monitor's on the same messages
    from motion_sickness.msdv import StreamingMsdv

    s = StreamingMsdv(50.0, ('x', 'y', 'yaw'))
    for i in range(n):
        s.push(t0 + i / fs, [ax[i], 0.1, 0.01])
    assert d['axes']['x']['msdv'] == pytest.approx(s.result().axes['x'].msdv, rel=1e-6)
    code, _, err = run_cli(capsys, str(path), '--topic', 'other/state')
    assert code == 2 and "no topic 'other/state'" in err


def test_series_and_lowpass(tmp_path, capsys):
    from motion_sickness.filters import paper_lowpass
    from motion_sickness.msdv import msdv_over_time

    fs = 10.0
    t = np.arange(1200) / fs
    ax = np.sin(2 * np.pi * 0.05 * t) + 0.3 * np.sin(2 * np.pi * 1.5 * t)
    p = tmp_path / 'r.csv'
    write_csv(p, t, {'ax': ax})
    out_csv = tmp_path / 'series.csv'
    code, out, _ = run_cli(capsys, str(p), '--json', '--lowpass', '--series', str(out_csv))
    assert code == 0
    d = json.loads(out)
    ref = compute_msdv(t, {'x': paper_lowpass(ax, fs)})
    assert d['axes']['x']['msdv'] == pytest.approx(ref.axes['x'].msdv, rel=1e-12)
    rows = np.loadtxt(out_csv, delimiter=',', skiprows=1)
    assert out_csv.read_text().splitlines()[0] == 't_s,msdv_x,msdv_total'
    assert rows.shape == (120, 3) and rows[-1, 0] == pytest.approx(120.0)
    series = msdv_over_time(t, {'x': paper_lowpass(ax, fs)})
    assert rows[59, 1] == pytest.approx(series.axes['x'][599], rel=1e-5)
    assert rows[-1, 2] == pytest.approx(d['msdv_total'], rel=1e-5)
    code, out, _ = run_cli(capsys, str(p), '--json')
    raw = json.loads(out)['axes']['x']['msdv']
    slow = compute_msdv(t, {'x': np.sin(2 * np.pi * 0.05 * t)}).axes['x'].msdv
    assert d['axes']['x']['msdv'] == pytest.approx(slow, rel=2e-3)  # 1.5 Hz removed
    assert d['lowpass']['design'] == 'equiripple'
    assert d['lowpass']['kept_pct']['x'] == pytest.approx(100 * d['axes']['x']['msdv'] / raw)
    assert d['lowpass']['unfiltered_msdv']['x'] == pytest.approx(raw)
    code, out, _ = run_cli(capsys, str(p), '--lowpass', 'butterworth')
    assert code == 0 and 'kept %' in out and '(butterworth)' in out


def test_nan_samples_are_bridged_like_the_monitor(tmp_path, capsys):
    from motion_sickness.msdv import StreamingMsdv

    fs = 50.0
    t = np.arange(6000) / fs
    ax = np.sin(2 * np.pi * 0.2 * t)
    ay = 0.5 * np.cos(2 * np.pi * 0.1 * t)
    ax_bad = ax.copy()
    ax_bad[[500, 501, 3000]] = np.nan
    p = tmp_path / 'nan.csv'
    write_csv(p, t, {'ax': ax_bad, 'ay': ay})
    code, out, _ = run_cli(capsys, str(p), '--json')
    assert code == 0
    d = json.loads(out)
    s = StreamingMsdv(fs, ('x', 'y'))
    for i in range(len(t)):
        s.push(t[i], [ax_bad[i], ay[i]])
    live = s.result()
    assert s.stats().rejected_nonfinite == 3 and s.stats().filled == 3
    for a in ('x', 'y'):
        assert d['axes'][a]['msdv'] == pytest.approx(live.axes[a].msdv, rel=1e-9)
    code, out, _ = run_cli(capsys, str(p))
    assert '3 samples with NaN/inf dropped' in out
    code, out, _ = run_cli(capsys, str(p), '--json', '--axes', 'y')  # x not used: nothing dropped
    assert json.loads(out)['axes']['y']['msdv'] == pytest.approx(
        compute_msdv(t, {'y': ay}).axes['y'].msdv, rel=1e-12)


def test_all_nan_record_is_a_clear_error(tmp_path, capsys):
    t = np.arange(100) / 50.0
    ax = np.full(100, np.nan)
    ax[10] = 0.3
    p = tmp_path / 'mostly_nan.csv'
    write_csv(p, t, {'ax': ax})
    code, _, err = run_cli(capsys, str(p))
    assert code == 2
    assert '99 of 100 samples have NaN/inf in x' in err and 'fewer than 2 usable' in err
