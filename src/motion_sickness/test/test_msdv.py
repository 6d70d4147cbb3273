import math

import numpy as np
import pytest

from motion_sickness import weighting as W
from motion_sickness.errors import InputError, SampleRateError, SettingsError
from motion_sickness.msdv import (
    AXES,
    MsdvConfig,
    StreamingMsdv,
    compute_msdv,
    msdv_over_time,
    vomiting_incidence,
)


def six_axis(fs=50.0, seconds=120.0, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(int(fs * seconds)) / fs + 1000.0
    sig = {}
    for i, a in enumerate(AXES):
        slow = np.cumsum(rng.normal(size=len(t))) * 0.02
        sig[a] = np.sin(2 * np.pi * (0.1 + 0.05 * i) * t) + slow + 0.2 * rng.normal(size=len(t))
        if a in ('roll', 'pitch', 'yaw'):
            sig[a] *= 0.1
    return t, sig


def stream(t, sig, axes=AXES, fs=50.0, config=None):
    s = StreamingMsdv(fs, axes, config)
    cols = list(zip(*(sig[a].tolist() for a in axes), strict=True))
    for ti, xi in zip(t.tolist(), cols, strict=True):
        s.push(ti, xi)
    return s


@pytest.mark.parametrize('initial', ['steady', 'zero'])
def test_offline_and_streaming_agree(initial):
    t, sig = six_axis()
    cfg = MsdvConfig(weighting={'z': 'wk', 'roll': 'we'}, k={'x': 1.4, 'yaw': 0.5},
                     initial_state=initial)
    off = compute_msdv(t, sig, cfg)
    s = stream(t, sig, config=cfg)
    on = s.result()
    assert on.duration_s == pytest.approx(off.duration_s, rel=1e-12)
    for a in AXES:
        assert on.axes[a].msdv == pytest.approx(off.axes[a].msdv, rel=1e-9, abs=0)
        assert on.axes[a].rms == pytest.approx(off.axes[a].rms, rel=1e-9, abs=0)
    assert on.msdv_total == pytest.approx(off.msdv_total, rel=1e-9, abs=0)
    assert s.stats().rejected == 0 and s.stats().filled == 0


@pytest.mark.parametrize('fs', [10.0, 50.0, 100.0])
@pytest.mark.parametrize('freq', [0.1, 0.16, 0.5, 1.0])
def test_sine_gives_msdv_predicted_by_wf(fs, freq):
    # a 60 s raised-cosine fade-in keeps the onset from exciting the Wf peak (at 1 Hz a hard
    # start adds 3 % of transient energy); the envelope's own energy is integrated exactly
    amp, seconds, ramp = 1.5, 600.0, 60.0
    t = np.arange(int(fs * seconds)) / fs
    env = np.where(t < ramp, 0.5 - 0.5 * np.cos(np.pi * t / ramp), 1.0)
    x = amp * env * np.sin(2 * np.pi * freq * t)
    res = compute_msdv(t, {'z': x})
    gain = abs(W.analog_response('wf', freq))
    energy = np.sum(env ** 2) / fs
    expected = amp * gain / math.sqrt(2) * math.sqrt(energy)
    assert res.axes['z'].msdv == pytest.approx(expected, rel=0.01)
    assert res.axes['z'].rms == pytest.approx(expected / math.sqrt(seconds), rel=0.01)
    assert res.vomiting_incidence_pct == pytest.approx(res.axes['z'].msdv / 3, rel=1e-12)


def test_rotational_rate_is_differentiated():
    fs, freq, rate_amp, seconds = 50.0, 0.2, 0.1, 600.0
    t = np.arange(int(fs * seconds)) / fs
    res = compute_msdv(t, {'yaw': rate_amp * np.sin(2 * np.pi * freq * t)})
    acc_amp = rate_amp * 2 * np.pi * freq
    expected = acc_amp * abs(W.analog_response('wf', freq)) / math.sqrt(2) * math.sqrt(seconds)
    assert res.axes['yaw'].msdv == pytest.approx(expected, rel=0.01)
    assert res.vomiting_incidence_pct is None


def test_total_uses_k_and_reproduces_paper_table_arithmetic():
    t, sig = six_axis(seconds=60)
    cfg = MsdvConfig(k={'x': 2.0, 'y': 0.0})
    r = compute_msdv(t, sig, cfg)
    expect = math.sqrt(sum((cfg.k[a] * r.axes[a].msdv) ** 2 for a in AXES))
    assert r.msdv_total == pytest.approx(expect, rel=1e-12)
    assert r.axes['y'].k == 0.0 and r.axes['x'].k == 2.0
    d = r.to_dict()
    assert set(d) == {'duration_s', 'axes', 'msdv_total'}
    assert set(d['axes']['x']) == {'msdv', 'rms'}
    # the paper's test-track MSDV_t from its per-axis values with k = 1
    per_axis = [6.83, 18.48, 0.45, 1.83, 0.03, 0.04]
    assert math.sqrt(sum(v * v for v in per_axis)) == pytest.approx(19.79, abs=0.01)


def test_over_time_ends_at_offline_value_and_grows():
    t, sig = six_axis(seconds=60)
    r = compute_msdv(t, sig)
    series = msdv_over_time(t, sig)
    for a in AXES:
        assert series.axes[a][-1] == pytest.approx(r.axes[a].msdv, rel=1e-12)
        assert np.all(np.diff(series.axes[a]) >= 0)
    assert series.total[-1] == pytest.approx(r.msdv_total, rel=1e-12)


def test_steady_start_ignores_offsets():
    fs = 50.0
    t = np.arange(3000) / fs
    az = 9.81 + 0.0 * t
    steady = compute_msdv(t, {'z': az})
    zero = compute_msdv(t, {'z': az}, MsdvConfig(initial_state='zero'))
    assert steady.axes['z'].msdv < 1e-9
    assert zero.axes['z'].msdv > 1.0


def test_offline_bad_input_is_named():
    t, sig = six_axis(seconds=10)
    x = sig['x'].copy()
    x[17] = np.nan
    with pytest.raises(InputError, match=r"signal 'x'.*index 17"):
        compute_msdv(t, {'x': x})
    t2 = t.copy()
    t2[30] = t2[28]
    with pytest.raises(InputError, match='strictly increasing'):
        compute_msdv(t2, {'x': sig['x']})
    t3 = np.concatenate([t[:200], t[200:] + 5.0])
    with pytest.raises(InputError, match='a gap of 5.02 s'):
        compute_msdv(t3, {'x': sig['x']})
    with pytest.raises(SampleRateError, match='got 5 Hz'):
        compute_msdv(np.arange(100) / 5.0, {'x': np.zeros(100)})
    with pytest.raises(InputError, match='expected 500 samples'):
        compute_msdv(t, {'x': sig['x'][:-1]})
    with pytest.raises(SettingsError, match="unknown axis 'ax'"):
        compute_msdv(t, {'ax': sig['x']})
    with pytest.raises(InputError, match='at least one axis'):
        compute_msdv(t, {})


def test_config_validation():
    with pytest.raises(SettingsError, match="axis: expected one of"):
        MsdvConfig(weighting={'w': 'wf'})
    with pytest.raises(SettingsError, match=r"k\['x'\]: expected a finite number >= 0"):
        MsdvConfig(k={'x': -1})
    with pytest.raises(SettingsError, match='initial_state'):
        MsdvConfig(initial_state='warm')
    with pytest.raises(SettingsError, match=r'^gap_s \(parameter input\.gap_s\): expected >= '
                                          r'0\.05, got 0 \(range 0\.05 to 3600\)$'):
        MsdvConfig(gap_s=0)
    with pytest.raises(SettingsError, match=r'^rate_tolerance \(parameter input\.rate_tolerance'
                                          r'\): expected <= 0\.49, got 0\.5 '):
        MsdvConfig(rate_tolerance=0.5)
    with pytest.raises(SettingsError, match=r"^rate_window_s .*: expected float, got '10'$"):
        MsdvConfig(rate_window_s='10')
    with pytest.raises(SettingsError, match='max_jitter: expected a fraction between 0.0 and 0.5'):
        MsdvConfig(max_jitter=0.5)
    assert MsdvConfig(weighting={'x': 'WD'}).weighting['x'] == 'wd'
    a, b = MsdvConfig(k={'x': 2}), MsdvConfig(k={'x': 2.0})
    assert a == b and hash(a) == hash(b) and a != MsdvConfig()
    with pytest.raises(TypeError):
        a.k['x'] = 3.0  # read-only


def test_stream_rejects_nonfinite_and_bridges_like_interpolation():
    t, sig = six_axis(seconds=30)
    axes = ('x', 'y')
    s = StreamingMsdv(50.0, axes)
    for i, ti in enumerate(t):
        vals = [sig['x'][i], sig['y'][i]]
        if i == 700:
            vals[1] = float('inf')
        assert s.push(ti, vals) == (i != 700)
    st = s.stats()
    assert st.rejected_nonfinite == 1 and st.filled == 1 and st.samples == len(t)
    fixed = {a: sig[a].copy() for a in axes}
    for a in axes:
        fixed[a][700] = 0.5 * (fixed[a][699] + fixed[a][701])
    off = compute_msdv(t, fixed)
    for a in axes:
        assert s.result().axes[a].msdv == pytest.approx(off.axes[a].msdv, rel=1e-9)


def test_stream_rejects_time_going_backwards_and_early():
    s = StreamingMsdv(50.0, ('x',))
    assert s.push(0.0, [0.1])
    assert s.push(0.02, [0.2])
    assert not s.push(0.01, [0.3])       # backwards
    assert not s.push(0.02, [0.3])       # duplicate
    assert not s.push(0.025, [0.3])      # a quarter interval: early
    assert s.push(0.04, [0.3])
    st = s.stats()
    assert (st.rejected_backwards, st.rejected_early, st.accepted) == (2, 1, 3)
    assert s.duration_s == pytest.approx(0.06)


def test_stream_restarts_after_clock_reset():
    t, sig = six_axis(seconds=40)
    cut = 1000
    t_reset = np.concatenate([t[:cut], t[cut:] - 500.0])  # the clock jumps back 500 s
    s = StreamingMsdv(50.0, ('x',), MsdvConfig(rate_window_s=5.0))
    for ti, xi in zip(t_reset, sig['x'], strict=True):
        assert s.push(ti, [xi])
    a = compute_msdv(t[:cut], {'x': sig['x'][:cut]}).axes['x'].msdv
    b = compute_msdv(t[cut:], {'x': sig['x'][cut:]}).axes['x'].msdv
    st = s.stats()
    assert (st.restarts, st.back_jumps, st.rejected) == (1, 1, 0) and not st.failed
    assert s.result().axes['x'].msdv == pytest.approx(math.hypot(a, b), rel=1e-9)


def test_stream_restarts_after_gap():
    t, sig = six_axis(seconds=40)
    cut = 1000
    t_gap = np.concatenate([t[:cut], t[cut:] + 3.0])
    s = StreamingMsdv(50.0, ('x',), MsdvConfig(gap_s=1.0))
    for ti, xi in zip(t_gap, sig['x'], strict=True):
        s.push(ti, [xi])
    a = compute_msdv(t[:cut], {'x': sig['x'][:cut]}).axes['x'].msdv
    b = compute_msdv(t[cut:], {'x': sig['x'][cut:]}).axes['x'].msdv
    st = s.stats()
    assert st.restarts == 1 and st.gap_time_s == pytest.approx(3.02)
    assert s.result().axes['x'].msdv == pytest.approx(math.hypot(a, b), rel=1e-9)
    assert s.duration_s == pytest.approx(len(t) / 50.0)


def test_stream_sample_rate_mismatch_is_an_error_until_reset():
    s = StreamingMsdv(50.0, ('x',), MsdvConfig(rate_window_s=5.0))
    with pytest.raises(SampleRateError, match='arrives at 25 Hz'):
        for i in range(1000):
            s.push(i / 25.0, [0.0])
    with pytest.raises(SampleRateError):
        s.push(1000.0, [0.0])
    assert s.stats().failed
    s.reset()
    assert s.push(0.0, [0.0]) and not s.stats().failed


@pytest.mark.parametrize('rate', [100.0, 40.0])
def test_stream_rate_mismatch_detected_whatever_the_rejections(rate):
    # at 100 Hz half the samples arrive "early" and are rejected: still a rate error
    s = StreamingMsdv(50.0, ('x',), MsdvConfig(rate_window_s=2.0))
    with pytest.raises(SampleRateError, match=f'arrives at {rate:g} Hz'):
        for i in range(1000):
            s.push(i / rate, [0.0])


def test_stream_lost_frames_and_nan_are_not_a_rate_error():
    s = StreamingMsdv(50.0, ('x',), MsdvConfig(rate_window_s=2.0))
    for i in range(2000):
        if i % 10 == 3:
            continue  # 10 % of frames lost
        s.push(i / 50.0, [float('nan')] if i % 10 == 5 else [0.1])
    st = s.stats()
    assert not st.failed and st.input_rate_hz == pytest.approx(50.0)
    assert st.filled == 400 and st.rejected_nonfinite == 200


def test_stream_input_validation():
    with pytest.raises(SettingsError, match='each axis once'):
        StreamingMsdv(50.0, ('x', 'x'))
    with pytest.raises(SampleRateError):
        StreamingMsdv(2000.0, ('x',))
    s = StreamingMsdv(50.0, ('x', 'y'))
    with pytest.raises(InputError, match='expected 2 values'):
        s.push(0.0, [1.0])
    with pytest.raises(InputError, match="missing axis 'y'"):
        s.push(0.0, {'x': 1.0})
    assert s.push(0.0, {'x': 1.0, 'y': 2.0, 'z': float('nan')})  # z is not configured


def test_vomiting_incidence():
    assert vomiting_incidence(30.0) == pytest.approx(10.0)
    with pytest.raises(InputError):
        vomiting_incidence(-1.0)


@pytest.mark.parametrize('fs', [10.0, 50.0])
@pytest.mark.parametrize('rotational', [False, True])
def test_broadband_msdv_matches_analog_definition(fs, rotational):
    # many sines from 0.02 to 3 Hz with random phases: the analog MSDV is known exactly
    rng = np.random.default_rng(11)
    seconds = 1200.0
    t = np.arange(int(fs * seconds)) / fs
    freqs = np.geomspace(0.02, 3.0, 40)
    amps = rng.uniform(0.1, 1.0, len(freqs))
    x = sum(a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
            for a, f in zip(amps, freqs, strict=True))
    axis = 'yaw' if rotational else 'y'
    gain = np.abs(W.analog_response('wf', freqs, rotational))
    expected = math.sqrt(seconds * np.sum((amps * gain) ** 2) / 2)
    got = compute_msdv(t, {axis: x}).axes[axis].msdv
    assert got == pytest.approx(expected, rel=0.005)  # measured 0.03-0.12 %
