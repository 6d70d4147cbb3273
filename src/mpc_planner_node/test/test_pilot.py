"""The pilot correction (mpc_planner_node.pilot) on synthetic signals, without ROS or the MPC.

A synthetic "car" changes the plan it drives the way a path follower does: per frequency band
(it smooths a_y in the 0.25-1 Hz octaves, adds to a_x), and it drifts in time (3 % slow, and it
stands 6 s longer at a stop).  A perfect planner (the plan is its target) makes the loop
closed without the MPC: road -> plan -> ride.  The correction learnt from one pilot must bring
the ride's MSDV per axis to the road's, where the uncorrected ride is 10-25 % off.
"""

import math

import numpy as np
import pytest

from motion_sickness.fidelity import weighted_signals
from mpc_planner_node import pilot, pilot_limits
from mpc_planner_node.reference import Reference
from mpc_planner_node.urban import urban_drive
from road2track_core.plan import TrackPlan

TS = 0.1
FS_RIDE = 50.0
#: the synthetic car's amplitude gain per frequency range (Hz) and axis
CAR = {'x': ((0.0, 0.09, 1.0), (0.09, 0.35, 1.25), (0.35, 5.0, 1.1)),
       'y': ((0.0, 0.09, 0.97), (0.09, 0.7, 0.8), (0.7, 5.0, 0.6))}


def _band_gain(x: np.ndarray, fs: float, table) -> np.ndarray:
    """Apply a piecewise-constant gain over frequency (the whole record's FFT)."""
    z = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    g = np.ones_like(f)
    for lo, hi, k in table:
        g[(f >= lo) & (f < hi)] = k
    return np.fft.irfft(z * g, len(x))


def _road(seed: int, duration_s: float = 600.0) -> Reference:
    d = urban_drive(duration_s, seed=seed, fs_hz=1.0 / TS, noise_mps2=0.0)
    return Reference(d.t_s - d.t_s[0], d.ax_mps2, d.ay_mps2, d.v_mps,
                     ax_raw_mps2=d.ax_mps2, ay_raw_mps2=d.ay_mps2, sources=(f'urban{seed}',))


def _plan(ax: np.ndarray, ay: np.ndarray, plan_id: str = 'p') -> TrackPlan:
    """A plan whose path is a line driven at 5 m/s with a 10 s stop at a third of it."""
    n = len(ax)
    v = np.full(n, 5.0)
    stop = np.zeros(n, dtype=bool)
    stop[n // 3:n // 3 + 100] = True
    v[stop] = 0.0
    s = np.concatenate([[0.0], np.cumsum(v[:-1] * TS)])
    return TrackPlan(t_s=np.arange(n) * TS, x_m=s, y_m=np.zeros(n), psi_rad=np.zeros(n),
                     v_mps=v, ax_mps2=ax, ay_mps2=ay, curvature_1pm=np.zeros(n), stop=stop,
                     ts_s=TS, plan_id=plan_id)


def _drive(plan: TrackPlan, slow: float = 1.03, extra_stop_s: float = 6.0) -> pilot.PilotRun:
    """The synthetic car: the plan's motion through CAR, on its own (drifting) clock, at 50 Hz."""
    tp = plan.t_s
    t_stop = tp[np.flatnonzero(plan.stop)[-1]]
    # the car's time at each plan time: slower throughout, and longer at the stop
    tau = tp * slow + np.where(tp > t_stop, extra_stop_s, 0.0)
    sig = {a: _band_gain(x, 1.0 / TS, CAR[a])
           for a, x in (('x', plan.ax_mps2), ('y', plan.ay_mps2))}
    t = np.arange(-5.0, tau[-1] + 5.0, 1.0 / FS_RIDE)  # standstill before and after
    t_plan = np.interp(t, tau, tp)
    moving = np.interp(t_plan, tp, plan.v_mps) * (t >= 0) * (t <= tau[-1])

    def on(x):
        return np.interp(t_plan, tp, x) * ((t >= 0) & (t <= tau[-1]))

    # the signal is stretched with the car's clock: its energy grows by the stretch, the dose
    # a slower car really gives
    return pilot.PilotRun('synthetic', plan, t, on(sig['x']), on(sig['y']), moving / slow,
                          np.interp(t_plan, tp, plan.x_m), np.zeros_like(t), np.zeros_like(t))


def _msdv(t: np.ndarray, x: np.ndarray) -> float:
    w = weighted_signals(t, {'x': x}).signals['x']
    return math.sqrt(float(np.dot(w, w)) * (t[1] - t[0]))


def _errors(road: Reference, run: pilot.PilotRun) -> dict[str, float]:
    """The ride's MSDV against the road's, per axis [%]."""
    return {a: 100 * (_msdv(run.t_s, getattr(run, 'a' + a)) / _msdv(road.t_s, r) - 1)
            for a, r in (('x', road.ax_raw_mps2), ('y', road.ay_raw_mps2))}


@pytest.mark.parametrize('seed', [1, 7])
def test_one_pilot_brings_the_ride_to_the_road_dose(seed):
    road = _road(seed)
    run1 = _drive(_plan(road.ax_raw_mps2, road.ay_raw_mps2, 'uncorrected'))
    before = _errors(road, run1)
    assert before['y'] < -10 and before['x'] > 10, before  # the car changes the dose
    corr = pilot.correction_from_pilots(road, [run1])
    fixed = corr.apply(road)
    run2 = _drive(_plan(fixed.ax_mps2, fixed.ay_mps2, 'corrected'))
    after = _errors(road, run2)
    for a in ('x', 'y'):
        assert abs(after[a]) < 3.0, (a, before, after)
        assert abs(after[a]) < abs(before[a]) / 4
    # the correction is per band: a_y is boosted where the car smooths it (1 / 0.8 at
    # 0.125 Hz, the band with most of the dose), a_x is left alone where the car is true
    assert corr.summary()['axes']['y']['bands']['0.125 Hz']['gain_median'] == pytest.approx(
        1 / 0.8, rel=0.05)
    assert corr.summary()['axes']['x']['bands']['0.0625 Hz']['gain_median'] == pytest.approx(
        1.0, abs=0.05)
    # and the ride it expects is the ride it gets
    exp = pilot.expected_ride(_plan(fixed.ax_mps2, fixed.ay_mps2), corr)
    for a in ('x', 'y'):
        got = _msdv(run2.t_s, getattr(run2, 'a' + a))
        assert exp[a] == pytest.approx(got, rel=0.03), a


def test_a_second_pilot_corrects_what_the_first_could_not_know():
    """A car whose loss grows with the motion (a_y saturates): the second pilot learns it."""
    road = _road(3)

    def saturating(plan):
        run = _drive(plan)
        y = run.ay
        return pilot.PilotRun(run.source, plan, run.t_s, run.ax, 3.0 * np.tanh(y / 3.0),
                              run.speed, run.x_m, run.y_m, run.yaw_rate)

    run1 = saturating(_plan(road.ax_raw_mps2, road.ay_raw_mps2, 'p0'))
    c1 = pilot.correction_from_pilots(road, [run1])
    f1 = c1.apply(road)
    run2 = saturating(_plan(f1.ax_mps2, f1.ay_mps2, 'p1'))
    c2 = pilot.correction_from_pilots(road, [run1, run2])
    f2 = c2.apply(road)
    run3 = saturating(_plan(f2.ax_mps2, f2.ay_mps2, 'p2'))
    e1, e2, e3 = (abs(_errors(road, r)['y']) for r in (run1, run2, run3))
    assert e3 < e2 < e1, (e1, e2, e3)  # measured 24.8, 3.9, 1.2 %
    assert e2 < 5.0 and e3 < 2.0


def test_the_gains_stay_in_their_bounds():
    road = _road(2)
    run = _drive(_plan(road.ax_raw_mps2, road.ay_raw_mps2))
    weak = pilot.PilotRun(run.source, run.plan, run.t_s, run.ax * 0.3, run.ay * 3.0, run.speed,
                          run.x_m, run.y_m, run.yaw_rate)
    s = pilot.PilotSettings(gain_max=1.3)
    corr = pilot.correction_from_pilots(road, [weak], s)
    assert corr.gains['x'].max() == pytest.approx(1.3)
    assert corr.gains['y'].min() == pytest.approx(1 / 1.3)
    for g in corr.gains.values():
        assert g.min() >= 1 / 1.3 - 1e-12 and g.max() <= 1.3 + 1e-12


def test_the_settings_defaults_and_limits_are_their_rows():
    from dataclasses import asdict

    assert asdict(pilot.PilotSettings()) == {row.field: row.default for row in pilot.PILOT_PARAMS}
    with pytest.raises(pilot.PilotError, match=r'^pilot settings: frame_s: expected >= 10, '
                                               r'got 5 \(range 10 to 600\)$'):
        pilot.PilotSettings(frame_s=5.0)
    with pytest.raises(pilot.PilotError, match=r'^pilot settings: headroom: expected <= 1, '):
        pilot.PilotSettings(headroom=1.5)
    with pytest.raises(pilot.PilotError, match=r'^pilot settings: gain_max: expected a finite'):
        pilot.PilotSettings(gain_max=math.nan)
    with pytest.raises(pilot.PilotError, match=r'^pilot settings: min_match: expected float'):
        pilot.PilotSettings(min_match='high')


def test_no_correction_changes_nothing():
    road = _road(4)
    corr = pilot.Correction.none(len(road.t_s), TS, pilot.PilotSettings())
    out = corr.apply(road)
    np.testing.assert_allclose(out.ax_mps2, road.ax_raw_mps2, atol=1e-9)
    np.testing.assert_allclose(out.ay_mps2, road.ay_raw_mps2, atol=1e-9)


def test_the_ride_is_matched_to_the_plan_by_position_not_by_clock():
    road = _road(5)
    run = _drive(_plan(road.ax_raw_mps2, road.ay_raw_mps2), slow=1.05, extra_stop_s=15.0)
    prog = pilot.plan_progress(run, pilot.PilotSettings())
    inside = (run.t_s > 1) & (run.t_s < run.t_s[-1] - 10)
    # where the car is, the plan index whose point is there
    want = np.interp(run.x_m[inside], run.plan.x_m[~run.plan.stop],
                     np.flatnonzero(~run.plan.stop))
    x_stop = run.plan.x_m[run.plan.stop][0]  # both sides of the stop are at its place
    moving = (run.speed[inside] > 1) & (np.abs(run.x_m[inside] - x_stop) > 1.0)
    assert np.max(np.abs(prog[inside][moving] - want[moving])) <= 1.0
    assert np.all(np.diff(prog) >= 0)


def test_a_run_of_another_reference_or_plan_is_refused():
    road = _road(1)
    other = _road(9)
    s = pilot.PilotSettings()
    run = _drive(_plan(other.ax_raw_mps2, other.ay_raw_mps2, 'other-route'))
    with pytest.raises(pilot.PilotError, match='another reference'):
        pilot.check_plan_of_reference(run, road, s)
    short = _road(1, 300.0)
    with pytest.raises(pilot.PilotError, match='another --duration'):
        pilot.check_plan_of_reference(_drive(_plan(short.ax_raw_mps2, short.ay_raw_mps2)),
                                      road, s)
    run1 = _drive(_plan(road.ax_raw_mps2, road.ay_raw_mps2))
    with pytest.raises(pilot.PilotError, match='same plan'):
        pilot.correction_from_pilots(road, [run1, run1])


def test_a_run_that_stopped_early_is_refused():
    road = _road(1)
    run = _drive(_plan(road.ax_raw_mps2, road.ay_raw_mps2))
    keep = run.t_s < run.t_s[-1] * 0.6
    cut = pilot.PilotRun(run.source, run.plan, *(getattr(run, f)[keep] for f in
                                                 ('t_s', 'ax', 'ay', 'speed', 'x_m', 'y_m',
                                                  'yaw_rate')))
    with pytest.raises(pilot.PilotError, match='drove (5[5-9]|6[0-5])% of its plan'):
        pilot.correction_from_pilots(road, [cut])


def test_the_correction_never_boosts_beyond_the_vehicles_limits():
    road = _road(6)
    run = _drive(_plan(road.ax_raw_mps2, road.ay_raw_mps2))
    weak = pilot.PilotRun(run.source, run.plan, run.t_s, run.ax, run.ay * 0.5, run.speed,
                          run.x_m, run.y_m, run.yaw_rate)
    s = pilot.PilotSettings(max_abs_ay_mps2=2.0, headroom=0.8)
    fixed = pilot.correction_from_pilots(road, [weak], s).apply(road)
    raw = np.abs(road.ay_raw_mps2)
    assert np.max(np.abs(fixed.ay_mps2)) > 1.5  # boosted (1.5x) where the road is gentle
    assert np.all(np.abs(fixed.ay_mps2) <= np.maximum(raw, 1.6) + 1e-9)
    loud = _plan(road.ax_raw_mps2, road.ay_raw_mps2 * 0 + 2.5)
    (msg,) = pilot.limit_violations(loud, s)
    assert 'a_y' in msg and '2.500' in msg
    assert pilot.limit_violations(_plan(road.ax_raw_mps2 * 0, road.ay_raw_mps2 * 0), s) == []


def test_the_ride_outside_the_plan_is_left_room_for():
    """A car that brakes hard after the plan's end: the whole recording meets the road."""
    road = _road(1)

    def braking(plan):
        run = _drive(plan)
        end = run.t_s[np.flatnonzero(run.speed > 0)[-1]]
        ax = run.ax - 2.5 * ((run.t_s > end + 0.5) & (run.t_s < end + 2.0))
        return pilot.PilotRun(run.source, plan, run.t_s, ax, run.ay, run.speed, run.x_m,
                              run.y_m, run.yaw_rate)

    run1 = braking(_plan(road.ax_raw_mps2, road.ay_raw_mps2, 'p0'))
    corr = pilot.correction_from_pilots(road, [run1])
    share = corr.summary()['axes']['x']['outside_plan_share_pct']
    assert 0.5 < share <= 100 * pilot.MAX_REST_SHARE
    fixed = corr.apply(road)
    run2 = braking(_plan(fixed.ax_mps2, fixed.ay_mps2, 'p1'))
    whole = _errors(road, run2)['x']
    during = pilot.ride_during_plan(run2)['x'] / _msdv(road.t_s, road.ax_raw_mps2) * 100 - 100
    assert abs(whole) < 3.0, (whole, during, share)
    assert during < whole - 0.2  # the plan's ride left room for the stop after it


def test_a_plan_off_the_margin_halves_the_boost_only_near_it_first():
    """Frames of 60 s, 30 s apart: points off the margin at 200-210 s halve the boost in the
    frames that overlap 155-210 s (centred at 150-240 s), and nowhere else."""
    corr = pilot.Correction.none(3000, 0.1, pilot.PilotSettings())
    for a in pilot.AXES:
        corr.gains[a][:] = 1.5
        corr.gains[a][2, :] = 0.8   # a cut stays a cut, halved in the log too
    pilot_limits._halve_boost_near(corr, np.array([200.0, 205.0, 210.0]))
    centres = np.arange(corr.gains['x'].shape[1]) * 30.0
    near = (centres > 155.0 - 30.0) & (centres < 210.0 + 30.0)
    assert list(centres[near]) == [150.0, 180.0, 210.0]
    for a in pilot.AXES:
        g = corr.gains[a]
        np.testing.assert_allclose(g[0, near], math.sqrt(1.5))
        np.testing.assert_allclose(g[2, near], math.sqrt(0.8))
        np.testing.assert_allclose(g[0, ~near], 1.5)
        np.testing.assert_allclose(g[2, ~near], 0.8)


def test_a_corrected_plan_off_the_margin_is_made_again_with_less_boost_near_it_then_everywhere(
        monkeypatch):
    """The re-plan sequence of ``_plan_within_limits``, with the planner replaced by one whose
    plans all leave the margin at t = 200 s: half the boost near it, then everywhere, and the
    best plan is kept (here the last, as every one is equally bad)."""
    from types import SimpleNamespace

    from mpc_planner_node.config import PlannerConfig

    ref = pilot.preprocess(_road(1, 300.0), 0.1)
    corr = pilot.Correction.none(len(ref.t_s), 0.1, pilot.PilotSettings())
    for a in pilot.AXES:
        corr.gains[a][:] = 1.5
    seen = []

    def fake_plan(refs, cfg, **kw):
        seen.append({a: g.copy() for a, g in corr.gains.items()})
        t = ref.t_s
        x = np.full(len(t), 50.0)
        x[(t > 199.5) & (t < 200.5)] = 0.5   # 0.5 m from the left edge: inside the margin
        plan = SimpleNamespace(t_s=t, x_m=x, y_m=np.full(len(t), 35.0),
                               ax_mps2=np.zeros(len(t)), ay_mps2=np.zeros(len(t)))
        return SimpleNamespace(result=SimpleNamespace(plan=plan), report={
            'violations': ['10 point(s) closer than the 1 m margin to an edge (...)']})

    monkeypatch.setattr(pilot_limits, 'plan_references', fake_plan)
    _, info = pilot_limits.plan_within_limits(ref, corr, PlannerConfig(), 'p', None)
    assert info['plans'] == 3 and len(seen) == 3
    centres = np.arange(seen[0]['x'].shape[1]) * 30.0
    near = (centres > 155.0 - 30.0) & (centres < 200.5 + 30.0)
    assert np.all(seen[0]['x'] == 1.5)
    np.testing.assert_allclose(seen[1]['x'][:, near], math.sqrt(1.5))   # near it first
    np.testing.assert_allclose(seen[1]['x'][:, ~near], 1.5)
    np.testing.assert_allclose(seen[2]['x'][:, near], 1.5 ** 0.25)      # then everywhere
    np.testing.assert_allclose(seen[2]['x'][:, ~near], math.sqrt(1.5))
