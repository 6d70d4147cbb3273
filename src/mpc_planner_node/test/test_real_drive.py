"""The planner on a real drive: the road's dose on the track, no failed step, inside the track.

The drive is the bundled real one (``test/data/real_drives``: 291 s of a Toyota Corolla in
Auckland, a phone's accelerometer with its tilt offset, a bump and a hill).  The targets are the
suite's: planned MSDV_y and MSDV_total within +-10 % of the raw on-road reference (ISO 2631-1,
no low-pass), MSDV_x within +-25 %, zero failed steps, every point inside the track with its
margin.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.fidelity import fidelity_report, format_report
from mpc_planner_node.planner import plan_reference
from mpc_planner_node.reference import preprocess, read_reference
from road2track_core.vehicle import IVX, IX, IY

REAL = (Path(__file__).resolve().parents[3] / 'test' / 'data' / 'real_drives'
        / 'corolla_auckland_trip1_20hz.csv')


def _plan(cfg: PlannerConfig):
    rs = cfg.reference
    ref = preprocess(read_reference(REAL), cfg.mpc.ts_s, lowpass=rs.lowpass,
                     drift_highpass_hz=rs.drift_highpass_hz)
    result = plan_reference(ref, cfg, plan_id='real')
    return ref, result, fidelity_report(result, cfg, [REAL.name])


@pytest.fixture(scope='module')
def planned():
    cfg = PlannerConfig()
    return (cfg, *_plan(cfg))


def test_the_plan_carries_the_road_dose(planned):
    cfg, _, _, rep = planned
    m = rep['msdv_mps1_5']
    text = format_report(rep)
    # the road's dose: ISO 2631-1 of the unfiltered drive (its README: 4.68 and 9.26 m/s^1.5)
    assert m['x']['road'] == pytest.approx(4.68, abs=0.02)
    assert m['y']['road'] == pytest.approx(9.26, abs=0.02)
    assert abs(m['y']['difference_pct']) <= 10, text
    assert abs(m['total']['difference_pct']) <= 10, text
    assert abs(m['x']['difference_pct']) <= 25, text
    # the reference's filters keep the motion-sickness band
    for key in ('x', 'y', 'total'):
        assert m[key]['reference_kept_pct'] > 95, text


def test_no_failed_step_and_inside_the_track(planned):
    cfg, _, result, rep = planned
    s = rep['solver']
    assert s['failed_steps'] == 0 and s['fallback_steps'] == 0
    assert rep['violations'] == []
    p, t = result.plan, cfg.track
    assert p.x_m.min() >= t.margin_m and p.x_m.max() <= t.length_x_m - t.margin_m
    assert p.y_m.min() >= t.margin_m and p.y_m.max() <= t.width_y_m - t.margin_m
    assert len(p) == 2910


def test_the_report_explains_the_tracking_error(planned):
    _, ref, result, rep = planned
    phases = rep['tracking_by_phase']
    assert sum(p['time_pct'] for p in phases.values()) == pytest.approx(100.0)
    assert sum(p['ax_err_share_pct'] or 0 for p in phases.values()) == pytest.approx(100.0)
    # the tracked reference has no slow offset left (the phone's tilt, the hill): the car is
    # never asked to lose speed for minutes
    assert abs(np.mean(ref.ax_raw_mps2)) > 0.1
    assert abs(np.mean(ref.ax_mps2)) < 0.02
    g = rep['dose_gain']
    assert g['enabled'] and 1 / 1.5 <= g['x']['min'] <= g['x']['max'] <= 1.5
    assert 1 / 1.5 <= g['y']['min'] <= g['y']['max'] <= 1.5
    assert result.plan.extras['gain_y'][0] == 1.0  # warm-up


def test_literal_tracking_falls_short_of_the_dose(planned):
    cfg, _, _, rep = planned
    literal = replace(cfg, reference=replace(cfg.reference, dose_match=False))
    _, result, rep_lit = _plan(literal)
    m, lit = rep['msdv_mps1_5'], rep_lit['msdv_mps1_5']
    assert rep_lit['dose_gain'] == {'enabled': False, 'x': pytest.approx(
        {'final': 1.0, 'min': 1.0, 'max': 1.0, 'mean': 1.0}), 'y': pytest.approx(
        {'final': 1.0, 'min': 1.0, 'max': 1.0, 'mean': 1.0})}
    # the MPC's trade-offs lose part of the dose when it tracks the reference itself
    assert lit['total']['generated'] < m['total']['generated']
    assert lit['total']['difference_pct'] < -5
    assert rep_lit['solver']['failed_steps'] == 0


@pytest.fixture(scope='module')
def solver():
    from mpc_planner_node.ocp import make_solver

    cfg = PlannerConfig()
    return cfg, make_solver(cfg)


def _step_towards_the_west_edge(cfg, solver, x_m: float, calls: list):
    from mpc_planner_node.planner import _ref_window

    x = np.array(cfg.mpc.x_init, dtype=float)
    x[IX], x[IY], x[IVX], x[4] = x_m, 35.0, 6.0, np.pi  # heading into the edge at 6 m/s
    solver.reset(x)
    qp_step = type(solver)._qp_step

    def counting(self, x0, ref, relaxed):
        calls.append(relaxed)
        return qp_step(self, x0, ref, relaxed)

    solver._qp_step = counting.__get__(solver)
    try:
        return solver.step(x, _ref_window(np.zeros(200), np.zeros(200), 0, cfg.mpc.horizon))
    finally:
        del solver._qp_step


def test_a_step_the_qp_cannot_solve_is_recovered_in_bounded_work(solver):
    cfg, s = solver
    calls: list = []
    # 12 m from the edge at 6 m/s: braking to the 1 m/s floor and turning at full lock does
    # not fit inside the (tightened) bounds of the whole 9 s horizon, so the QP is infeasible;
    # the first second alone is fine, and the recovery QP finds the way out
    st = _step_towards_the_west_edge(cfg, s, 12.0, calls)
    assert st.retried and st.recovered and st.ok and not st.fallback, st.qp_status
    assert 'ipopt' not in st.qp_status and 'free position bounds' in st.qp_status
    assert calls[-1] == 'free' and calls.count('free') == 1
    assert 0 < st.t_recovery_s
    pred = s.predicted_states()
    assert pred[:11, IX].min() >= cfg.track.margin_m  # the first second stays inside


def test_a_physically_impossible_step_falls_back_without_ipopt(solver):
    cfg, s = solver
    calls: list = []
    # 3 m from the edge at 6 m/s: nothing keeps even the first second inside
    st = _step_towards_the_west_edge(cfg, s, 4.0, calls)
    assert st.fallback and not st.ok and not st.recovered
    assert 'ipopt' not in st.qp_status
    # bounded: the cold start's first QP and its relaxed retry, then at most 1 + 3 recovery QPs
    assert len(calls) <= 2 + 4 and calls.count('free') <= 4
