"""The study report's fidelity beyond the total dose: test-track vs on-road per participant.

The generated study has known effects: every test-track run is the plan's motion with its
accelerations scaled by ``track_ratio`` and its yaw rate by ``track_yaw_gain``, every on-road run
the same drive scaled by the participant's gain (with traffic delays at the standstills).  So
the per-participant MSDV, band and running-MSDV ratios are known.
"""

import math

import numpy as np
import pytest

from motion_sickness.fidelity import compare
from road2track_report.report import build_report
from road2track_report.study import StudySpec, generate_study

SPEC = StudySpec(participants=4, duration_s=240.0, vehicle_rate_hz=25.0, problems=False,
                 seed=11)


@pytest.fixture(scope='module')
def built(tmp_path_factory):
    study = generate_study(tmp_path_factory.mktemp('study'), SPEC)
    out = tmp_path_factory.mktemp('report') / 'report.html'
    return study, out, build_report([study.folder / 'runs'], out, plan=study.plan_path)


def test_every_participant_has_the_known_ratios(built):
    study, _, rep = built
    runs = rep.analysis.fidelity_runs
    assert sorted(runs.participant.unique()) == sorted(study.participants)
    for pid in study.participants:
        g = study.road_gain[pid]
        r = runs[runs.participant == pid].set_index('axis')
        for axis, k in (('x', SPEC.track_ratio), ('y', SPEC.track_ratio),
                        ('yaw', SPEC.track_yaw_gain)):
            assert r.loc[axis, 'difference_pct'] == pytest.approx(100 * (k / g - 1), abs=2.0)
            # the same motion: the running MSDV keeps the ratio after the first minutes
            assert r.loc[axis, 'running_worst_pct'] == pytest.approx(100 * (k / g - 1), abs=4.0)
        assert r.loc['x', 'correlation'] > 0.8 and r.loc['y', 'correlation'] > 0.8
        assert abs(r.loc['y', 'lag_s']) <= 5.0


def test_bands_add_up_and_follow_the_ratio(built):
    study, _, rep = built
    bands = rep.analysis.fidelity_bands
    runs = rep.analysis.fidelity_runs.set_index(['participant', 'axis'])
    for (pid, axis), g in bands.groupby(['participant', 'axis']):
        for col, total in (('msdv_on_road', 'msdv_on_road'),
                           ('msdv_test_track', 'msdv_test_track')):
            assert math.sqrt(float((g[col] ** 2).sum())) == pytest.approx(
                runs.loc[(pid, axis), total], rel=1e-9)
        k = SPEC.track_yaw_gain if axis == 'yaw' else SPEC.track_ratio
        big = g[(g.share_on_road >= 0.1) & g.centre_hz.notna()]
        assert len(big) >= 2
        assert np.allclose(big.ratio, k / study.road_gain[pid], rtol=0.08)


def test_the_report_uses_the_one_implementation(built):
    _, _, rep = built
    a = rep.analysis
    pid = a.fidelity_runs.participant.iloc[0]
    road, track = a.prepared[(pid, 'on-road')], a.prepared[(pid, 'test-track')]
    fid = compare(road.t, {'y': road.raw['y']}, track.t, {'y': track.raw['y']})
    row = a.fidelity_runs[(a.fidelity_runs.participant == pid) & (a.fidelity_runs.axis == 'y')]
    assert row.correlation.iloc[0] == pytest.approx(fid.axes['y'].correlation)
    # the MSDV is the MSDV table's (unfiltered)
    m = a.msdv_runs[(a.msdv_runs.participant == pid) & (a.msdv_runs.axis == 'y')]
    assert row.msdv_on_road.iloc[0] == pytest.approx(
        m[m.condition == 'on-road'].msdv.iloc[0], rel=1e-9)


def test_the_html_csvs_and_figure(built):
    _, out, rep = built
    page = out.read_text()
    assert 'Fidelity beyond the total dose' in page and 'id="fidelity"' in page
    folder = rep.folder
    for name in ('fidelity_runs', 'fidelity_bands', 'fidelity_running', 'fidelity_summary'):
        assert (folder / f'{name}.csv').stat().st_size > 100, name
    assert (folder / 'fidelity.png').stat().st_size > 10_000
    import pandas as pd

    s = pd.read_csv(rep.csv_files['fidelity_summary']).set_index('axis')
    assert s.loc['yaw', 'difference_pct_median'] > 30
