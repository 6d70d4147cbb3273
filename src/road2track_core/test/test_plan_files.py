"""Plan MCAP files: the round trip keeps points, hash and metadata; a tampered file is refused."""

import numpy as np
import pytest

from road2track_core.errors import PlanError
from road2track_core.io import (
    Writer,
    load_plan,
    read_messages,
    read_metadata,
    read_plan_metadata,
    save_plan,
    save_plan_csv,
    topic_types,
)
from road2track_core.plan import TrackPlan


def _plan(n=50):
    rng = np.random.default_rng(3)
    return TrackPlan(t_s=np.arange(n) * 0.1, x_m=rng.uniform(1, 174, n),
                     y_m=rng.uniform(1, 69, n), psi_rad=rng.normal(size=n),
                     v_mps=rng.uniform(0, 11, n), ax_mps2=rng.normal(size=n),
                     ay_mps2=rng.normal(size=n), curvature_1pm=rng.normal(size=n) / 10,
                     stop=rng.uniform(size=n) < 0.2, ts_s=0.1, plan_id='p1')


def test_mcap_round_trip_keeps_points_hash_and_metadata(tmp_path):
    p = _plan()
    path = save_plan(p, tmp_path / 'plan.mcap', config_yaml='track: {}\n',
                     references=['a.csv', 'b.mcap'], stats={'failed_steps': 0})
    q = load_plan(path)
    assert q.sha256 == p.sha256 and q.plan_id == 'p1' and q.ts_s == 0.1
    assert q.declared_sha256 == p.sha256 and q.source == str(path)
    np.testing.assert_array_equal(q.y_m, p.y_m)
    np.testing.assert_array_equal(q.stop, p.stop)
    meta = read_plan_metadata(path)
    assert meta['sha256'] == p.sha256 and meta['n_points'] == '50'
    assert meta['config'] == 'track: {}\n' and 'b.mcap' in meta['references']
    assert {t for t, _, _ in read_messages(path)} == {'plan'}
    assert topic_types(path) == {'plan': 'road2track_interfaces/msg/Plan'}


def test_load_plan_reads_csv_by_suffix(tmp_path):
    p = _plan()
    assert load_plan(save_plan_csv(p, tmp_path / 'plan.csv')).sha256 == p.sha256


def test_mcap_whose_points_do_not_match_its_hash_is_refused(tmp_path):
    from road2track_core.plan import plan_to_msg_dict

    d = plan_to_msg_dict(_plan())
    d['points'][7]['x_m'] += 0.5
    path = tmp_path / 'tampered.mcap'
    with Writer(path) as w:
        w.write('plan', 'road2track_interfaces/msg/Plan', d, log_time_ns=0)
    with pytest.raises(PlanError, match='tampered.mcap: the points hash to .* altered'):
        load_plan(path)
    assert read_metadata(path) == {}


def test_mcap_without_a_plan_and_missing_file(tmp_path):
    path = tmp_path / 'empty.mcap'
    with Writer(path) as w:
        w.write('other', 'std_msgs/msg/String', {'data': 'x'}, log_time_ns=0)
    with pytest.raises(PlanError, match="no message on topic 'plan'"):
        load_plan(path)
    with pytest.raises(FileNotFoundError):
        load_plan(tmp_path / 'nope.mcap')


def test_a_plan_csv_that_is_not_text_names_file_and_line_and_a_bom_is_read(tmp_path):
    p = _plan()
    good = save_plan_csv(p, tmp_path / 'plan.csv').read_bytes()
    bom = tmp_path / 'bom.csv'
    bom.write_bytes(b'\xef\xbb\xbf' + good)  # saved again by Excel as "CSV UTF-8"
    assert load_plan(bom).sha256 == p.sha256
    lines = good.split(b'\n')
    lines[7] = lines[7] + b'\xe9'
    bad = tmp_path / 'latin1.csv'
    bad.write_bytes(b'\n'.join(lines))
    with pytest.raises(PlanError, match=r'plan .*latin1.csv: line 8, byte \d+: not UTF-8'):
        load_plan(bad)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(save_plan(p, tmp_path / 'plan.mcap').read_bytes()[:600])
    with pytest.raises(Exception, match='cut.mcap: ends early'):  # noqa: PT011 - strict
        load_plan(cut)
