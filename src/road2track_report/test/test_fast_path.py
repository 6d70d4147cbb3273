"""The fast reading path (message index + vectorised CDR) gives the report the plain path gives.

The speed-up of issue 19 must not change a number: a small generated study is analysed once
read through :func:`road2track_core.io.read_file`'s fast path and once with every message
parsed by the ``mcap`` reader and decoded one by one, and every table is compared (1e-9).
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from road2track_core import io as mcap_io
from road2track_core.io.mcap_states import indexed_payloads
from road2track_report.analysis import Settings, analyse
from road2track_report.report import summary_of
from road2track_report.runs import collect
from road2track_report.study import StudySpec, generate_study


@pytest.fixture(scope='module')
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp('fast_path')
    generate_study(folder, StudySpec(participants=4, duration_s=120.0, vehicle_rate_hz=50.0,
                                     problems=True, seed=11))
    return folder


def _frames(a):
    return {f.name: getattr(a, f.name) for f in dataclasses.fields(a)
            if isinstance(getattr(a, f.name), pd.DataFrame)}


def test_fast_and_plain_reading_give_the_same_report(study):
    fast = collect([study / 'runs', study / 'problems'], jobs=1)
    plain = collect([study / 'runs', study / 'problems'], jobs=1, vectorised=False)
    assert [r.label for r in fast.runs] == [r.label for r in plain.runs]
    assert len(fast.runs) > 8  # with runs of the problem folder (partial, no vehicle state)
    assert [p.as_row() for p in fast.problems] == [p.as_row() for p in plain.problems]
    for rf, rp in zip(fast.runs, plain.runs, strict=True):
        assert (rf.vehicle is None) == (rp.vehicle is None)
        if rf.vehicle is not None:
            assert rf.vehicle.t.size > 1000
            np.testing.assert_array_equal(rf.vehicle.t, rp.vehicle.t)
            for k in rf.vehicle.channels:
                np.testing.assert_array_equal(rf.vehicle.channels[k], rp.vehicle.channels[k])
        assert rf.ratings == rp.ratings and rf.ndrt == rp.ndrt and rf.aborts == rp.aborts
        assert (rf.plan is None) == (rp.plan is None)
        if rf.plan is not None:
            assert rf.plan.sha256 == rp.plan.sha256
    settings = Settings()
    a_fast, a_plain = analyse(fast, settings), analyse(plain, settings)
    frames_fast, frames_plain = _frames(a_fast), _frames(a_plain)
    assert frames_fast.keys() == frames_plain.keys()
    assert not frames_fast['msdv_runs'].empty and not frames_fast['spectra'].empty
    for name, df in frames_fast.items():
        pd.testing.assert_frame_equal(df, frames_plain[name], check_exact=False, rtol=1e-9,
                                      atol=1e-12, obj=name)
    assert summary_of(a_fast) == summary_of(a_plain)


def test_the_fast_path_is_taken_and_reads_what_the_plain_one_reads(study):
    path = study / 'runs' / 'P01_test-track.mcap'

    def select(topic):
        return topic.lstrip('/')

    fast = mcap_io.read_file(path, select, states=['vehicle/state'])
    plain = mcap_io.read_file(path, select, states=['vehicle/state'], vectorised=False)
    assert fast.damage == plain.damage == ''
    assert fast.metadata == plain.metadata and fast.topics == plain.topics
    assert set(fast.messages) == set(plain.messages) >= {'misc/rating', 'plan', 'session'}
    for key, items in fast.messages.items():
        assert [(str(m), t) for m, t in items] == [(str(m), t) for m, t in plain.messages[key]]
    f, p = fast.states['vehicle/state'], plain.states['vehicle/state']
    assert f.stamp_s.size == 6001
    np.testing.assert_array_equal(f.log_time_ns, p.log_time_ns)
    np.testing.assert_array_equal(f.stamp_s, p.stamp_s)
    for name in mcap_io.STATE_FLOAT_FIELDS:
        np.testing.assert_array_equal(f.fields[name], p.fields[name])
    with open(path, 'rb') as fh:  # the message index path itself, not the fallback
        summary = mcap_io.read_summary(path)
        cid = next(c.id for c in summary.channels.values() if c.topic == '/vehicle/state')
        got = indexed_payloads(fh, summary, [cid])
    assert got is not None and len(got[cid][1]) == 6001
