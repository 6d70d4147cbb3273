"""End to end: a generated study with known effects, the report, and what it finds."""

from collections import Counter
import json
import math
import os
import re
import subprocess

import numpy as np
import pandas as pd
import pytest

from road2track_report.analysis import Settings
from road2track_report.report import build_report, chromium_args, find_chromium, write_pdf
from road2track_report.study import StudySpec, generate_study

SPEC = StudySpec(participants=8, duration_s=300.0, vehicle_rate_hz=25.0, problems=True,
                 seed=11)


@pytest.fixture(scope='module')
def study(tmp_path_factory):
    return generate_study(tmp_path_factory.mktemp('study'), SPEC)


@pytest.fixture(scope='module')
def report(study, tmp_path_factory):
    out = tmp_path_factory.mktemp('report') / 'report.html'
    return build_report([study.folder / 'runs', study.folder / 'problems'], out,
                        plan=study.plan_path)


def _complete(study):
    return [pid for pid in study.participants
            if (pid, 'on-road') not in study.aborted and (pid, 'test-track') not in study.aborted]


def _row(df, axis):
    return df[df.axis == axis].iloc[0]


def test_msdv_table_finds_the_built_in_reduction(study, report):
    a = report.analysis
    gains = [study.road_gain[p] for p in _complete(study)]
    expected = 100 * (SPEC.track_ratio / np.mean(gains) - 1)  # about -12 %
    mean = a.table_mean
    assert _row(mean, 'total')['test-track_pct'] == pytest.approx(expected, abs=1.5)
    for axis in ('x', 'y'):
        assert _row(mean, axis)['test-track_pct'] == pytest.approx(expected, abs=2.5)
    gen_expected = 100 * (SPEC.generated_ratio / np.mean(gains) - 1)
    assert _row(mean, 'total')['generated_pct'] == pytest.approx(gen_expected, abs=2.5)
    # Yaw rate is larger on the track (the planner turns to stay inside the track).
    yaw_expected = 100 * (SPEC.track_yaw_gain / np.mean(gains) - 1)
    assert _row(mean, 'yaw')['test-track_pct'] == pytest.approx(yaw_expected, abs=5.0)
    # The plan has no vertical, roll or pitch motion: "x" in the paper's table.
    for axis in ('z', 'roll', 'pitch'):
        assert math.isnan(_row(mean, axis)['generated'])
        assert np.isfinite(_row(mean, axis)['on-road'])
    assert _row(mean, 'total')['on-road_n'] == len(_complete(study))


def test_one_run_table_is_the_example_participant(study, report):
    a = report.analysis
    pid = a.example
    assert pid == _complete(study)[0]
    expected = 100 * (SPEC.track_ratio / study.road_gain[pid] - 1)
    assert _row(a.table_one, 'total')['test-track_pct'] == pytest.approx(expected, abs=2.0)
    total = _row(a.table_one, 'total')
    per_run = a.msdv_runs[(a.msdv_runs.participant == pid) & (a.msdv_runs.axis == 'total')]
    assert total['on-road'] == pytest.approx(
        float(per_run[per_run.condition == 'on-road'].msdv.iloc[0]))


def test_msdv_and_misc_tests(study, report):
    tests = report.analysis.tests.set_index('variable')
    mw = tests.loc['MSDV_total (x, y), complete runs']
    assert mw['test'] == 'Mann-Whitney U'
    assert mw['p'] < 0.01
    assert mw['r_rank_biserial'] == -1.0  # every track run below every road run
    assert mw['n_test_track'] == len(_complete(study))
    misc = tests.loc['MISC_max, paired']
    assert misc['p'] > 0.05  # the track reproduces MISC: no difference built in


def test_misc_max_per_run_equals_the_ratings_given(study, report):
    runs = report.analysis.misc_runs.set_index(['participant', 'condition'])
    for key, value in study.misc_max.items():
        assert runs.loc[key, 'misc_max'] == value, key
    for key in study.aborted:
        assert runs.loc[key, 'outcome'] == 'terminated'
        assert runs.loc[key, 'end_reason'] == 'misc_stop_level'


def test_misc_max_fit_and_duplicates(study, report):
    a = report.analysis
    fit = a.misc_fit
    assert fit['a'] == pytest.approx(SPEC.misc_slope, abs=0.15)
    assert fit['r2_adj'] > 0.8 and fit['p'] < 0.001
    assert fit['n'] == len(study.participants)
    truth = Counter((study.misc_max[(p, 'on-road')], study.misc_max[(p, 'test-track')])
                    for p in study.participants)
    found = {(r.on_road_misc_max, r.test_track_misc_max): r['count']
             for _, r in a.duplicates.iterrows()}
    assert found == {(float(x), float(y)): n for (x, y), n in truth.items()}


def test_misc_over_time_and_anova(study, report):
    a = report.analysis
    road = a.misc_mean[a.misc_mean.condition == 'on-road'].sort_values('minute')
    assert road['mean'].iloc[0] == 0.0
    assert road['mean'].iloc[-1] > 1.5  # sickness accumulates
    assert list(road.minute) == list(range(int(SPEC.duration_s // 60) + 1))
    by = a.anova.set_index('effect')
    assert by.loc['minute', 'p'] < 0.001
    assert by.loc['condition', 'p'] > 0.05
    assert 0 < by.loc['minute', 'eta2_partial'] < 1
    assert by.loc['minute', 'n_subjects'] == len(study.participants)


def test_ndrt_counts_per_run(study, report):
    runs = report.analysis.ndrt_runs.set_index(['participant', 'condition'])
    for key, count in study.ndrt_final.items():
        assert runs.loc[key, 'ndrt_count'] == count, key
    summary = report.analysis.ndrt_summary.set_index('condition')
    road = [c for (_, cond), c in study.ndrt_final.items() if cond == 'on-road']
    assert summary.loc['on-road', 'n'] >= len(road)


def test_missing_and_partial_runs_are_listed(study, report):
    problems = report.analysis.study.problems
    listed = {(p.kind, os.path.basename(p.path.split('; ')[0])) for p in problems}
    for kind, path in study.problem_paths.items():
        assert (kind, path.name) in listed, kind
    for pid, cond in study.aborted:
        assert any(p.kind == 'aborted' and p.participant_id == pid and p.condition == cond
                   for p in problems)
    unpaired = {p.participant_id for p in problems if p.kind == 'unpaired'}
    assert unpaired == {'P91', 'P92', 'P93'}
    # Listed in the HTML too, with the consequence.
    page = report.html_path.read_text()
    assert 'Missing and partial runs' in page
    for path in study.problem_paths.values():
        assert path.name in page


def test_event_window_is_synchronised_on_the_standstills(study, report):
    a = report.analysis
    al = a.alignments
    pid = a.example
    road = np.array(study.stop_departures[(pid, 'on-road')])
    track = np.array(study.stop_departures[(pid, 'test-track')])
    gen = np.array(study.generated_departures)
    tr = al[al.case == 'test-track']
    assert (tr.method == 'standstill').all() and len(tr) >= 2
    for _, row in tr.iterrows():
        k = int(np.argmin(np.abs(road - row.reference_departure_s)))
        assert row.shift_s == pytest.approx(track[k] - road[k], abs=0.5)
    g = al[al.case == 'generated'].iloc[0]
    assert g.shift_s == pytest.approx(gen[0] - road[0], abs=0.5)
    # After synchronisation the lateral accelerations lie on top of each other.
    e = a.event
    ok = e[['on-road_ay_mps2', 'test-track_ay_mps2']].dropna()
    r = np.corrcoef(ok['on-road_ay_mps2'], ok['test-track_ay_mps2'])[0, 1]
    assert r > 0.98


def test_spectra_and_msdv_over_time(study, report):
    a = report.analysis
    s = a.spectra
    assert set(s.case) == {'generated', 'test-track', 'on-road'}
    assert set(s[s.case == 'generated'].axis) == {'x', 'y', 'yaw'}
    road_y = s[(s.case == 'on-road') & (s.axis == 'y')]
    peak = road_y.f_hz.iloc[int(np.argmax(road_y.amplitude_weighted))]
    assert 0.03 < peak < 1.0  # MS-relevant band
    mt = a.msdv_time
    assert mt['generated_mean'].iloc[-1] == pytest.approx(
        float(_row(a.table_mean, 'total')['generated']), rel=1e-3)
    assert np.all(np.diff(mt['on-road_mean'].dropna().to_numpy()[:60]) >= -1e-9)


def test_every_table_and_figure_is_written_and_the_csv_matches(study, report):
    files = {p.name for p in report.folder.iterdir()}
    for name in ('runs', 'problems', 'msdv_table_one_run', 'msdv_table_mean', 'event_window',
                 'spectra', 'msdv_over_time', 'misc_mean', 'misc_max_pairs',
                 'misc_max_duplicates', 'tests', 'anova', 'ndrt_summary', 'fidelity_runs',
                 'fidelity_bands', 'fidelity_running', 'fidelity_summary'):
        assert f'{name}.csv' in files, name
    assert len(report.figure_files) == 10
    mean = pd.read_csv(report.csv_files['msdv_table_mean'])
    assert float(_row(mean, 'total')['test-track_pct']) == pytest.approx(
        report.summary['msdv_mean']['total']['test-track_pct'], rel=1e-5)
    summary = json.loads((report.folder / 'summary.json').read_text())
    assert summary['example_participant'] == report.analysis.example
    page = report.html_path.read_text()
    assert len(re.findall(r'<img [^>]*src="data:image/png;base64,', page)) == 10
    assert 'http://' not in page and 'https://' not in page  # self-contained
    for anchor in ('problems', 'msdv', 'time', 'spectra', 'msdv-time', 'fidelity', 'misc',
                   'misc-max', 'stats', 'ndrt'):
        assert f'id="{anchor}"' in page


def test_pdf_without_chromium_uses_matplotlib(report):
    path, method = write_pdf(report, 'test', chromium=None)
    assert method.startswith('matplotlib')
    data = path.read_bytes()
    assert data[:5] == b'%PDF-' and len(data) > 20_000


def test_settings_are_validated():
    with pytest.raises(ValueError, match='total_axes'):
        Settings(total_axes=('x', 'q'))
    with pytest.raises(ValueError, match='fs_hz'):
        Settings(fs_hz=5.0)


@pytest.mark.skipif(find_chromium() is None,
                    reason='needs Chromium (apt-get install chromium; .ci/run installs it)')
def test_html_renders_in_headless_chromium(report, tmp_path):
    import matplotlib.image as mpimg

    shot = tmp_path / 'report.png'
    cmd = chromium_args(find_chromium(), str(tmp_path / 'profile')) + [
        '--window-size=1100,12000', '--virtual-time-budget=5000', f'--screenshot={shot}',
        report.html_path.resolve().as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120, check=True)
    img = mpimg.imread(shot)[:, :, :3]
    assert img.shape[:2] == (12000, 1100)
    assert img.std() > 0.05  # not blank
    # The figures drew: the condition colours of the plots appear in the page in quantity.
    for hex_colour in ('#1f4e9c', '#9acd32', '#d9541e'):
        rgb = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
        near = np.all(np.abs(img - rgb) < 0.06, axis=2)
        assert near.sum() > 2000, hex_colour
    # Keep the screenshot for a look (pytest keeps tmp_path of the last runs).
    pdf, method = write_pdf(report, 'test')
    assert method.startswith('chromium')
    assert pdf.read_bytes()[:5] == b'%PDF-'


def test_command_line(study, tmp_path, capsys):
    from road2track.cli import main

    files = [str(study.run_paths[(p, c)]) for p in ('P02', 'P03', 'P04')
             for c in ('on-road', 'test-track')]
    out = tmp_path / 'cli' / 'r.html'
    rc = main(['report', *files, '--plan', str(study.plan_path), '-o', str(out),
               '--participant', 'P03', '--no-lowpass', '--total-axes', 'x,y,yaw',
               '--event-start', '60', '--event-duration', '60', '--spectra-fs', '25'])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert f'report   {out}' in text and 'MSDV     test-track' in text
    summary = json.loads((tmp_path / 'cli' / 'r_files' / 'summary.json').read_text())
    assert summary['example_participant'] == 'P03'
    assert summary['settings']['lowpass'] is False
    assert summary['settings']['total_axes'] == ['x', 'y', 'yaw']
    assert summary['runs'] == {'on-road': 3, 'test-track': 3}
    spectra = pd.read_csv(tmp_path / 'cli' / 'r_files' / 'spectra.csv')
    top = spectra.groupby('case').f_hz.max()
    assert top['on-road'] == pytest.approx(12.5, abs=0.01)  # the 25 Hz bus' whole band
    assert top['generated'] == pytest.approx(5.0, abs=0.01)  # the plan at 10 Hz
    # The event window starts at the on-road departure nearest to 60 s.
    road = np.array(study.stop_departures[('P03', 'on-road')])
    anchor = summary['alignment'][0]['reference_departure_s']
    assert anchor == pytest.approx(road[np.argmin(np.abs(road - 60.0))], abs=0.5)


def test_command_line_errors(tmp_path, capsys):
    from road2track.cli import main

    assert main(['report', str(tmp_path / 'missing.mcap')]) == 2
    assert 'no such file or folder' in capsys.readouterr().err
    assert main(['report']) == 2
    assert 'give MCAP files' in capsys.readouterr().err
    assert main(['report', str(tmp_path), '-o', str(tmp_path / 'r.txt')]) == 2
    assert 'expected an .html file name' in capsys.readouterr().err
    assert main(['report', str(tmp_path), '-o', str(tmp_path / 'r.html')]) == 2
    assert 'no .mcap files' in capsys.readouterr().err
    assert main(['report', str(tmp_path), '--total-axes', 'x,w']) == 2
    assert 'total_axes' in capsys.readouterr().err


def test_runs_table_speeds_show_the_slower_track(study, report):
    runs = pd.read_csv(report.csv_files['runs']).set_index(['participant', 'condition'])
    for pid in _complete(study):
        ratio = runs.loc[(pid, 'test-track'), 'mean_speed_mps'] / \
            runs.loc[(pid, 'on-road'), 'mean_speed_mps']
        assert ratio == pytest.approx(SPEC.track_speed_ratio, rel=0.1), pid
    assert not runs.loc[('P92', 'test-track'), 'complete']
    speed = report.analysis.speed_summary.set_index('condition')
    assert speed.loc['generated', 'n'] == 1


def test_other_built_in_effects_are_found_too(tmp_path):
    """No MSDV difference and a MISC_max slope of 0.5: the report must say so, not -12 %."""
    spec = StudySpec(participants=8, duration_s=180.0, vehicle_rate_hz=10.0, track_ratio=1.0,
                     generated_ratio=1.0, misc_slope=0.5, road_misc_max=(0, 2, 4, 6, 2, 4, 5, 3),
                     seed=21)
    truth = generate_study(tmp_path / 'study', spec)
    res = build_report([tmp_path / 'study'], tmp_path / 'r.html')
    a = res.analysis
    gains = [truth.road_gain[p] for p in _complete(truth)]
    expected = 100 * (1.0 / np.mean(gains) - 1)  # about 0 %
    assert _row(a.table_mean, 'total')['test-track_pct'] == pytest.approx(expected, abs=1.5)
    mw = a.tests.set_index('variable').loc['MSDV_total (x, y), complete runs']
    assert mw['p'] > 0.2
    assert a.misc_fit['a'] == pytest.approx(0.5, abs=0.15)
    misc = a.tests.set_index('variable').loc['MISC_max, paired']
    assert misc['r_rank_biserial'] < -0.5  # the track is now clearly less sickening
