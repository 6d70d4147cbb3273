import numpy as np
import pytest
from scipy import signal

from motion_sickness.errors import InputError, SampleRateError
from motion_sickness.filters import paper_lowpass, paper_lowpass_sos, weight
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


def test_paper_lowpass_is_zero_phase_and_keeps_dc():
    fs = 10.0
    t = np.arange(6000) / fs
    slow = np.sin(2 * np.pi * 0.01 * t)
    fast = np.sin(2 * np.pi * 2.5 * t)
    y = paper_lowpass(3.0 + slow + fast, fs)
    mid = slice(1000, 5000)
    np.testing.assert_allclose(y[mid], 3.0 + slow[mid], atol=2e-3)  # no lag, fast removed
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
