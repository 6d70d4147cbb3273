import math

import numpy as np
import pytest

from road2track_core.io import Writer
from road2track_report import InputError
from road2track_report.analysis import Settings, analyse
from road2track_report.runs import collect
from road2track_report.study import StudySpec, generate_study

T0 = 1_795_000_000.0


def _stamp(t):
    sec = int(math.floor(t))
    return {'sec': sec, 'nanosec': int(round((t - sec) * 1e9)) % 1_000_000_000}


def _write(path, pid, cond, ratings=(), duration=150.0, rate=10.0, prompt_every=None,
           planned=None):
    session = {'participant_id': pid, 'condition': cond, 'session_number': 1,
               'planned_duration_s': planned or duration, 'run_id': f'{pid}-{cond}'}
    meta = {'road2track.session': {k: str(v) for k, v in session.items()}}
    with Writer(path, metadata=meta) as w:
        for k, t_p in enumerate(np.arange(0.0, duration + 1e-9, prompt_every or 1e9)):
            w.write('/misc/prompt', 'road2track_interfaces/msg/MiscPrompt',
                    {'header': {'stamp': _stamp(T0 + t_p), 'frame_id': ''}, 'minute_index': k,
                     'run_time_s': float(t_p), 'window_s': 10.0, 'session': session},
                    int((T0 + t_p) * 1e9))
        for t_r, value in ratings:
            w.write('/misc/rating', 'road2track_interfaces/msg/MiscRating',
                    {'header': {'stamp': _stamp(T0 + max(t_r, 0.0)), 'frame_id': ''},
                     'value': value, 'source': 0, 'run_time_s': t_r, 'minute_index': 0,
                     'session': session}, int((T0 + max(t_r, 0.0)) * 1e9))
        for t in np.arange(0.0, duration + 1e-9, 1.0 / rate):
            w.write('/vehicle/state', 'road2track_interfaces/msg/VehicleState', {
                'header': {'stamp': _stamp(T0 + t), 'frame_id': 'sim'},
                'ax_mps2': 0.8 * math.sin(t / 3.0), 'ay_mps2': math.sin(t / 5.0),
                'az_mps2': float('nan'), 'roll_rate_radps': float('nan'),
                'pitch_rate_radps': float('nan'), 'yaw_rate_radps': 0.1 * math.sin(t / 5.0),
                'speed_mps': 0.0 if t < 5 else 3.0, 'steering_angle_rad': 0.0,
                'has_pose': False, 'x_m': 0.0, 'y_m': 0.0, 'heading_rad': 0.0,
                'sequence': 0}, int((T0 + t) * 1e9))
    return path


@pytest.fixture(scope='module')
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp('small')
    spec = StudySpec(participants=2, duration_s=150.0, vehicle_rate_hz=10.0, seed=3,
                     road_misc_max=(1, 3))
    return generate_study(folder, spec)


def test_a_generated_run_is_listed_when_the_plan_is_the_generated_case(small, tmp_path):
    sim = _write(tmp_path / 'sim.mcap', 'SIM', 'generated')
    study = collect([small.folder / 'runs', sim], plan_path=small.plan_path)
    a = analyse(study)
    listed = [p for p in study.problems if p.kind == 'generated-run']
    assert len(listed) == 1 and listed[0].consequence.startswith('not used')
    assert a.generated is not None and a.generated.participant == 'plan'


def test_a_generated_run_is_the_generated_case_without_a_plan(small, tmp_path):
    sim = _write(tmp_path / 'sim.mcap', 'SIM', 'generated')
    road = [small.run_paths[(p, 'on-road')] for p in small.participants]
    study = collect([*road, sim])
    assert study.plan is None
    a = analyse(study)
    assert a.generated is not None and a.generated.condition == 'generated'
    assert any('simulated run' in n for n in a.notes)
    assert not [p for p in study.problems if p.kind == 'generated-run']
    gen_total = a.table_one[a.table_one.axis == 'total'].generated.iloc[0]
    assert np.isfinite(gen_total)


def test_bad_ratings_are_listed_and_left_out(tmp_path):
    path = _write(tmp_path / 'r.mcap', 'P1', 'on-road',
                  ratings=((-3.0, 2), (3.0, 1), (70.0, 11), (125.0, 3)))
    study = collect([path])
    a = analyse(study)
    bad = [p for p in study.problems if p.kind == 'misc']
    assert len(bad) == 1 and '2 rating(s)' in bad[0].detail
    assert a.misc_runs.misc_max.iloc[0] == 3


def test_example_participant_must_exist(small):
    study = collect([small.folder / 'runs'], plan_path=small.plan_path)
    with pytest.raises(InputError, match='--participant P77: no run'):
        analyse(study, Settings(example_participant='P77'))
    a = analyse(study, Settings(example_participant='P02'))
    assert a.example == 'P02' and not a.settings.lowpass  # ISO 2631-1 on the raw signal
    b = analyse(study, Settings(example_participant='P02', lowpass=True))
    c = analyse(study, Settings(example_participant='P02', lowpass=True,
                                lowpass_design='butterworth'))
    # A low-pass takes energy out: MSDV with it is lower, and the table says how much it kept.
    one = a.table_one.set_index('axis')
    two = b.table_one.set_index('axis')
    three = c.table_one.set_index('axis')
    for case in ('generated', 'test-track', 'on-road'):
        raw = one.loc['total', case]
        assert three.loc['total', case] < two.loc['total', case] < raw
        assert one.loc['total', f'{case}_kept_pct'] == pytest.approx(100.0)
        assert two.loc['total', f'{case}_kept_pct'] == pytest.approx(
            100 * two.loc['total', case] / raw)
        assert two.loc['total', f'{case}_kept_pct'] > 90  # the equiripple keeps the MS band
    rows = b.msdv_runs[b.msdv_runs.axis == 'y']
    assert (rows.msdv_raw > rows.msdv).all()
    with pytest.raises(InputError, match='lowpass_design'):
        Settings(lowpass_design='chebyshev')


def test_settings_rows_defaults_are_the_settings_defaults():
    from road2track_report.analysis import SETTINGS_PARAMS
    d = Settings()
    for row in SETTINGS_PARAMS:
        assert getattr(d, row.field) == row.default, row.name
    with pytest.raises(InputError, match=r'fs_hz .*10 to 1000'):
        Settings(fs_hz=2000.0)
    with pytest.raises(InputError, match=r'min_stop_s .*>= 0'):
        Settings(min_stop_s=-1.0)


def test_the_prompt_period_is_taken_from_the_recorded_prompts(tmp_path):
    path = _write(tmp_path / 'r.mcap', 'P1', 'on-road', prompt_every=30.0,
                  ratings=((2.0, 0), (32.0, 1), (62.0, 2), (92.0, 3), (122.0, 4)))
    a = analyse(collect([path]))
    series = a.misc_series.sort_values('minute')
    assert list(series.misc[:5]) == [0, 1, 2, 3, 4]  # one value per 30 s prompt
    assert list(series.source[:5]) == ['prompt'] * 5
    assert any('prompts every 30.0 s' in n for n in a.notes)


def test_very_short_runs_do_not_break_the_report(small, tmp_path):
    from road2track_report.report import build_report

    tiny = _write(tmp_path / 'in' / 'tiny.mcap', 'P9', 'test-track', duration=0.3,
                  planned=150.0)
    one = _write(tmp_path / 'in' / 'one.mcap', 'P9', 'on-road', duration=2.0, planned=150.0)
    res = build_report([small.folder / 'runs', tiny, one], tmp_path / 'r.html',
                       plan=small.plan_path)
    kinds = {(p.participant_id, p.kind) for p in res.analysis.study.problems}
    assert ('P9', 'partial') in kinds
    # ISO 2631-1 on the raw signal copes with 0.3 s; any signal problem is the short runs'
    signal = [p for p in res.analysis.study.problems if p.kind == 'signal']
    assert all(p.participant_id == 'P9' for p in signal)
    assert res.html_path.is_file()
    assert res.analysis.example in small.participants
