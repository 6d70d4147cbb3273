"""The OCP's numeric parameters: vehicle and cost vectors, bounds, corridor margins.

The pieces of :mod:`mpc_planner_node.ocp` that are plain numpy (no CasADi): the runtime
parameter vectors of the compiled functions, the decision vector's bounds, the corridor
margins, the terminal turning radius and the prediction model's sub-steps.
"""

from __future__ import annotations

import math

import numpy as np

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.corridor import SLOTS, Corridor
from road2track_core.vehicle import NU, NX, VehicleParams, min_stable_substeps

NZS = NX + NU  # variables per stage


def vehicle_vector(p: VehicleParams) -> np.ndarray:
    """Return the vehicle parameters as the runtime parameter vector of the compiled functions."""
    return np.array([p.m_kg, p.izz_kgm2, p.lf_m, p.lr_m, p.cf_npr, p.cr_npr])


def cost_vector(cfg: PlannerConfig) -> np.ndarray:
    """Return ``[w_ax, w_ay, w_X, w_Y, w_ddelta, w_dax, X_c, Y_c, norm4_cap, w_T, R, pad]``.

    ``R``: the terminal turning radius (see :func:`terminal_radius`).
    """
    w = cfg.weights
    xc, yc = cfg.track.centre
    return np.array([w.ax, w.ay, w.x, w.y, w.ddelta, w.dax, xc, yc, cfg.solver.norm4_cap,
                     cfg.solver.terminal_weight, terminal_radius(cfg),
                     cfg.track.margin_m + cfg.solver.tighten_m])


def bounds_vectors(cfg: PlannerConfig, relaxed: bool = False, free_position: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(lbz, ubz)`` for the decision vector (the initial state is set per step).

    Positions are limited to the area's bounding box minus the margin and ``solver.tighten_m``
    (on a polygon the corridor rows, :func:`corridor_offsets`, do the rest); the speed floor
    is raised by ``solver.tighten_mps``.  ``relaxed`` drops the tightening (a retry after a
    failed QP); ``free_position`` also drops the position bounds of the predicted stages after
    the first second (the recovery QP: the adaptive position weights, infinite at the edges,
    still pull the car inwards, and the plan is checked against the track afterwards).
    """
    n = cfg.mpc.horizon
    b, t, s = cfg.bounds, cfg.track, cfg.solver
    tm = 0.0 if relaxed else s.tighten_m
    tv = 0.0 if relaxed else s.tighten_mps
    pad = t.margin_m + tm
    dmax = math.radians(b.delta_max_deg)
    ddmax = math.radians(b.ddelta_max_degps)
    inf = np.inf
    x0, y0, x1, y1 = t.shape.bounds  # the area's bounding box (the rectangle itself)
    xl = np.array([x0 + pad, y0 + pad, b.vx_min_mps + tv, -inf, -inf, -inf, -dmax,
                   b.ax_min_mps2])
    xu = np.array([x1 - pad, y1 - pad, b.vx_max_mps, inf, inf, inf, dmax, b.ax_max_mps2])
    ul = np.array([-ddmax, b.dax_min_mps3])
    uu = np.array([ddmax, b.dax_max_mps3])
    lbz = np.concatenate([np.tile(np.concatenate([xl, ul]), n), xl])
    ubz = np.concatenate([np.tile(np.concatenate([xu, uu]), n), xu])
    if free_position:
        keep = min(n, max(1, int(round(1.0 / cfg.mpc.ts_s))))
        for k in range(keep, n + 1):
            lbz[k * NZS:k * NZS + 2] = -inf
            ubz[k * NZS:k * NZS + 2] = inf
    return lbz, ubz


def corridor_offsets(cfg: PlannerConfig, relaxed: bool = False, free_position: bool = False
                     ) -> np.ndarray:
    """Return the corridor margins ``goff`` (``SLOTS x N``, stages 1..N) of the QP [m].

    ``track.margin_m`` plus ``solver.tighten_m`` (not when ``relaxed``); ``free_position``
    frees the stages after the first second (``-inf``), as :func:`bounds_vectors` does.
    """
    n = cfg.mpc.horizon
    pad = cfg.track.margin_m + (0.0 if relaxed else cfg.solver.tighten_m)
    off = np.full((SLOTS, n), pad)
    if free_position:
        keep = min(n, max(1, int(round(1.0 / cfg.mpc.ts_s))))
        off[:, keep - 1:] = -np.inf
    return off


def make_corridor(cfg: PlannerConfig) -> Corridor:
    """Return the corridor builder of the configured area (:mod:`mpc_planner_node.corridor`)."""
    area = cfg.track.shape
    return Corridor(area.segments, area.principal_axis(), cfg.weights.x, cfg.weights.y)


def terminal_radius(cfg: PlannerConfig) -> float:
    """Return the turning radius [m] of the soft terminal condition (not in the paper).

    The last predicted state should be able to circle forever inside the track: the centre of
    its turning circle (on the side facing the track centre), ``p + s R (-sin psi, cos psi)``,
    should lie at least ``R`` inside the position bounds.  This is penalised with
    ``solver.terminal_weight * dist^2`` (``dist``: how far the centre is outside that box), so it
    never makes a problem infeasible.  Without it a car at the 1 m/s speed floor (9 s of
    horizon is only 9 m) can drive into a corner it cannot turn out of, and every later problem
    is infeasible.  ``R`` is ``solver.terminal_radius_m`` or 1.25 times the kinematic minimum
    radius ``(lf + lr) / tan(delta_max)`` (the margin covers understeer), capped so the box
    keeps at least 1 m.
    """
    s, t = cfg.solver, cfg.track
    if s.terminal_radius_m is not None:
        radius = s.terminal_radius_m
    else:
        radius = 1.25 * cfg.vehicle.wheelbase_m / math.tan(math.radians(cfg.bounds.delta_max_deg))
    half = t.shape.inscribed_radius() - t.margin_m - s.tighten_m - 0.5
    return float(max(0.0, min(radius, half)))


def prediction_substeps(cfg: PlannerConfig) -> int:
    """Return the RK4 sub-steps of the prediction model (``mpc.prediction_substeps``).

    By default the fewest that keep the lateral dynamics stable at the QP's speed floor
    (``bounds.vx_min_mps + solver.tighten_mps``), never more than the plant's ``mpc.substeps``.
    """
    m = cfg.mpc
    if m.prediction_substeps is not None:
        return m.prediction_substeps
    vx = cfg.bounds.vx_min_mps + cfg.solver.tighten_mps
    return min(m.substeps, min_stable_substeps(cfg.vehicle, vx, m.ts_s))


def constraint_slots(cfg: PlannerConfig) -> int:
    """Return the corridor rows per stage of the QP: 0 on an axis-aligned rectangle.

    An axis-aligned rectangle's corridor is the rectangle itself, which the QP's simple
    position bounds hold exactly (the paper's formulation, and HPIPM's cheapest form); every
    other area gets :data:`~mpc_planner_node.corridor.SLOTS` half-plane rows per stage.
    """
    return 0 if cfg.track.shape.is_axis_aligned_rectangle() else SLOTS
