import numpy as np
import pytest

from road2track_core.errors import PlanError
from road2track_core.io import load_plan_csv, save_plan_csv
from road2track_core.io.plan_files import CSV_COLUMNS
from road2track_core.plan import (
    COLUMNS,
    POINT_FIELDS,
    TrackPlan,
    parse_sha256,
    plan_from_points,
    plan_to_msg_dict,
    points_sha256,
)


def _plan(n=50, **kw):
    rng = np.random.default_rng(3)
    t = np.arange(n) * 0.1
    d = dict(t_s=t, x_m=rng.uniform(1, 174, n), y_m=rng.uniform(1, 69, n),
             psi_rad=rng.normal(size=n), v_mps=rng.uniform(0, 11, n),
             ax_mps2=rng.normal(size=n), ay_mps2=rng.normal(size=n),
             curvature_1pm=rng.normal(size=n) / 10, stop=rng.uniform(size=n) < 0.2, ts_s=0.1,
             plan_id='p1', extras={'ax_ref': rng.normal(size=n)})
    d.update(kw)
    return TrackPlan(**d)


def test_sha256_is_over_the_documented_bytes():
    p = _plan(3)
    import hashlib
    import struct
    raw = b''.join(struct.pack('<8dB', *[float(getattr(p, f)[i]) for f in (
        't_s', 'x_m', 'y_m', 'psi_rad', 'v_mps', 'ax_mps2', 'ay_mps2', 'curvature_1pm')],
        int(p.stop[i])) for i in range(3))
    assert p.sha256 == hashlib.sha256(raw).hexdigest()


def test_sha256_changes_with_any_point_and_not_with_id():
    p = _plan()
    x = p.x_m.copy()
    x[17] += 1e-9
    assert _plan(x_m=x).sha256 != p.sha256
    stop = p.stop.copy()
    stop[3] = not stop[3]
    assert _plan(stop=stop).sha256 != p.sha256
    assert _plan(plan_id='other').sha256 == p.sha256
    z = np.zeros(50)
    assert points_sha256(*(z,) * 8, z) == points_sha256(*(-z,) * 8, z)  # -0.0 == +0.0


def test_csv_round_trip_is_exact(tmp_path):
    p = _plan()
    path = save_plan_csv(p, tmp_path / 'plan.csv')
    header = [ln for ln in path.read_text().splitlines() if not ln.startswith('#')][0]
    assert header.split(',')[:7] == ['t', 'X', 'Y', 'psi', 'v', 'ax', 'ay']
    assert 'ax_ref' in header
    q = load_plan_csv(path)
    assert q.sha256 == p.sha256
    np.testing.assert_array_equal(q.extras['ax_ref'], p.extras['ax_ref'])


def test_tampered_csv_is_refused(tmp_path):
    path = save_plan_csv(_plan(), tmp_path / 'plan.csv')
    lines = path.read_text().splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.startswith('0.5'))
    cells = lines[i].split(',')
    cells[1] = repr(float(cells[1]) + 0.5)
    lines[i] = ','.join(cells)
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(PlanError, match='altered or corrupted'):
        load_plan_csv(path)


def test_minimal_csv_without_hash_columns(tmp_path):
    f = tmp_path / 'min.csv'
    f.write_text('t,X,Y,psi,v,ax,ay\n0,10,10,0,2,0,0\n0.1,10.2,10,0,2,0,0\n0.2,10.4,10,0,0,0,0\n')
    p = load_plan_csv(f)
    assert len(p) == 3 and p.ts_s == pytest.approx(0.1)
    assert list(p.stop) == [False, False, True]


@pytest.mark.parametrize('kw, match', [
    ({'t_s': np.r_[np.arange(49) * 0.1, 5.0]}, 'constant'),
    ({'x_m': np.r_[np.zeros(49), np.nan]}, 'non-finite'),
    ({'y_m': np.zeros(49)}, 'expected 50'),
    ({'ts_s': 0.0}, 'ts_s'),
])
def test_bad_plans(kw, match):
    with pytest.raises(PlanError, match=match):
        _plan(**kw)


def test_msg_dict_has_every_field():
    p = _plan(4)
    d = plan_to_msg_dict(p, stamp_s=12.5)
    assert d['sha256'] == p.sha256 and d['header']['stamp'] == {'sec': 12, 'nanosec': 500000000}
    assert set(d['points'][0]) == {'t_s', 'x_m', 'y_m', 'psi_rad', 'v_mps', 'ax_mps2',
                                   'ay_mps2', 'curvature_1pm', 'stop'}


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_plan_csv(tmp_path / 'nope.csv')


def test_one_column_list_names_every_point_field():
    assert POINT_FIELDS == ('t_s', 'x_m', 'y_m', 'psi_rad', 'v_mps', 'ax_mps2', 'ay_mps2',
                            'curvature_1pm', 'stop')
    assert CSV_COLUMNS == ('t', 'X', 'Y', 'psi', 'v', 'ax', 'ay', 'curvature', 'stop')
    assert len(COLUMNS) == 9


def test_plan_point_fields_are_the_message_fields():
    from road2track_interfaces.msg import PlanPoint

    assert tuple(PlanPoint.get_fields_and_field_types()) == POINT_FIELDS


def test_declared_hash_is_kept_and_checked_on_request():
    p = _plan(5)
    d = plan_to_msg_dict(p)
    q = plan_from_points(d['points'], ts_s=d['ts_s'], plan_id=d['plan_id'],
                         declared_sha256=d['sha256'].upper())
    assert q.declared_sha256 == p.sha256 and q.verified() is q
    bad = plan_from_points(d['points'], ts_s=0.1, declared_sha256='0' * 64, source='topic plan')
    assert bad.sha256 == p.sha256  # the declared hash is not the content hash
    with pytest.raises(PlanError, match='topic plan: the points hash to .* altered'):
        bad.verified()
    assert plan_from_points(d['points'], ts_s=0.1).verified().declared_sha256 == ''


def test_hash32_and_yaw_rate():
    p = _plan(5)
    assert p.hash32 == int(p.sha256[:8], 16)
    np.testing.assert_allclose(p.yaw_rate_rps, p.v_mps * p.curvature_1pm)


@pytest.mark.parametrize('value, out', [('', ''), (None, ''), (' ' + 'AB' * 32 + ' ', 'ab' * 32)])
def test_parse_sha256(value, out):
    assert parse_sha256(value, 'x') == out


@pytest.mark.parametrize('value', ['abc', 'g' * 64, 'a' * 63])
def test_parse_sha256_refuses_anything_else(value):
    with pytest.raises(PlanError, match='plan.expected_sha256: expected 64 hex digits'):
        parse_sha256(value, 'plan.expected_sha256')


def test_no_points_is_a_plan_error():
    with pytest.raises(PlanError, match="plan 'empty' has no points"):
        plan_from_points([], ts_s=0.1, plan_id='empty')

