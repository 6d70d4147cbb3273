"""A drive that once trapped the planner in a corner: the demo's 25-min drive near t = 261 s.

With the soft terminal turning-circle penalty at its old weight (300 / m^2) the car reached the
speed floor in the bottom-right corner heading into the bottom edge at full lock, every later
QP failed, the recovery QPs gave up the position bounds and the plan left the track (Y < 0).
The default weight (3000) keeps the car turning early; the dose on the real drive stays the
same (``test_real_drive.py``). With the old weight this test fails: from t = 261 s nearly every
step is retried and recovered, and planning the 600 s takes about 8 minutes instead of 40 s
(measured once; too slow to keep as a test).
"""

import dataclasses

import numpy as np
import pytest

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.pipeline import plan_references
from mpc_planner_node.reference import read_reference


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """The first 600 s of the demo's 25-min on-road recording (as ``road2track demo``)."""
    from road2track.onroad import write_onroad_mcap

    path = tmp_path_factory.mktemp('corner') / 'onroad.mcap'
    write_onroad_mcap(path, duration_s=1500.0, seed=1)
    ref = read_reference(path)
    n = int(np.searchsorted(ref.t_s, ref.t_s[0] + 600.0))
    return ref.head(n)


def _plan(reference, terminal_weight):
    cfg = PlannerConfig()
    cfg = dataclasses.replace(cfg, solver=dataclasses.replace(
        cfg.solver, terminal_weight=terminal_weight))
    return plan_references([reference], cfg, plan_id='corner').report


def test_the_default_plans_the_corner_inside_the_track_without_failures(reference):
    assert PlannerConfig().solver.terminal_weight == 3000.0
    rep = _plan(reference, 3000.0)
    assert rep['solver']['failed_steps'] == 0
    assert rep['solver']['recovered_steps'] == 0
    assert not rep['violations']
    assert rep['track']['min_edge_distance_m'] >= rep['track']['margin_m']
    for axis, tol in (('x', 25.0), ('y', 10.0), ('total', 10.0)):
        assert abs(rep['msdv_mps1_5'][axis]['difference_pct']) <= tol, axis
