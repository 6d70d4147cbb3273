import numpy as np
import pytest

from motion_sickness import weighting as W
from motion_sickness.errors import SampleRateError, SettingsError


@pytest.mark.parametrize('fs', [10.0, 50.0, 100.0])
@pytest.mark.parametrize('rotational', [False, True])
def test_wf_digital_matches_analog_at_third_octaves(fs, rotational):
    f = W.third_octave_bands(0.02, 2.0)
    assert len(f) == 21 and f[0] == pytest.approx(0.01995, rel=1e-3)
    sos = W.design_sos('wf', fs, rotational)
    err = np.abs(W.digital_response(sos, f, fs)) / np.abs(W.analog_response('wf', f, rotational))
    assert np.max(np.abs(err - 1)) < 0.005


@pytest.mark.parametrize('fs', [10.0, 20.0, 200.0, 1000.0])
def test_wf_other_rates(fs):
    f = W.third_octave_bands(0.02, 2.0)
    sos = W.design_sos('wf', fs)
    err = np.abs(W.digital_response(sos, f, fs)) / np.abs(W.analog_response('wf', f))
    assert np.max(np.abs(err - 1)) < 0.005


@pytest.mark.parametrize('name', ['wd', 'wk', 'wc', 'we'])
@pytest.mark.parametrize('fs', [10.0, 50.0, 100.0, 1000.0])
def test_other_weightings_in_their_band(name, fs):
    f = W.third_octave_bands(0.5, min(80.0, 0.3 * fs))
    for rot in (False, True):
        sos = W.design_sos(name, fs, rot)
        err = np.abs(W.digital_response(sos, f, fs)) / np.abs(W.analog_response(name, f, rot))
        assert np.max(np.abs(err - 1)) < 0.005, (name, fs, rot)


def test_analog_wf_matches_iso_table():
    # ISO 2631-1:1997 Table 3, Wf factors x 1000 at nominal one-third-octave bands
    table = {0.1: 695, 0.125: 895, 0.16: 1006, 0.2: 992, 0.25: 854, 0.315: 619, 0.5: 224,
             0.63: 116, 1.0: 23.5}
    exact = {k: 10 ** (round(10 * np.log10(k)) / 10) for k in table}
    for nominal, value in table.items():
        got = abs(W.analog_response('wf', exact[nominal])) * 1000
        assert got == pytest.approx(value, rel=0.015), nominal


def test_analog_wk_wd_match_iso_table():
    assert abs(W.analog_response('wk', 10 ** 0.8)) == pytest.approx(1.054, rel=0.01)  # 6.3 Hz
    assert abs(W.analog_response('wk', 1.0)) == pytest.approx(0.482, rel=0.01)
    assert abs(W.analog_response('wd', 1.0)) == pytest.approx(1.011, rel=0.01)
    assert abs(W.analog_response('wd', 10 ** 0.9)) == pytest.approx(0.253, rel=0.01)  # 8 Hz


@pytest.mark.parametrize('fs', [10.0, 50.0, 1000.0])
def test_filters_are_stable_and_reject_dc(fs):
    for name in ('wf', 'wd', 'wk'):
        for rot in (False, True):
            sos = W.design_sos(name, fs, rot)
            assert sos.shape[1] == 6 and np.all(sos[:, 3] == 1.0)
            for row in sos:
                assert np.all(np.abs(np.roots(row[3:])) < 1.0)
            assert abs(W.digital_response(sos, 0.0, fs)) < 1e-9


def test_rotational_is_derivative():
    f = np.array([0.1, 0.2, 0.5])
    ratio = W.analog_response('wf', f, True) / W.analog_response('wf', f)
    np.testing.assert_allclose(ratio, 2j * np.pi * f)


def test_bad_names_and_rates():
    with pytest.raises(SettingsError, match='weighting: expected one of'):
        W.design_sos('wx', 50.0)
    with pytest.raises(SampleRateError, match='10 Hz to 1000 Hz'):
        W.design_sos('wf', 5.0)
    with pytest.raises(SampleRateError):
        W.design_sos('wf', float('nan'))
    assert W.check_weighting(' WF ') == 'wf'


def test_every_rate_in_range_designs_stable_accurate_filters():
    rates = np.unique(np.concatenate([np.geomspace(10, 1000, 17), [12.5, 25, 33.333, 64, 256]]))
    for fs in rates:
        for name in W.WEIGHTING_NAMES:
            f = W.third_octave_bands(0.02, 2.0) if name == 'wf' else \
                W.third_octave_bands(0.5, min(80.0, 0.3 * fs))
            for rot in (False, True):
                sos = W.design_sos(name, fs, rot)
                for row in sos:
                    assert np.all(np.abs(np.roots(row[3:])) < 1.0), (name, fs, rot)
                err = np.abs(W.digital_response(sos, f, fs)) / np.abs(
                    W.analog_response(name, f, rot)) - 1
                assert np.max(np.abs(err)) < 0.005, (name, fs, rot)
