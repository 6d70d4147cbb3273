"""The MPC's prediction model: its RK4 sub-steps and how it relates to the simulated car."""

import dataclasses

import numpy as np
import pytest

from mpc_planner_node.config import ConfigError, PlannerConfig
from mpc_planner_node.ocp import _symbolic_parts, build_step_function, prediction_substeps
from road2track_core.vehicle import IVX, lateral_eigenvalues, min_stable_substeps, rk4_step


def _with_mpc(cfg, **kw):
    return dataclasses.replace(cfg, mpc=dataclasses.replace(cfg.mpc, **kw))


def test_default_prediction_substeps_are_the_fewest_stable_at_the_speed_floor():
    cfg = PlannerConfig()
    n = prediction_substeps(cfg)
    vx = cfg.bounds.vx_min_mps + cfg.solver.tighten_mps
    assert n == min_stable_substeps(cfg.vehicle, vx, cfg.mpc.ts_s)
    assert n < cfg.mpc.substeps
    # RK4 on the real axis is stable for |lambda h| <= 2.785: the sub-step keeps the stiffest
    # lateral mode at the speed floor inside, one sub-step fewer would not
    lam = np.max(np.abs(lateral_eigenvalues(cfg.vehicle, vx)))
    assert lam * cfg.mpc.ts_s / n <= 2.785
    assert lam * cfg.mpc.ts_s / (n - 1) > 2.785 * 0.9
    assert prediction_substeps(_with_mpc(cfg, prediction_substeps=3)) == 3
    assert prediction_substeps(_with_mpc(cfg, substeps=4)) == 4  # never more than the plant's


def test_prediction_and_plant_integrate_with_their_own_substeps():
    cfg = PlannerConfig()
    x = np.array([50.0, 30.0, 1.02, 0.05, 0.3, 0.1, 0.2, -0.5])
    u = np.array([0.1, 0.4])
    pv = np.array([cfg.vehicle.m_kg, cfg.vehicle.izz_kgm2, cfg.vehicle.lf_m, cfg.vehicle.lr_m,
                   cfg.vehicle.cf_npr, cfg.vehicle.cr_npr])
    pred = np.asarray(_symbolic_parts(cfg)[0](x, u, pv)).ravel()
    plant = np.asarray(build_step_function(cfg)(x, u, pv)).ravel()
    n = prediction_substeps(cfg)
    assert np.allclose(pred, rk4_step(x, u, cfg.vehicle, cfg.mpc.ts_s, n, lib=np), atol=1e-12)
    assert np.allclose(plant, rk4_step(x, u, cfg.vehicle, cfg.mpc.ts_s, cfg.mpc.substeps,
                                       lib=np), atol=1e-12)
    # at the speed floor the coarser prediction stays close to the plant over one step
    assert abs(pred[IVX] - plant[IVX]) < 1e-3
    assert np.hypot(pred[0] - plant[0], pred[1] - plant[1]) < 1e-3


@pytest.mark.parametrize('bad', [0, -2, 2.5, True, 'six'])
def test_prediction_substeps_must_be_a_positive_integer(bad):
    with pytest.raises(ConfigError, match='mpc.prediction_substeps'):
        _with_mpc(PlannerConfig(), prediction_substeps=bad)
