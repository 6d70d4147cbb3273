"""``road2track plan`` end to end on a short synthetic drive (CSV in; MCAP, CSV, JSON, PNG out)."""

import json

import numpy as np
import pytest

from road2track.cli import main
from road2track_core.io import load_plan, read_plan_metadata


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp('ref')
    path = d / 'urban.csv'
    assert main(['plan', '--make-urban-reference', str(path), '--urban-duration', '60',
                 '--urban-seed', '5']) == 0
    return path


def test_plan_command_writes_plan_report_and_figure(reference, tmp_path, capsys):
    out = tmp_path / 'plan.mcap'
    rc = main(['plan', str(reference), str(reference), '-o', str(out), '--csv',
               str(tmp_path / 'plan.csv'), '--report', str(tmp_path / 'report.json'),
               '--plan-id', 'cmd-test', '--quiet'])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert 'MSDV_y' in text and 'diff %' in text and 'wrote' in text
    plan = load_plan(out)
    assert plan.plan_id == 'cmd-test' and len(plan) == 601
    assert load_plan(tmp_path / 'plan.csv').sha256 == plan.sha256
    meta = read_plan_metadata(out)
    assert json.loads(meta['references']) == ['urban.csv', 'urban.csv']
    assert 'weights:' in meta['config']
    rep = json.loads((tmp_path / 'report.json').read_text())
    assert rep['sha256'] == plan.sha256
    assert rep['reference_lags_s'] == [0.0, 0.0]  # the same drive twice aligns at lag 0
    for key in ('x', 'y', 'total'):
        m = rep['msdv_mps1_5'][key]
        assert m['reference'] > 0 and m['generated'] > 0 and m['road'] > 0
        assert m['difference_pct'] == pytest.approx((m['generated'] / m['road'] - 1) * 100)
        assert 90 < m['reference_kept_pct'] <= 101  # the default low-pass keeps the MS band
        # the plan through the reference's low-pass: smoother, so never more exposure
        assert 0 < m['generated_lowpass'] <= m['generated'] * 1.001
    assert set(rep['tracking_rms']) == {'ax_mps2', 'ay_mps2'}
    assert rep['speed_mps']['max'] <= 11.1 + 1e-6
    assert rep['track']['min_edge_distance_m'] >= 1.0
    assert rep['solver']['step_ms_median'] > 0 and rep['solver']['failed_steps'] == 0
    png = tmp_path / 'plan.png'
    assert png.read_bytes()[:4] == b'\x89PNG'
    header = [ln for ln in (tmp_path / 'plan.csv').read_text().splitlines()
              if not ln.startswith('#')][0]
    assert header.startswith('t,X,Y,psi,v,ax,ay')


def test_duration_option_and_config(reference, tmp_path, capsys):
    cfg = tmp_path / 'planner.yaml'
    cfg.write_text('track:\n  margin_m: 3.0\n')
    out = tmp_path / 'p.mcap'
    rc = main(['plan', str(reference), '-o', str(out), '--config', str(cfg), '--duration',
               '20', '--no-figure', '--quiet'])
    assert rc == 0, capsys.readouterr().out
    p = load_plan(out)
    assert len(p) == 201
    assert p.x_m.min() >= 3.0 and p.y_m.max() <= 67.0
    assert not (tmp_path / 'p.png').exists()


@pytest.mark.parametrize('args, match', [
    (['plan', 'missing.csv', '-o', 'x.mcap'], 'no such reference file'),
    (['plan'], 'expected REFERENCE'),
])
def test_bad_input_is_a_clear_error(args, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert match in capsys.readouterr().err


def test_infeasible_config_is_a_clear_error(reference, tmp_path, capsys):
    cfg = tmp_path / 'tiny.yaml'
    cfg.write_text('track:\n  length_x_m: 12\n  width_y_m: 12\n')
    assert main(['plan', str(reference), '-o', str(tmp_path / 'x.mcap'), '--config',
                 str(cfg), '--quiet']) == 2
    assert 'too small' in capsys.readouterr().err
    assert not (tmp_path / 'x.mcap').exists()


def test_csv_reference_without_speed_plans_without_stops(tmp_path, capsys):
    t = np.arange(0, 30, 0.02)
    f = tmp_path / 'nov.csv'
    np.savetxt(f, np.c_[t, 0.3 * np.sin(t / 5), 0.8 * np.sin(t / 7)], delimiter=',',
               header='t,ax,ay', comments='')
    rep = tmp_path / 'r.json'
    assert main(['plan', str(f), '-o', str(tmp_path / 'p.mcap'), '--report', str(rep),
                 '--no-figure', '--quiet']) == 0
    r = json.loads(rep.read_text())
    assert r['stops']['found'] == 0 and any('speed' in n for n in r['notes'])
