import numpy as np
import pytest
from scipy import signal

from motion_sickness.errors import InputError, SampleRateError
from motion_sickness.filters import (
    DEFAULT_LOWPASS,
    kept_share,
    lowpass_response,
    paper_lowpass,
    paper_lowpass_fir,
    paper_lowpass_sos,
    remove_drift,
    weight,
)
from motion_sickness.io import load_csv, resample_uniform
from motion_sickness.msdv import compute_msdv
from motion_sickness.spectra import amplitude_spectrum, weighted_amplitude_spectrum


@pytest.mark.parametrize('match', ['stopband', 'passband'])
def test_paper_lowpass_meets_table(match):
    sos = paper_lowpass_sos(10.0, match=match)
    assert len(sos) == 3  # 6th order Butterworth
    _, h = signal.sosfreqz(sos, worN=[0.05, 2.0, 4.0], fs=10.0)
    db = 20 * np.log10(np.abs(h))
    assert db[0] >= -0.01 - 1e-9
    assert db[1] <= -160 + 1e-6 and db[2] < db[1]


@pytest.mark.parametrize('fs', [10.0, 20.0, 50.0])
def test_equiripple_lowpass_meets_table(fs):
    taps = paper_lowpass_fir(fs)
    np.testing.assert_allclose(taps, taps[::-1])  # linear phase (symmetric)
    w, h = signal.freqz(taps, worN=np.linspace(0, fs / 2, 40001), fs=fs)
    db = 20 * np.log10(np.maximum(np.abs(h), 1e-300))
    passband = db[w <= 0.05]
    assert passband.max() - passband.min() <= 0.01  # ripple, one pass
    assert db[w >= 2.0].max() <= -160.0  # attenuation, one pass


def test_default_lowpass_keeps_the_motion_sickness_band():
    # zero-phase gain of the default (equiripple) design against its specification: at most
    # 0.02 dB (two passes of 0.01) down at the passband edge, at least 320 dB down at the
    # stopband edge, and the Wf band (0.08-0.63 Hz) kept: where Wf peaks (0.16 Hz) within
    # 0.5 dB, 0.4 Hz within 3 dB, 0.63 Hz within 10 dB
    assert DEFAULT_LOWPASS == 'equiripple'
    f = np.array([0.05, 0.16, 0.4, 0.63, 2.0])
    db = 20 * np.log10(lowpass_response(f, 10.0))  # zero-phase amplitude gain [dB]
    assert db[0] >= -0.02
    assert db[1] >= -0.5
    assert db[2] >= -3.0
    assert db[3] >= -10.0
    assert db[4] <= -320.0
    assert np.all(np.diff(db) < 0)
    # the Butterworth reading of the same table removes the band (corner 0.107 Hz)
    bw = 20 * np.log10(lowpass_response(f, 10.0, design='butterworth'))
    assert bw[0] >= -0.02 and bw[4] <= -320.0 + 1e-6
    assert bw[1] < -6.0 and bw[2] < -60.0


def test_lowpass_response_matches_the_filtered_signal():
    fs = 10.0
    t = np.arange(20000) / fs
    for f0 in (0.16, 0.4):
        x = np.sin(2 * np.pi * f0 * t)
        for design in ('equiripple', 'butterworth'):
            y = paper_lowpass(x, fs, design=design)
            mid = slice(2000, 18000)
            gain = np.sqrt(np.mean(y[mid] ** 2) / np.mean(x[mid] ** 2))
            assert gain == pytest.approx(float(lowpass_response(f0, fs, design=design)[0]),
                                         rel=2e-3)


def test_lowpass_design_is_checked():
    from motion_sickness.errors import SettingsError

    with pytest.raises(SettingsError, match='design must be one of'):
        paper_lowpass(np.zeros(1000), design='chebyshev')


def test_remove_drift_removes_offsets_and_keeps_msdv():
    fs = 10.0
    t = np.arange(6000) / fs
    motion = 0.8 * np.sin(2 * np.pi * 0.2 * t)
    tilt = -0.3 + 0.5 * (t > 300)  # a constant offset, then a step (a hill)
    y = remove_drift(motion + tilt, fs)
    assert abs(np.mean(y[1000:2900])) < 0.02 and abs(np.mean(y[3500:5900])) < 0.02
    m_in = compute_msdv(t, {'x': motion}).axes['x'].msdv
    m_out = compute_msdv(t, {'x': remove_drift(motion, fs)}).axes['x'].msdv
    assert m_out == pytest.approx(m_in, rel=1e-3)
    np.testing.assert_array_equal(remove_drift(motion, fs, 0.0), motion)


def test_kept_share():
    assert kept_share(10.0, 9.0) == pytest.approx(0.9)
    assert kept_share(0.0, 1.0) is None
    assert kept_share(1.0, float('nan')) is None


@pytest.mark.parametrize('design', ['equiripple', 'butterworth'])
def test_paper_lowpass_is_zero_phase_and_keeps_dc(design):
    fs = 10.0
    t = np.arange(6000) / fs
    slow = np.sin(2 * np.pi * 0.01 * t)
    fast = np.sin(2 * np.pi * 2.5 * t)
    y = paper_lowpass(3.0 + slow + fast, fs, design=design)
    mid = slice(1000, 5000)
    # no lag, fast removed; the passband ripple (2 x 0.01 dB: 0.23 %) is the only error
    np.testing.assert_allclose(y[mid], 3.0 + slow[mid], rtol=2.4e-3, atol=1e-6)
    y2 = paper_lowpass(np.stack([slow, slow]), fs, axis=1)
    np.testing.assert_allclose(y2[0], y2[1])


def test_paper_lowpass_bad_input():
    with pytest.raises(InputError, match='finite'):
        paper_lowpass(np.array([0.0, np.nan] * 50))
    with pytest.raises(InputError, match='more than'):
        paper_lowpass(np.zeros(10))
    with pytest.raises(SampleRateError, match='Nyquist'):
        paper_lowpass(np.zeros(1000), fs=3.0)


def test_amplitude_spectrum_of_sine():
    fs, n = 50.0, 5000
    t = np.arange(n) / fs
    f, a = amplitude_spectrum(0.5 + 2.0 * np.sin(2 * np.pi * 0.2 * t), fs)
    assert f[1] == pytest.approx(0.01) and a[0] == pytest.approx(0.5)
    k = int(np.argmax(a[1:])) + 1
    assert f[k] == pytest.approx(0.2) and a[k] == pytest.approx(2.0)
    f2, a2 = amplitude_spectrum(2.0 * np.sin(2 * np.pi * 0.2 * t), fs, differentiate=True)
    assert a2[k] == pytest.approx(2.0 * 2 * np.pi * 0.2)


def test_weighted_spectrum_agrees_with_msdv():
    fs = 50.0
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=30000)) * 0.01
    t = np.arange(len(x)) / fs
    f, a = weighted_amplitude_spectrum(x, fs)
    rms_spec = np.sqrt(a[0] ** 2 + np.sum(a[1:-1] ** 2) / 2 + a[-1] ** 2)
    assert rms_spec == pytest.approx(compute_msdv(t, {'x': x}).axes['x'].rms, rel=1e-9)
    assert np.allclose(weight(x, fs)[:5], weight(x, fs, initial='steady')[:5])


def test_csv_loader(tmp_path):
    p = tmp_path / 'drive.csv'
    p.write_text('# on-road\nt,ax,ay,yaw_rate,v\n0.0,0.1,0.2,0.01,5\n0.02,0.2,0.1,0.02,5\n')
    t, sig = load_csv(p)
    assert list(sig) == ['x', 'y', 'yaw'] and t[1] == 0.02 and sig['yaw'][1] == 0.02
    bad = tmp_path / 'g.csv'
    bad.write_text('t,ax_g\n0,1\n')
    with pytest.raises(InputError, match="unknown column 'ax_g'"):
        load_csv(bad)
    bad.write_text('t,ax\n0,1\n0.02,x\n')
    with pytest.raises(InputError, match="line 3, column 'ax'"):
        load_csv(bad)
    with pytest.raises(FileNotFoundError):
        load_csv(tmp_path / 'none.csv')


def test_resample_uniform():
    rng = np.random.default_rng(0)
    t = np.arange(0, 20, 0.02) + rng.uniform(-0.004, 0.004, 1000)
    t.sort()
    grid, sig = resample_uniform(t, {'x': 2 * t})
    assert np.allclose(np.diff(grid), 0.02) and np.allclose(sig['x'], 2 * grid)
    with pytest.raises(InputError, match='a gap of 2'):
        resample_uniform(np.array([0.0, 0.02, 2.02]), {'x': np.zeros(3)})
