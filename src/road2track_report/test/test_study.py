import pytest

from road2track_report import InputError
from road2track_report.runs import collect
from road2track_report.study import SPEC_PARAMS, StudySpec, generate_study


@pytest.mark.parametrize('field, value', [
    ('participants', 1), ('duration_s', 30.0), ('vehicle_rate_hz', 5.0),
    ('track_ratio', 0.0), ('misc_slope', 0.0), ('noise_mps2', -1.0),
    ('road_misc_max', (0, 11)), ('road_misc_max', ()),
])
def test_spec_rejects_bad_values_naming_them(field, value):
    with pytest.raises(InputError, match=f'StudySpec.{field}'):
        StudySpec(**{field: value})


def test_spec_rows_defaults_are_the_spec_defaults():
    d = StudySpec()
    for row in SPEC_PARAMS:
        assert getattr(d, row.field) == row.default, row.name
    with pytest.raises(InputError, match=r'StudySpec\.duration_s.*120 to 14400'):
        StudySpec(duration_s=20000.0)
    with pytest.raises(InputError, match=r'StudySpec\.road_gain_spread.*0\.5'):
        StudySpec(road_gain_spread=0.5)


def test_study_is_reproducible_and_readable(tmp_path):
    spec = StudySpec(participants=2, duration_s=150.0, vehicle_rate_hz=10.0,
                     road_misc_max=(2, 6), seed=5)
    a = generate_study(tmp_path / 'a', spec)
    b = generate_study(tmp_path / 'b', spec)
    assert a.misc_max == b.misc_max and a.road_gain == b.road_gain
    assert a.stop_departures == b.stop_departures
    for key, path in a.run_paths.items():
        assert path.read_bytes() == (tmp_path / 'b' / path.relative_to(tmp_path / 'a')
                                     ).read_bytes(), key
    study = collect([tmp_path / 'a' / 'runs'], plan_path=a.plan_path)
    assert study.paired_participants() == ['P01', 'P02']
    assert study.plan is not None and study.plan.plan_id == 'study-seed5'
    # The test-track runs carry the plan they drove, the same as the plan file.
    track = study.run('P01', 'test-track')
    assert track.plan.sha256 == study.plan.sha256
    # MISC 6 aborts the run (participant 2 reaches it on the road).
    assert ('P02', 'on-road') in a.aborted
    run = study.run('P02', 'on-road')
    assert run.abort is not None and run.abort.source == 0
    assert run.vehicle.duration_s < spec.duration_s
    assert a.misc_max[('P02', 'on-road')] == 6 and a.misc_max[('P01', 'on-road')] == 2


def test_a_plan_file_among_the_runs_is_the_generated_case(tmp_path):
    spec = StudySpec(participants=2, duration_s=150.0, vehicle_rate_hz=10.0, seed=8)
    truth = generate_study(tmp_path / 's', spec)
    study = collect([tmp_path / 's'])  # the folder holds plan.mcap next to runs/
    assert study.plan is not None and study.plan.source == str(truth.plan_path)
    assert not [p for p in study.problems if p.kind in ('no-metadata', 'plan')]
    # Another plan in the folder (a different seed) is listed, not silently mixed in.
    other = generate_study(tmp_path / 'o', StudySpec(participants=2, duration_s=150.0,
                                                     vehicle_rate_hz=10.0, seed=9))
    (tmp_path / 's' / 'old_plan.mcap').write_bytes(other.plan_path.read_bytes())
    study = collect([tmp_path / 's'], plan_path=truth.plan_path)
    listed = [p for p in study.problems if p.kind == 'plan']
    assert len(listed) == 1 and 'old_plan.mcap' in listed[0].path
