"""Dose matching on a stand-in planner: the gains make the running dose follow the road's."""

import numpy as np
import pytest

from motion_sickness.fidelity import compare
from mpc_planner_node.dose import BandDoseGain, DoseGain, band_split, limit_boost

TS = 0.1


def _road(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = 8
    return 1.5 * np.convolve(rng.normal(size=n + w), np.ones(w) / w, 'valid')[:n]


def _drive(dose, delivered, n: int, extra=None) -> np.ndarray:
    """Plan ``n`` points with a stand-in planner: point k = delivered * command[k] (+ extra)."""
    plan = np.zeros((2, n))
    for k in range(n):
        dose.update(k, plan[0], plan[1])
        c = dose.command(k, 5)[:, 0]
        plan[:, k] = delivered * c + (0 if extra is None else extra[:, k])
    return plan


@pytest.mark.parametrize('cls', [DoseGain, BandDoseGain])
def test_a_planner_that_delivers_80_percent_gets_the_road_dose(cls):
    n = 3000
    road = (_road(n, 1), _road(n, 2))
    plan = _drive(cls(road, road, TS), 0.8, n)
    t = np.arange(n) * TS
    fid = compare(t, {'x': road[0], 'y': road[1]}, t, {'x': plan[0], 'y': plan[1]})
    for a in ('x', 'y'):
        assert abs(fid.axes[a].difference_pct) < 3, fid.axes[a].difference_pct
        assert abs(fid.axes[a].running_worst_pct) < 6
    # literal tracking loses the 20 %
    lit = _drive(cls(road, road, TS, enabled=False), 0.8, n)
    assert compare(t, {'x': road[0]}, t, {'x': lit[0]}).axes['x'].difference_pct == \
        pytest.approx(-20, abs=0.5)


def test_an_early_excess_is_made_up_later():
    # a motorway: the road's x is quiet for 90 s while the planner adds its own motion (turning
    # and speed keeping on the track), independent of what it is asked
    n = 3600
    road = [_road(n, 1), _road(n, 2)]
    road[0][:900] *= 0.1
    extra = np.zeros((2, n))
    extra[0, :900] = 0.4 * _road(900, 5)
    plan = _drive(DoseGain(tuple(road), tuple(road), TS), 1.0, n, extra)
    t = np.arange(n) * TS
    r = compare(t, {'x': road[0]}, t, {'x': plan[0]}).axes['x']
    dev = r.running_deviation_pct()
    assert dev[r.running_t_s == 90.0][0] > 50  # the excess was there
    # made up within about a minute, and not overshot into a shortfall
    assert abs(r.running_worst_pct) < 15 and abs(r.difference_pct) < 5, (r.running_worst_pct,
                                                                         r.difference_pct)


def test_band_split_adds_up_and_separates():
    t = np.arange(4000) * TS
    x = np.sin(2 * np.pi * 0.0625 * t) + np.sin(2 * np.pi * 0.5 * t)
    parts = band_split(x, 1 / TS, np.array([0.088, 0.177, 0.354, 0.707]))
    assert parts.shape == (5, len(x))
    assert np.allclose(parts.sum(axis=0), x, atol=1e-12)
    assert np.allclose(parts[0], np.sin(2 * np.pi * 0.0625 * t), atol=1e-9)
    assert np.allclose(parts[3], np.sin(2 * np.pi * 0.5 * t), atol=1e-9)


def test_gains_stay_in_bounds_and_start_at_one():
    n = 1500
    road = (_road(n, 1), _road(n, 2))
    dose = DoseGain(road, road, TS, gain_max=1.5, warmup_s=20.0)
    seen = []
    plan = np.zeros((2, n))
    for k in range(n):
        dose.update(k, plan[0], plan[1])
        seen.append(list(dose.gain))
        plan[:, k] = 0.2 * dose.command(k, 5)[:, 0]  # a planner that delivers almost nothing
    seen = np.array(seen)
    assert np.all(seen[:200] == 1.0)
    assert seen.max() == pytest.approx(1.5) and seen.min() >= 1 / 1.5


@pytest.mark.parametrize('cls', [DoseGain, BandDoseGain])
def test_the_gains_never_boost_a_y_beyond_the_limit(cls):
    """A boosted command stops at ``ay_max``; where the reference itself is beyond, it stays."""
    t = np.arange(0, 120, 0.1)
    ay = 4.2 * np.sin(2 * np.pi * t / 20)
    ax = 0.5 * np.sin(2 * np.pi * t / 15)
    dose = cls((ax, ay), (ax, ay), 0.1, gain_max=1.5, ay_max=3.0)
    dose.gain = [1.5, 1.5]
    if cls is BandDoseGain:
        dose.band_gains[:] = 1.5
    cmd = dose.command(0, len(t) - 1)
    big = np.abs(ay) > 3.0
    np.testing.assert_allclose(np.abs(cmd[1][big]), np.abs(ay[big]))  # not cut below |ref|
    small = np.abs(ay) < 1.5
    np.testing.assert_allclose(cmd[1][small], 1.5 * ay[small], atol=1e-6)  # boosted in full
    assert np.max(np.abs(cmd[1])) <= 4.2 + 1e-9 and np.all(np.abs(cmd[1][~big]) <= 3.0 + 1e-9)


def test_limit_boost_caps_only_a_boost_and_keeps_the_sign():
    ref = np.array([2.0, -2.0, 4.0, -4.0, 4.0, 1.0])
    cmd = np.array([3.0, -3.0, 5.0, -5.0, 3.5, 1.2])
    np.testing.assert_allclose(limit_boost(ref, cmd, 2.5),
                               [2.5, -2.5, 4.0, -4.0, 3.5, 1.2])
