"""The acceptance test: plan a few minutes of an urban drive and check every guarantee."""

import math

import numpy as np
import pytest

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.fidelity import fidelity_report, format_report, plot
from mpc_planner_node.planner import (
    PHASE_BRAKE,
    PHASE_MPC,
    PHASE_PULL_AWAY,
    PHASE_STOP,
    _stop_profile,
    check_plan,
)
from mpc_planner_node.reference import Reference, preprocess
from mpc_planner_node.urban import urban_drive
from road2track_core.vehicle import IAX, IDELTA, IVX, rk4_step

DURATION_S = 180.0
SEED = 12  # two standstills; MSDV_y / MSDV_x ~ 1.9 as on the paper's route


@pytest.fixture(scope='module')
def planned():
    from mpc_planner_node.planner import plan_reference
    d = urban_drive(DURATION_S, seed=SEED)
    ref = preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps,
                               sources=('urban',)), 0.1)
    cfg = PlannerConfig()
    seen = []
    result = plan_reference(ref, cfg, progress=lambda a, b: seen.append((a, b)))
    return cfg, ref, result, seen


def test_a_point_inside_the_margin_is_named_and_found(planned):
    """check_plan and the pilot's re-plan read the same points (planner.margin_points)."""
    import dataclasses

    from mpc_planner_node.planner import margin_points

    cfg, _, r, _ = planned
    x = r.plan.x_m.copy()
    x[100:103] = 0.5   # 0.5 m from the left edge: inside the 1 m margin
    bad = dataclasses.replace(r.plan, x_m=x)
    assert list(margin_points(bad, cfg)) == [100, 101, 102]
    assert list(margin_points(r.plan, cfg)) == []
    (v,) = [v for v in check_plan(bad, r.phase, cfg) if 'margin' in v]
    assert v.startswith('3 point(s) closer than the 1 m margin to an edge (first at t = 10.0 s')
    assert '0.500 m from the nearest edge, inside its margin' in v
    x[100:103] = -2.0   # past the edge: outside
    (v,) = [v for v in check_plan(dataclasses.replace(r.plan, x_m=x), r.phase, cfg)
            if 'margin' in v]
    assert '2.000 m from the nearest edge, outside the area' in v


def test_plan_is_inside_the_track_with_margin(planned):
    cfg, _, r, _ = planned
    p, m = r.plan, cfg.track.margin_m
    assert p.x_m.min() >= m and p.x_m.max() <= cfg.track.length_x_m - m
    assert p.y_m.min() >= m and p.y_m.max() <= cfg.track.width_y_m - m
    assert r.stats.violations == []
    assert check_plan(p, r.phase, cfg) == []
    assert np.all(np.abs(p.psi_rad) <= np.pi)
    # the heading points along the path (the car drives forwards)
    d = np.diff(np.c_[p.x_m, p.y_m], axis=0)
    moving = np.hypot(*d.T) > 0.05
    along = np.cos(np.arctan2(d[:, 1], d[:, 0]) - p.psi_rad[:-1])
    assert np.all(along[moving] > 0.9)


def test_state_and_input_bounds(planned):
    cfg, _, r, _ = planned
    b = cfg.bounds
    driving = r.phase == PHASE_MPC
    v = r.plan.v_mps
    assert v[driving].min() >= b.vx_min_mps - 1e-6 and v.max() <= b.vx_max_mps + 1e-6
    assert np.abs(r.states[:, IDELTA]).max() <= math.radians(b.delta_max_deg) + 1e-6
    ax = r.states[driving, IAX]
    assert ax.min() >= b.ax_min_mps2 - 1e-6 and ax.max() <= b.ax_max_mps2 + 1e-6
    # steering rate and jerk between consecutive MPC points respect the input bounds
    both = driving[:-1] & driving[1:]
    ddelta = np.diff(r.states[:, IDELTA])[both] / 0.1
    dax = np.diff(r.states[:, IAX])[both] / 0.1
    assert np.abs(ddelta).max() <= math.radians(b.ddelta_max_degps) + 1e-6
    assert dax.min() >= b.dax_min_mps3 - 1e-6 and dax.max() <= b.dax_max_mps3 + 1e-6


def test_constant_time_grid_aligned_with_the_reference(planned):
    _, ref, r, _ = planned
    np.testing.assert_allclose(np.diff(r.plan.t_s), 0.1, atol=1e-12)
    assert len(r.plan) == len(ref.t_s) == int(DURATION_S / 0.1) + 1


def test_no_failed_steps_and_the_time_is_measured(planned):
    _, _, r, seen = planned
    s = r.stats
    assert s.failed_steps == 0 and s.fallback_steps == 0
    assert s.mpc_steps == len(s.step_time_s) > 0
    assert seen[0] == (0, len(r.plan)) and seen[-1] == (len(r.plan), len(r.plan))


def test_msdv_y_within_15_percent_of_the_reference(planned):
    cfg, _, r, _ = planned
    rep = fidelity_report(r, cfg, ['urban'])
    assert abs(rep['msdv_mps1_5']['y']['difference_pct']) < 15.0, format_report(rep)
    assert rep['msdv_mps1_5']['x']['generated'] > 0
    assert rep['track']['min_edge_distance_m'] >= cfg.track.margin_m
    assert rep['tracking_rms']['ay_mps2'] < 0.5


def test_standstills_are_inserted_as_the_paper_describes(planned):
    cfg, ref, r, _ = planned
    assert r.stats.stops_found >= 1 and r.stats.stops_inserted == r.stats.stops_found
    ev = r.stops[0]
    stop = np.flatnonzero(r.phase == PHASE_STOP)
    assert stop.size and np.all(r.plan.v_mps[stop] == 0) and np.all(r.plan.stop[stop])
    # the car stands still (same point) and for the reference's standstill (to 0.1 s)
    first = stop[stop < ev.t_end_s * 10 + 5]
    assert np.ptp(r.plan.x_m[first]) < 1e-9 and np.ptp(r.plan.y_m[first]) < 1e-9
    t_rest = r.plan.t_s[first[0]]
    assert abs(t_rest - ev.t_start_s) <= 0.15
    assert abs(r.plan.t_s[first[-1]] + 0.1 - ev.t_end_s) <= 0.15
    # constant deceleration before, constant acceleration after
    brake = np.flatnonzero(r.phase == PHASE_BRAKE)
    pull = np.flatnonzero(r.phase == PHASE_PULL_AWAY)
    assert brake.size and pull.size
    b0 = brake[brake < first[0]]
    assert np.ptp(r.plan.ax_mps2[b0]) < 1e-9 and r.plan.ax_mps2[b0[0]] < 0
    dv = np.diff(r.plan.v_mps[np.r_[b0[0] - 1, b0]])
    np.testing.assert_allclose(dv, r.plan.ax_mps2[b0[0]] * 0.1, atol=1e-9)
    # distance travelled while braking matches the speed profile (v T + a T^2 / 2)
    xy = np.c_[r.plan.x_m, r.plan.y_m]
    seg = np.r_[b0[0] - 1, b0]
    travelled = np.sum(np.hypot(*np.diff(xy[seg], axis=0).T))
    v0 = r.plan.v_mps[b0[0] - 1]
    assert travelled == pytest.approx(v0 ** 2 / (2 * -r.plan.ax_mps2[b0[0]]), rel=0.05)


def test_mpc_points_follow_the_vehicle_model(planned):
    cfg, _, r, _ = planned
    k = int(np.flatnonzero((r.phase[:-1] == PHASE_MPC) & (r.phase[1:] == PHASE_MPC))[100])
    x0, x1 = r.states[k], r.states[k + 1]
    u = np.array([(x1[IDELTA] - x0[IDELTA]) / 0.1, (x1[IAX] - x0[IAX]) / 0.1])
    np.testing.assert_allclose(rk4_step(x0, u, cfg.vehicle, 0.1), x1, atol=1e-6)
    assert x1[IVX] >= 1.0


def test_figure(planned, tmp_path):
    cfg, _, r, _ = planned
    path = plot(r, cfg, tmp_path / 'fig.png')
    assert path.stat().st_size > 20_000 and path.read_bytes()[:4] == b'\x89PNG'


def test_stop_profile_rounds_the_time_to_the_step():
    v, a = _stop_profile(3.0, 0.0, 1.4, 0.1)   # 3 / 1.4 = 2.14 s -> 2.1 s, a = -1.4286
    assert len(v) == 21 and v[-1] == 0.0
    assert a == pytest.approx(-3.0 / 2.1)
    np.testing.assert_allclose(np.diff(np.r_[3.0, v]), a * 0.1, atol=1e-12)
    v, a = _stop_profile(0.0, 0.04, 1.0, 0.1)  # tiny change: at least one step
    assert len(v) == 1 and a == pytest.approx(0.4)


def test_ipopt_and_rti_agree_on_a_short_drive():
    from mpc_planner_node.ocp import IpoptSolver, RtiSolver
    from mpc_planner_node.planner import _ref_window
    cfg = PlannerConfig.from_dict({'mpc': {'horizon': 30}})
    d = urban_drive(60, seed=3)
    ref = preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps), 0.1)
    ax, ay = ref.ax_mps2[100:], ref.ay_mps2[100:]
    x = np.array(cfg.mpc.x_init)
    rti, ipo = RtiSolver(cfg), IpoptSolver(cfg)
    rti.reset(x)
    ipo.reset(x)
    xr, xi = x.copy(), x.copy()
    for k in range(15):
        w = _ref_window(ax, ay, k, 30)
        assert rti.step(xr, w).ok and ipo.step(xi, w).ok
        xr, xi = rti.simulate(xr, rti.u0), ipo.simulate(xi, ipo.u0)
        rti.shift()
        ipo.shift()
    assert np.hypot(xr[0] - xi[0], xr[1] - xi[1]) < 0.5
    assert abs(xr[IAX] - xi[IAX]) < 0.2


def test_failed_steps_are_counted_and_listed_not_hidden(monkeypatch):
    from mpc_planner_node import ocp
    from mpc_planner_node.planner import plan_reference
    cfg = PlannerConfig()
    d = urban_drive(20, seed=3)
    ref = preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps), 0.1)
    real_qp = ocp.RtiSolver._qp_step
    calls = {'n': 0}

    def flaky(self, x0, w, relaxed):
        calls['n'] += 1
        if 60 <= calls['n'] < 66:  # a few QPs in a row fail, relaxed retries included
            return False, 'forced failure', 0.0, 0.0
        return real_qp(self, x0, w, relaxed)

    monkeypatch.setattr(ocp.RtiSolver, '_qp_step', flaky)
    monkeypatch.setattr(ocp.IpoptSolver, 'solve_from',
                        lambda self, z, x0, w, lam=False: (False, 'forced', 0.0))
    r = plan_reference(ref, cfg)
    s = r.stats
    assert s.fallback_steps >= 1 and s.failed_steps == s.fallback_steps
    assert s.retried_steps >= s.fallback_steps
    assert any(what == 'fallback' and 'forced failure' in status
               for _, what, status in s.events)
    assert len(r.plan) == len(ref.t_s)  # the plan is complete; the report shows the failures
    rep = fidelity_report(r, cfg)
    assert rep['solver']['fallback_steps'] == s.fallback_steps
    assert 'fallback' in format_report(rep)


@pytest.mark.parametrize('cut_s, stands', [(90.0, True), (70.0, False)])
def test_the_plan_ends_as_the_road_ends(cut_s, stands):
    """A road that stops at its end gives a plan that stops when it does and stands; one that
    ends moving gives a plan that ends at its final speed (within the bounds)."""
    from mpc_planner_node.planner import plan_reference
    from mpc_planner_node.reference import find_end

    d = urban_drive(180.0, seed=SEED)  # stands 83.4-101.6 s
    n = int(cut_s * 50)
    ref = preprocess(Reference(d.t_s[:n], d.ax_mps2[:n], d.ay_mps2[:n], d.v_mps[:n],
                               sources=('urban',)), 0.1)
    cfg = PlannerConfig()
    end = find_end(ref, cfg.standstill, (1.0, 11.1), 4.1, 2.5)
    r = plan_reference(ref, cfg)
    assert r.stats.violations == []
    v = r.plan.v_mps
    if stands:
        assert end.v_end_mps == 0.0 and abs(end.t_done_s - 83.4) < 1.5
        rest = np.flatnonzero(r.plan.stop)
        assert rest.size and rest[-1] == len(v) - 1 and np.all(v[rest[0]:] == 0)
        assert abs(r.plan.t_s[rest[0]] - end.t_done_s) <= 0.15
        brake = np.flatnonzero(r.phase[:rest[0]] == PHASE_BRAKE)
        assert brake.size and brake[-1] == rest[0] - 1
        assert np.ptp(r.plan.ax_mps2[brake]) < 1e-9
        assert -r.plan.ax_mps2[brake[0]] == pytest.approx(end.decel_mps2, rel=0.3)
    else:
        want = float(np.clip(ref.v_mps[-1], 1.0, 11.1))
        assert end.v_end_mps == pytest.approx(want)
        # at its final speed, or, speeding up to it, as fast as leaves room to stop after
        # the end on the path the MPC predicted (the car stops after the plan)
        assert v[-1] <= want + 0.05 and not r.plan.stop.any()
        ramp = np.flatnonzero(r.phase != PHASE_MPC)
        assert ramp.size and ramp[-1] == len(v) - 1
        assert abs(v[-1] - want) < 0.05 or (r.phase[-1] == PHASE_PULL_AWAY
                                            and v[-1] > v[ramp[0] - 1] + 1.0)
    off = PlannerConfig.from_dict({'standstill': {'end_as_road': False}}).standstill
    assert find_end(ref, off, (1.0, 11.1), 4.1, 2.5) is None
