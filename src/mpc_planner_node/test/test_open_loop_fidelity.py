"""The plan against the raw road beyond the total dose, on varied drives (issue 25's targets).

Open loop (the plan, not a ride), ISO 2631-1 Wf on the unfiltered road, on every drive:
MSDV_x and MSDV_y within +-10 %, the correlation of the weighted signals at the best lag at
least 0.85 for y and 0.7 for x, every octave band that holds at least 10 % of the road's dose
within +-20 %, the running MSDV within +-15 % from the third minute on
(:data:`motion_sickness.fidelity.OPEN_LOOP_TARGETS`).  The drives: the bundled real drive
(20 Hz, a phone's tilt, a bump, a hill), the same resampled at 16.7 Hz and cut to its first
200 s, the synthetic urban drive (seeds 4 and 2), and a drive that starts at 27 m/s on a
motorway and then goes urban (:func:`mpc_planner_node.urban.motorway_start_drive`).  The drives
that miss a target are named in the README (Reading the paper, 5).
"""

from pathlib import Path

import numpy as np
import pytest

from motion_sickness.fidelity import compare
from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.fidelity import format_report
from mpc_planner_node.pipeline import plan_references
from mpc_planner_node.reference import Reference, read_reference
from mpc_planner_node.urban import motorway_start_drive, urban_drive

REAL = (Path(__file__).resolve().parents[3] / 'test' / 'data' / 'real_drives'
        / 'corolla_auckland_trip1_20hz.csv')


def _real_resampled(fs: float, start_s: float, duration_s: float) -> Reference:
    """The real drive linearly resampled at ``fs`` and cut to ``[start, start + duration)``."""
    r = read_reference(REAL)
    t = np.arange(start_s, min(start_s + duration_s, r.t_s[-1]), 1.0 / fs)
    return Reference(t - t[0], *(np.interp(t, r.t_s, a) for a in (r.ax_mps2, r.ay_mps2,
                                                                   r.v_mps)),
                     sources=(f'real drive at {fs:g} Hz, {start_s:g}-{start_s + duration_s:g} s',))


def _synthetic(d, name: str) -> Reference:
    return Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps, sources=(name,))


DRIVES = {
    'real': lambda: read_reference(REAL),
    'real_16.7Hz_200s': lambda: _real_resampled(16.7, 0.0, 200.0),
    'urban_seed4': lambda: _synthetic(urban_drive(300.0, seed=4), 'urban seed 4'),
    # met since the MPC resumes a stop along its prediction (before: 0.0625 Hz of x -23 %)
    'urban_seed2': lambda: _synthetic(urban_drive(300.0, seed=2), 'urban seed 2'),
    'motorway_start': lambda: _synthetic(motorway_start_drive(seed=1), 'motorway start seed 1'),
}


@pytest.fixture(scope='module')
def solver():
    from mpc_planner_node.ocp import make_solver

    return make_solver(PlannerConfig())


@pytest.fixture(scope='module', params=list(DRIVES))
def planned(request, solver):
    ref = DRIVES[request.param]()
    return ref, plan_references([ref], PlannerConfig(), solver=solver, plan_id=request.param)


def test_the_plan_meets_the_open_loop_targets(planned):
    _, out = planned
    fid = out.report['fidelity']
    text = format_report(out.report)
    names = {t['name'] for t in fid['targets']}
    # every kind of target is checked, for both axes
    assert {'MSDV_x', 'MSDV_y', 'correlation_x', 'correlation_y', 'running_x',
            'running_y'} <= names, text
    assert any(n.startswith('band_x_') for n in names) and any(n.startswith('band_y_')
                                                               for n in names)
    assert [t['text'] for t in fid['targets'] if not t['met']] == [], text
    assert fid['targets_met'] and out.report['solver']['failed_steps'] == 0, text
    assert out.report['violations'] == [], text


def test_the_report_uses_the_one_implementation(planned):
    ref, out = planned
    res = out.result
    p = res.plan
    fid = out.report['fidelity']
    again = compare(p.t_s, {'x': res.ax_raw, 'y': res.ay_raw}, p.t_s,
                    {'x': p.ax_mps2, 'y': p.ay_mps2})
    for a in ('x', 'y'):
        r, g = fid['axes'][a], again.axes[a]
        assert r['road_msdv'] == pytest.approx(out.report['msdv_mps1_5'][a]['road'])
        assert r['ride_msdv'] == pytest.approx(out.report['msdv_mps1_5'][a]['generated'])
        assert r['correlation'] == pytest.approx(g.correlation)
        assert [b['ratio'] for b in r['bands'][:5]] == pytest.approx([b.ratio for b in g.bands])
        assert r['running_worst_pct'] == pytest.approx(g.running_worst_pct)
    # the yaw dose is shown: recorded where the drive has a yaw rate, else estimated
    assert 'yaw' in fid['axes']
    assert fid['yaw_source'] == ('recorded' if ref.yaw_rate_radps is not None
                                 else 'estimated from a_y / v')


def test_the_motorway_drive_starts_beyond_the_track_speeds(planned):
    ref, out = planned
    if 'motorway' not in out.result.plan.plan_id:
        pytest.skip('only the motorway drive')
    cfg = PlannerConfig()
    assert ref.v_mps[0] == pytest.approx(27.0, abs=1.0)
    assert ref.v_mps[:50 * 100].min() > 20.0  # the first 100 s at motorway speed
    assert out.result.plan.v_mps.max() <= cfg.bounds.vx_max_mps + 1e-6
