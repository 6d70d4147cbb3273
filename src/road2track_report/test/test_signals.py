import numpy as np
import pytest

from road2track_report import AnalysisError, InputError
from road2track_report import signals as sig


def test_block_average_is_the_mean_of_each_period():
    t = np.arange(0, 10, 0.02)  # 50 Hz
    x = np.sin(t) + 0.1 * t
    res = sig.resample_block_average(t, {'x': x}, fs=10.0)
    assert res.fs == 10.0
    assert res.t[0] == 0.0 and res.t[1] == pytest.approx(0.1)
    # Output sample k averages the inputs within half a period of k / 10 s.
    k = 37
    sel = np.abs(t - k / 10.0) < 0.05 - 1e-9
    assert res.values['x'][k] == pytest.approx(x[sel].mean())
    assert res.gaps == []


def test_block_average_interpolates_and_reports_gaps_and_drops_empty_channels():
    t = np.concatenate([np.arange(0, 5, 0.02), np.arange(8, 10, 0.02)])
    x = 2.0 * t
    res = sig.resample_block_average(t, {'x': x, 'nan': np.full(t.size, np.nan)}, fs=10.0,
                                     max_gap_s=1.0)
    assert 'nan' not in res.values
    assert len(res.gaps) == 1
    start, length = res.gaps[0]
    assert start == pytest.approx(4.98, abs=0.11)
    assert length == pytest.approx(3.0, abs=0.11)
    mid = np.argmin(np.abs(res.t - 6.5))
    assert res.values['x'][mid] == pytest.approx(13.0, abs=0.1)  # linear across the gap


@pytest.mark.parametrize('t, fs, match', [
    ([0.0], 10.0, 'at least two'),
    ([0.0, 0.2, 0.1], 10.0, 'backwards'),
    ([0.0, np.nan], 10.0, 'NaN'),
    ([0.0, 1.0], 0.0, 'positive rate'),
])
def test_block_average_rejects_bad_input(t, fs, match):
    with pytest.raises(InputError, match=match):
        sig.resample_block_average(np.array(t), {'x': np.zeros(len(t))}, fs)


def test_block_average_rejects_a_channel_of_other_length():
    with pytest.raises(InputError, match="channel 'x' has 3 samples"):
        sig.resample_block_average(np.arange(4.0), {'x': np.zeros(3)}, 10.0)


def _speed_profile(t, stops, v_max):
    """Standing during each (start, end); smooth sin^2 ramps of 7 s out of and into stops."""
    v = np.full(t.size, v_max)
    for start, end in stops:
        v[(t >= start) & (t < end)] = 0.0
        ramp = (t >= end) & (t < end + 7.0)
        v[ramp] = np.minimum(v[ramp], v_max * np.sin(np.pi * (t[ramp] - end) / 14.0) ** 2)
        ramp = (t > start - 7.0) & (t < start)
        v[ramp] = np.minimum(v[ramp], v_max * np.sin(np.pi * (start - t[ramp]) / 14.0) ** 2)
    return v


@pytest.mark.parametrize('v_max', [10.0, 3.0])
def test_standstill_departure_does_not_depend_on_the_speed_scale(v_max):
    t = np.arange(0, 120, 0.1)
    v = _speed_profile(t, [(0.0, 5.0), (40.0, 52.0), (90.0, 91.0)], v_max)
    stops = sig.find_standstills(t, v, v_stop_mps=0.3, min_duration_s=2.0)
    assert len(stops) == 2  # the 1 s stop is shorter than min_duration_s
    assert stops[0][1] == pytest.approx(5.0, abs=0.3)
    assert stops[1][1] == pytest.approx(52.0, abs=0.3)
    assert stops[1][0] == pytest.approx(40.0, abs=0.3)


def test_standstill_at_the_end_and_input_checks():
    t = np.arange(0, 20, 0.1)
    v = np.where(t < 15, 5.0, 0.0)
    assert sig.find_standstills(t, v) == [(pytest.approx(15.0), pytest.approx(19.9))]
    with pytest.raises(InputError, match='2 speeds'):
        sig.find_standstills(t, v[:2])
    with pytest.raises(InputError, match='v_stop_mps > 0'):
        sig.find_standstills(t, v, v_stop_mps=0.0)


def _drive(t, stop_starts, stop_lengths):
    """A drive: lateral bumps between stops; returns (speed, ay) and the departures."""
    v = np.full(t.size, 8.0)
    ay = np.zeros(t.size)
    deps = []
    for s, length in zip(stop_starts, stop_lengths, strict=True):
        v[(t >= s) & (t < s + length)] = 0.0
        deps.append(s + length)
        bump = (t >= s + length + 5) & (t < s + length + 13)
        ay[bump] = 1.5 * np.sin(np.pi * (t[bump] - s - length - 5) / 8.0) ** 2
        bump = (t >= s + length + 15) & (t < s + length + 20)
        ay[bump] -= np.sin(np.pi * (t[bump] - s - length - 15) / 5.0) ** 2
    return v, ay, deps


def test_piecewise_alignment_takes_out_delays_at_every_standstill():
    t = np.arange(0, 200, 0.1)
    # Reference: stops of 10 s at 0, 50, 100; the other holds each stop 1.3 s longer and
    # starts 2 s later, so its delay grows 2.0, 3.3, 4.6 s.
    v_ref, ay_ref, dep_ref = _drive(t, [0.0, 50.0, 100.0], [10.0, 10.0, 10.0])
    starts = [2.0, 53.3, 104.6]
    v_oth, ay_oth, dep_oth = _drive(t, starts, [11.3, 11.3, 11.3])
    ref_stops = sig.find_standstills(t, v_ref)
    oth_stops = sig.find_standstills(t, v_oth)
    anchor = sig.pick_anchor(ref_stops, None)
    assert anchor == pytest.approx(dep_ref[0], abs=0.15)
    als = sig.align_piecewise(t, ay_ref, ref_stops, anchor, t, ay_oth, oth_stops,
                              window_s=150.0)
    assert [a.method for a in als] == ['standstill'] * 3
    truth = [o - r for o, r in zip(dep_oth, dep_ref, strict=True)]
    assert [a.shift_s for a in als] == pytest.approx(truth, abs=0.15)
    # The mapping: rigid after each departure, linear across the standstill before it.
    shift = sig.shift_at(np.array([30.0, 55.0, 80.0]), als)
    assert shift[0] == pytest.approx(truth[0], abs=0.15)
    assert truth[0] < shift[1] < truth[1]
    assert shift[2] == pytest.approx(truth[1], abs=0.15)


def test_alignment_falls_back_to_cross_correlation_without_a_standstill():
    t = np.arange(0, 100, 0.1)
    ay = np.sin(2 * np.pi * t / 17.0) * np.exp(-((t - 50) / 20) ** 2)
    other = np.interp(t - 3.0, t, ay)  # the other signal lags by 3 s
    assert sig.xcorr_lag(t, ay, t, other, (20.0, 80.0), max_lag_s=10.0) == pytest.approx(3.0)
    al = sig.align_on_standstills(t, ay, [(0.0, 20.0)], 20.0, t, other, [], 60.0)
    assert al.method == 'ay-xcorr'
    assert al.shift_s == pytest.approx(3.0)
    flat = sig.align_on_standstills(t, np.zeros_like(t), [(0.0, 20.0)], 20.0, t,
                                    np.zeros_like(t), [], 60.0)
    assert flat.method == 'none' and flat.shift_s == 0.0


def test_pick_anchor():
    stops = [(0.0, 5.0), (30.0, 40.0), (80.0, 95.0)]
    assert sig.pick_anchor(stops, None) == 5.0
    assert sig.pick_anchor(stops, 70.0) == 95.0
    with pytest.raises(AnalysisError, match='no standstill'):
        sig.pick_anchor([], None)
