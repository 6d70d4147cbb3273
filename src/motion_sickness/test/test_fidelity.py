"""motion_sickness.fidelity on known signals: bands, lags, ratios, running MSDV, targets."""

import math

import numpy as np
import pytest

from motion_sickness.errors import InputError, SettingsError
from motion_sickness.fidelity import (
    OCTAVE_CENTRES_HZ,
    FidelitySettings,
    FidelityTargets,
    best_lag_correlation,
    check_targets,
    compare,
)
from motion_sickness.msdv import compute_msdv, msdv_over_time


def noise(n, fs, seed=1, smooth_s=0.3):
    """Band-limited noise with dose in every octave band."""
    rng = np.random.default_rng(seed)
    w = max(1, int(smooth_s * fs))
    return np.convolve(rng.normal(size=n + w), np.ones(w) / w, 'valid')[:n]


def delayed(x, d):
    """``x`` delayed by ``d >= 0`` samples (held at ``x[0]`` before: the filters' steady
    start)."""
    return np.concatenate([np.full(d, x[0]), x[:len(x) - d]])


@pytest.mark.parametrize('fs', [10.0, 16.7, 50.0])
def test_band_doses_add_up_to_the_msdv(fs):
    n = int(400 * fs)
    t = np.arange(n) / fs
    sig = {'x': noise(n, fs, 1), 'y': noise(n, fs, 2, 0.4),
           'yaw': 0.1 * noise(n, fs, 3)}
    fid = compare(t, sig, t, sig)
    ref = compute_msdv(t, sig)
    for a, r in fid.axes.items():
        parts = [b.road for b in (r.below, *r.bands, r.above)]
        assert math.sqrt(sum(p * p for p in parts)) == pytest.approx(ref.axes[a].msdv,
                                                                    rel=1e-10)
        assert r.road_msdv == pytest.approx(ref.axes[a].msdv, rel=1e-12)
        assert sum(b.road_share for b in (r.below, *r.bands, r.above)) == pytest.approx(1.0)
        # Wf puts white noise's dose mostly in the 0.125-0.5 Hz octaves
        assert all(b.road_share > 0 for b in r.bands)
        assert sum(b.road_share for b in r.bands[1:4]) > 0.9
    assert fid.road_total == pytest.approx(math.hypot(ref.axes['x'].msdv, ref.axes['y'].msdv))


@pytest.mark.parametrize('centre', OCTAVE_CENTRES_HZ)
def test_a_sine_lands_in_its_octave_band(centre):
    fs = 20.0
    n = int(round(64 / centre * 20 * fs))  # a whole number of periods: no leakage
    t = np.arange(n) / fs
    # a 30 s raised-cosine fade-in: a hard start excites Wf's low-frequency response
    fade = 0.5 - 0.5 * np.cos(np.pi * np.clip(t / 30.0, 0, 1))
    x = fade * np.sin(2 * np.pi * centre * t)
    fid = compare(t, {'x': x}, t, {'x': x}, FidelitySettings(axes=('x',)))
    r = fid.axes['x']
    shares = {b.centre_hz: b.road_share for b in r.bands}
    assert shares[centre] > 0.99, shares
    assert r.below.road_share + r.above.road_share < 0.01


@pytest.mark.parametrize('delay_s', [1.3, -2.0, 0.0, 4.9])
def test_a_delayed_copy_has_its_lag_and_correlation_one(delay_s):
    fs = 10.0
    n = 3000
    t = np.arange(n) / fs
    x = noise(n, fs)
    d = int(round(delay_s * fs))
    # the later one is held at the first value before: its weighted signal is an exact copy
    road, ride = (x, delayed(x, d)) if d >= 0 else (delayed(x, -d), x)
    fid = compare(t, {'x': road}, t, {'x': ride}, FidelitySettings(axes=('x',), max_lag_s=5.0))
    r = fid.axes['x']
    assert r.lag_s == pytest.approx(delay_s, abs=1e-9)
    assert r.correlation == pytest.approx(1.0, abs=1e-9)


def test_the_lag_search_is_bounded():
    fs = 10.0
    n = 3000
    x = noise(n, fs)
    y = delayed(x, 80)  # 8 s: beyond a 5 s bound the copy is not found
    r5, lag5 = best_lag_correlation(x, y, fs, 5.0)
    r10, lag10 = best_lag_correlation(x, y, fs, 10.0)
    assert abs(lag5) <= 5.0 and r5 < 0.5
    assert lag10 == pytest.approx(8.0) and r10 == pytest.approx(1.0)


def test_correlation_is_pearson_at_each_lag():
    fs = 10.0
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=500), rng.normal(size=500)
    b[3:] += 0.7 * a[:-3]
    r, lag = best_lag_correlation(a, b, fs, 1.0)
    assert lag == pytest.approx(0.3)
    assert r == pytest.approx(np.corrcoef(a[:-3], b[3:])[0, 1], rel=1e-10)


def test_a_scaled_copy_gives_exact_ratios():
    fs = 10.0
    n = 4000
    t = np.arange(n) / fs
    road = {'x': noise(n, fs, 1), 'y': noise(n, fs, 2), 'yaw': 0.05 * noise(n, fs, 3)}
    ride = {'x': 0.8 * road['x'], 'y': 1.15 * road['y'], 'yaw': 1.5 * road['yaw']}
    fid = compare(t, road, t, ride)
    for a, k in (('x', 0.8), ('y', 1.15), ('yaw', 1.5)):
        r = fid.axes[a]
        assert r.ratio == pytest.approx(k, rel=1e-10)
        for b in (*r.bands, r.below, r.above):
            assert b.ratio == pytest.approx(k, rel=1e-8)
            assert b.ride_share == pytest.approx(b.road_share, rel=1e-8)
        assert r.running_worst_pct == pytest.approx((k - 1) * 100, rel=1e-8)
        assert r.correlation == pytest.approx(1.0) and r.lag_s == 0.0
    assert fid.total_difference_pct == pytest.approx(
        (math.hypot(0.8 * fid.axes['x'].road_msdv, 1.15 * fid.axes['y'].road_msdv)
         / fid.road_total - 1) * 100)
    checks = {c.name: c for c in check_targets(fid)}
    assert checks['MSDV_x'].met is False and checks['MSDV_y'].met is False
    assert checks['running_x'].met is False and checks['correlation_y'].met is True


def test_running_msdv_against_the_road_and_its_worst_deviation():
    fs = 10.0
    n = 6000  # 10 min
    t = np.arange(n) / fs
    x = noise(n, fs)
    ride = x.copy()
    ride[:1200] *= 3.0  # the first two minutes: 3x the dose, then the same motion
    fid = compare(t, {'x': x}, t, {'x': ride}, FidelitySettings(axes=('x',)))
    r = fid.axes['x']
    ser = msdv_over_time(t, {'x': x}).axes['x']
    # on the 1 s grid the running MSDV is the cumulative one, ending at the record's MSDV
    assert r.running_t_s[-1] == pytest.approx(600.0)
    assert r.running_road[-1] == pytest.approx(r.road_msdv, rel=1e-12)
    assert np.interp(300.0, t + 0.1, ser) == pytest.approx(
        float(np.interp(300.0, r.running_t_s, r.running_road)), rel=1e-9)
    # the worst deviation from 180 s on is at 180 s, where the early excess weighs most
    dev = r.running_deviation_pct()
    assert r.running_worst_at_s == pytest.approx(180.0)
    assert r.running_worst_pct == pytest.approx(dev[r.running_t_s == 180.0][0])
    assert dev[r.running_t_s == 100.0][0] > r.running_worst_pct > dev[-1] > 0


def test_records_of_different_rates_and_lengths():
    fs_road, fs_ride = 50.0, 10.0
    tr = np.arange(int(300 * fs_road)) / fs_road
    x = np.sin(2 * np.pi * 0.2 * tr) + 0.5 * np.sin(2 * np.pi * 0.07 * tr)
    tg = np.arange(int(240 * fs_ride)) / fs_ride + 1000.0  # its own clock, a shorter ride
    g = np.sin(2 * np.pi * 0.2 * (tg - 1000.0)) + 0.5 * np.sin(2 * np.pi * 0.07 * (tg - 1000))
    fid = compare(tr, {'x': x}, tg, {'x': g}, FidelitySettings(axes=('x', 'y')))
    r = fid.axes['x']
    assert fid.missing_axes == ('y',) and fid.road_total == pytest.approx(r.road_msdv)
    assert fid.road_duration_s == pytest.approx(300.0)
    assert fid.ride_duration_s == pytest.approx(240.0)
    assert r.running_t_s[-1] == pytest.approx(240.0)
    # the digital Wf runs about 1.5 samples ahead: 0.15 s at 10 Hz, 0.03 s at 50 Hz
    assert r.correlation > 0.999 and r.lag_s == pytest.approx(-0.1)
    # the same motion: the running MSDV agrees over the common time (rates differ slightly)
    assert abs(r.running_worst_pct) < 1.0


def test_shorter_than_the_running_start_has_no_worst():
    t = np.arange(1000) / 10.0
    x = noise(1000, 10.0)
    r = compare(t, {'x': x}, t, {'x': x}, FidelitySettings(axes=('x',))).axes['x']
    assert r.running_worst_pct is None and r.running_worst_at_s is None
    assert [c.met for c in check_targets(compare(t, {'x': x, 'y': x}, t, {'x': x, 'y': x}))
            if c.name.startswith('running')] == [False, False]


def test_yaw_is_weighted_as_yaw_acceleration():
    fs = 10.0
    t = np.arange(3000) / fs
    r = 0.1 * np.sin(2 * np.pi * 0.1 * t)
    fid = compare(t, {'yaw': r}, t, {'yaw': r})
    assert fid.axes['yaw'].road_msdv == pytest.approx(compute_msdv(t, {'yaw': r}).axes['yaw']
                                                      .msdv, rel=1e-12)
    assert fid.axes['yaw'].unit == 'rad/s^1.5' and fid.road_total is None


def test_to_dict_is_json():
    import json

    t = np.arange(2500) / 10.0
    x = noise(2500, 10.0)
    d = compare(t, {'x': x, 'y': -x}, t, {'x': x, 'y': x}).to_dict(series=True)
    text = json.dumps(d, allow_nan=False)
    assert '"0.25 Hz"' in text and d['axes']['x']['correlation'] == pytest.approx(1.0)
    assert d['axes']['x']['lag_s'] == 0.0 and len(d['axes']['x']['bands']) == 7
    # a ride of the opposite sign correlates only at a spurious lag, far below 1
    assert d['axes']['y']['correlation'] < 0.7
    assert len(d['axes']['x']['running']['t_s']) == 251


def test_bad_input_is_named():
    t = np.arange(100) / 10.0
    x = np.zeros(100)
    bad = x.copy()
    bad[7] = np.nan
    with pytest.raises(InputError, match=r'^ride: signal .x.: expected finite.*index 7'):
        compare(t, {'x': x}, t, {'x': bad})
    with pytest.raises(InputError, match='no axis of x, y, yaw is in both records'):
        compare(t, {'x': x}, t, {'y': x})
    with pytest.raises(InputError, match='^road: time stamps'):
        compare(t[::-1], {'x': x}, t, {'x': x})
    with pytest.raises(SettingsError, match='band_centres_hz'):
        FidelitySettings(band_centres_hz=(0.1, 0.15))
    with pytest.raises(SettingsError, match='axes'):
        FidelitySettings(axes=('q',))


def test_fidelity_rows_defaults_are_the_settings_defaults():
    from motion_sickness.fidelity import FIDELITY_PARAMS
    d = FidelitySettings()
    for row in FIDELITY_PARAMS:
        assert getattr(d, row.field) == row.default, row.name
    with pytest.raises(SettingsError, match=r'max_lag_s .*>= 0'):
        FidelitySettings(max_lag_s=-1.0)
    with pytest.raises(SettingsError, match=r'running_step_s.*> 0'):
        FidelitySettings(running_step_s=0.0)


def test_targets_name_the_failing_band():
    fs = 10.0
    n = 4000
    t = np.arange(n) / fs
    lo = np.sin(2 * np.pi * 0.125 * t)
    hi = 2.0 * np.sin(2 * np.pi * 0.5 * t)
    road = {'x': lo + hi, 'y': lo + hi}
    ride = {'x': lo + 0.5 * hi, 'y': lo + hi}
    checks = {c.name: c for c in check_targets(compare(t, road, t, ride),
                                               FidelityTargets(msdv_pct=50))}
    assert checks['band_x_0.5Hz'].met is False and checks['band_x_0.125Hz'].met is True
    assert checks['band_y_0.5Hz'].met is True
    assert '% of the road' in checks['band_x_0.5Hz'].text
