"""The paper's optimal control problem, built once in CasADi, and the per-step solvers.

Decision variables, in the stage-interleaved order the structured QP solver needs::

    z = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N]      (x: 8 states, u: 2 inputs)

Cost (paper, section "Cost function", with the squared input terms), for k = 0..N::

    J = sum_k  w_ax,k (ax_k - ax_ref,k)^2 + w_ay,k (ay_k - ay_ref,k)^2
             + w_X,k (X_k - X_c)^2 + w_Y,k (Y_k - Y_c)^2
             + w_ddelta ddelta_k^2 + w_dax dax_k^2                  (inputs for k < N)
    ay_k   = vx_k^2 delta_k / (lf + lr)
    i_norm = (i - i_c) / i_c,  c_i = 1 - 0.99 i_norm^8,  w_aj,k = c_X c_Y w_c,aj
    w_i,k  = w_c,i / (1 - i_norm^4) - w_c,i        (i_norm^4 capped at ``norm4_cap``)

written as a sum of squared residuals ``||r(z)||^2`` so that the Gauss-Newton Hessian
``J_r^T J_r`` is positive semi-definite.  The dynamics are the RK4-discretised bicycle model
(:mod:`road2track_core.vehicle`), with the vehicle parameters as a runtime parameter, so one
compiled function serves every vehicle.

:class:`RtiSolver` does one Gauss-Newton SQP step per MPC step (the real-time iteration):
linearise around the shifted previous solution (one compiled CasADi call returning the QP
matrices), solve the QP (HPIPM by default), take the full step.  :class:`IpoptSolver` solves the
same problem to convergence with IPOPT at every step (exact Hessian), for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import math
import os
from pathlib import Path
import shutil
import subprocess
import tempfile
import time
from typing import Any

import numpy as np

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.corridor import HP_ROWS, SLOTS, Corridor
from mpc_planner_node.errors import Error
from road2track_core.vehicle import NU, NX, VehicleParams, min_stable_substeps, rk4_step

NZS = NX + NU  # variables per stage
NPC = 12  # length of the cost parameter vector
#: Version of the generated code; part of the compiled-function cache key.
CODE_VERSION = 8
#: Compiler flags of the generated code (-O3 / -march=native measured no faster here).
CFLAGS = ('-O2',)


class SolverError(Error, RuntimeError):
    """A solver could not be built (missing plugin, compilation failure)."""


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


def _symbolic_parts(cfg: PlannerConfig, substeps: int | None = None):
    """Return the CasADi building blocks: stage dynamics, stage residuals and their sizes.

    The dynamics use ``substeps`` RK4 sub-steps (default: :func:`prediction_substeps`).
    """
    import casadi as ca

    x = ca.SX.sym('x', NX)
    u = ca.SX.sym('u', NU)
    pv = ca.SX.sym('pv', 6)
    pc = ca.SX.sym('pc', NPC)
    ref = ca.SX.sym('ref', 2)
    veh = _SymVehicle(pv)
    if substeps is None:
        substeps = prediction_substeps(cfg)
    xn = rk4_step(x, u, veh, cfg.mpc.ts_s, substeps, lib=ca)
    f = ca.Function('f', [x, u, pv], [xn], ['x', 'u', 'pv'], ['xn'])
    hp = ca.SX.sym('hp', HP_ROWS)
    w_ax, w_ay, _, _, w_dd, w_da, _, _, cap, w_t, rad, pad = (pc[i] for i in range(NPC))
    nrm_x, nrm_y, c0, half, w_pos, share = (hp[i * SLOTS:(i + 1) * SLOTS] for i in range(6))
    # the paper's normalised coordinate, per half-plane: 1 at its edge, 0 at the corridor's
    # middle (on the rectangle: |X - X_c| / X_c for the short sides, |Y - Y_c| / Y_c for the long)
    dist = nrm_x * x[0] + nrm_y * x[1] - c0
    e = share * ca.fmax(0, 1 - dist / half)
    e2 = e * e
    e4 = ca.fmin(e2 * e2, cap)
    c_track = 1
    for j in range(SLOTS):
        c_track = c_track * (1 - 0.99 * e4[j] * e4[j])
    ay = x[2] ** 2 * x[6] / (pv[2] + pv[3])
    r_state = ca.vertcat(
        ca.sqrt(c_track * w_ax) * (x[7] - ref[0]),
        ca.sqrt(c_track * w_ay) * (ay - ref[1]),
        # sqrt(w) apart: w is 0 in an unused slot, and d sqrt(w / x) would be 0 * inf there
        e2 * ca.sqrt(w_pos) / ca.sqrt(1 - e4) * half * e,
    )
    r_input = ca.vertcat(ca.sqrt(w_dd) * u[0], ca.sqrt(w_da) * u[1])
    # terminal turning circle on the side facing the corridor's middle (see terminal_radius)
    sp, cp = ca.sin(x[4]), ca.cos(x[4])
    toward = ca.vertcat(ca.dot(nrm_x * share, half - dist), ca.dot(nrm_y * share, half - dist))
    side = ca.sign(cp * toward[1] - sp * toward[0])
    side = ca.if_else(side == 0, 1, side)
    ccx = x[0] - side * rad * sp
    ccy = x[1] + side * rad * cp
    r_term = ca.sqrt(w_t) * ca.fmax(0, c0 + pad + rad - (nrm_x * ccx + nrm_y * ccy))
    rs = ca.Function('rs', [x, ref, pv, pc, hp], [r_state])
    ri = ca.Function('ri', [u, pc], [r_input])
    rt = ca.Function('rt', [x, pc, hp], [r_term])
    return f, rs, ri, rt


class _SymVehicle:
    """Vehicle parameters as CasADi symbols, duck-typing :class:`VehicleParams`."""

    def __init__(self, pv: Any) -> None:
        self.m_kg, self.izz_kgm2, self.lf_m, self.lr_m, self.cf_npr, self.cr_npr = (
            pv[i] for i in range(6))

    @property
    def wheelbase_m(self) -> Any:
        return self.lf_m + self.lr_m


def _stage_functions(cfg: PlannerConfig):
    """Return the per-stage pieces ``(stage, final)`` of the Gauss-Newton QP, in SX.

    ``stage(x, u, ref, pv, pc, hp) -> (H_k, g_k, [A_k B_k], x_{k+1}, cost_k)`` and
    ``final(x, ref, pv, pc, hp) -> (H_N, g_N, cost_N)`` (``hp``: the stage's corridor,
    :mod:`mpc_planner_node.corridor`); they are mapped over the horizon and the block-sparse QP
    matrices are assembled from them.
    """
    import casadi as ca

    f, rs, ri, rt = _symbolic_parts(cfg)
    xk = ca.SX.sym('x', NX)
    uk = ca.SX.sym('u', NU)
    rk = ca.SX.sym('ref', 2)
    pvk = ca.SX.sym('pv', 6)
    pck = ca.SX.sym('pc', NPC)
    hpk = ca.SX.sym('hp', HP_ROWS)
    wk = ca.vertcat(xk, uk)
    res = ca.vertcat(rs(xk, rk, pvk, pck, hpk), ri(uk, pck))
    jres = ca.jacobian(res, wk)
    xn = f(xk, uk, pvk)
    stage = ca.Function('r2t_stage', [xk, uk, rk, pvk, pck, hpk],
                        [2 * ca.mtimes(jres.T, jres), 2 * ca.mtimes(jres.T, res),
                         ca.jacobian(xn, wk), xn, ca.sumsqr(res)])
    res_n = ca.vertcat(rs(xk, rk, pvk, pck, hpk), rt(xk, pck, hpk))
    jres_n = ca.jacobian(res_n, xk)
    final = ca.Function('r2t_final', [xk, rk, pvk, pck, hpk],
                        [2 * ca.mtimes(jres_n.T, jres_n), 2 * ca.mtimes(jres_n.T, res_n),
                         ca.sumsqr(res_n)])
    return stage, final


def constraint_slots(cfg: PlannerConfig) -> int:
    """Return the corridor rows per stage of the QP: 0 on an axis-aligned rectangle.

    An axis-aligned rectangle's corridor is the rectangle itself, which the QP's simple
    position bounds hold exactly (the paper's formulation, and HPIPM's cheapest form); every
    other area gets :data:`~mpc_planner_node.corridor.SLOTS` half-plane rows per stage.
    """
    return 0 if cfg.track.shape.is_axis_aligned_rectangle() else SLOTS


def _corridor_rows(cfg: PlannerConfig, z: Any, hp: Any, goff: Any) -> tuple[Any, Any]:
    """Return the corridor rows ``C`` (``N * slots`` x ``nz``) and their lower bounds.

    Row ``(k - 1) * slots + j`` holds half-plane ``j`` of stage ``k`` (1..N):
    ``n . (p_k + dp_k) >= c + goff``, i.e. ``n . dp_k >= c + goff - n . p_k``.
    """
    import casadi as ca

    n, ns = cfg.mpc.horizon, constraint_slots(cfg)
    rows, cols = [], []
    for k in range(1, n + 1):
        for col in (0, 1):
            for j in range(ns):
                rows.append((k - 1) * ns + j)
                cols.append(k * NZS + col)
    sp = ca.Sparsity.triplet(n * ns, n * NZS + NX, rows, cols)
    # nonzeros in column-major order: per stage the n_x of every slot, then the n_y
    vals = ca.vec(ca.vertcat(hp[0:ns, 1:], hp[SLOTS:SLOTS + ns, 1:]))
    cmat = ca.MX(sp, vals)
    xs = ca.horzcat(ca.reshape(z[:n * NZS], NZS, n)[:2, 1:], z[n * NZS:n * NZS + 2])
    px = ca.repmat(xs[0, :], ns, 1)
    py = ca.repmat(xs[1, :], ns, 1)
    nxm, nym = hp[0:ns, 1:], hp[SLOTS:SLOTS + ns, 1:]
    lower = hp[2 * SLOTS:2 * SLOTS + ns, 1:] + goff[0:ns, :] - (nxm * px + nym * py)
    return cmat, ca.vec(lower)


def _interleave(cfg: PlannerConfig, dyn: Any, con: Any) -> Any:
    """Stack dynamics rows and corridor rows in HPIPM's stage order (dyn_0, dyn_1, C_1, ...).

    CasADi's HPIPM interface expects, per stage ``k``, the ``nx`` gap rows of ``k -> k+1``
    followed by the ``ng`` rows acting on stage ``k``; stage 0 has none (its state is fixed).
    """
    n, ns = cfg.mpc.horizon, constraint_slots(cfg)
    order = list(range(NX))
    for k in range(1, n):
        order += list(range(k * NX, (k + 1) * NX))
        order += [n * NX + (k - 1) * ns + j for j in range(ns)]
    order += [n * NX + (n - 1) * ns + j for j in range(ns)]
    import casadi as ca

    return ca.vertcat(dyn, con)[order, :]


def _dynamics_jacobian(n: int, abs_: Any) -> Any:
    """Return ``A = [blockdiag(A_k B_k) 0] - E``, ``E`` picking ``x_{k+1}`` in each gap row."""
    import casadi as ca

    shift = np.zeros((n * NX, n * NZS + NX))
    for k in range(n):
        c0 = (k + 1) * NZS
        shift[k * NX:(k + 1) * NX, c0:c0 + NX] = np.eye(NX)
    jac = ca.horzcat(ca.diagcat(*ca.horzsplit(abs_, NZS)), ca.MX(n * NX, NX))
    return jac - ca.DM(ca.sparsify(ca.DM(shift)))


def build_qp_function(cfg: PlannerConfig):
    """Return ``lin(z, x0, ref, pv, pc, hp, goff) -> (H, g, A, b, cost, lba, uba)``.

    ``ref`` is ``2 x (N+1)`` (ax_ref; ay_ref), ``hp`` the corridor ``HP_ROWS x (N+1)``
    (:mod:`mpc_planner_node.corridor`), ``goff`` ``SLOTS x N`` the corridor's margin per stage
    1..N (``-inf``: unconstrained).  The QP in the step ``dz`` is::

        min 1/2 dz' H dz + g' dz   s.t.   lba <= A dz <= uba,  lbz - z <= dz <= ubz - z

    with ``A`` the dynamics' Jacobian (gap rows ``f(x_k, u_k) - x_{k+1}``; ``b`` minus the gaps,
    ``lba = uba = b`` on these rows) and, when :func:`constraint_slots` is not 0, the
    corridor rows interleaved per stage; the initial-state row is handled by fixing ``dx_0``
    through the bounds.
    """
    import casadi as ca

    n = cfg.mpc.horizon
    stage, final = _stage_functions(cfg)
    z = ca.MX.sym('z', n * NZS + NX)
    x0 = ca.MX.sym('x0', NX)
    ref = ca.MX.sym('ref', 2, n + 1)
    pv = ca.MX.sym('pv', 6)
    pc = ca.MX.sym('pc', NPC)
    hp = ca.MX.sym('hp', HP_ROWS, n + 1)
    goff = ca.MX.sym('goff', SLOTS, n)
    stages = ca.reshape(z[:n * NZS], NZS, n)
    xs = stages[:NX, :]
    us = stages[NX:, :]
    xlast = z[n * NZS:]
    hs, gs, abs_, xns, cs = stage.map(n, 'serial')(xs, us, ref[:, :n], ca.repmat(pv, 1, n),
                                                  ca.repmat(pc, 1, n), hp[:, :n])
    h_n, g_n, c_n = final(xlast, ref[:, n], pv, pc, hp[:, n])
    hess = ca.diagcat(*ca.horzsplit(hs, NZS), h_n)
    grad = ca.vertcat(ca.vec(gs), g_n)
    xnext = ca.horzcat(xs[:, 1:], xlast)
    gap = ca.vec(xns - xnext)
    ja = _dynamics_jacobian(n, abs_)
    cost = ca.sum2(cs) + c_n
    lba = uba = -gap
    if constraint_slots(cfg):
        cmat, lower = _corridor_rows(cfg, z, hp, goff)
        ja = _interleave(cfg, ja, cmat)
        lba = _interleave(cfg, lba, lower)
        uba = _interleave(cfg, uba, ca.DM.inf(lower.numel()))
    _ = x0  # the initial state enters through the bounds; kept as an input for a stable API
    return ca.Function('r2t_lin', [z, x0, ref, pv, pc, hp, goff],
                       [hess, grad, ja, -gap, cost, lba, uba],
                       ['z', 'x0', 'ref', 'pv', 'pc', 'hp', 'goff'],
                       ['H', 'g', 'A', 'b', 'cost', 'lba', 'uba'])


def build_step_function(cfg: PlannerConfig):
    """Return the plant step ``f(x, u, pv) -> x_next`` (RK4 with ``mpc.substeps``)."""
    return _symbolic_parts(cfg, cfg.mpc.substeps)[0]


def build_rti_functions(cfg: PlannerConfig, lin):
    """Return the per-step glue as CasADi functions ``(qp_data, update, shift)``.

    Every crossing between numpy and CasADi costs about 0.3 ms for a vector of the decision
    vector's size (more than the linearisation's arithmetic), so the solver keeps the decision
    vector as a CasADi matrix and does the per-step bookkeeping in these (compiled) functions:

    * ``qp_data(z, x0, ref, pv, pc, lbz, ubz, hp, goff) -> (H, g, A, lba, uba, lb, ub, z0,
      bad)``: the QP of :func:`build_qp_function` at ``z`` with its first state replaced by
      ``x0`` (``z0``), its step bounds ``lbz - z0 .. ubz - z0`` (the initial state fixed) and
      ``bad``, the number of non-finite entries of ``b``;
    * ``update(z0, dz) -> (z0 + dz, max |dz|, bad)``, ``bad`` the non-finite entries of ``dz``;
    * ``shift(z, pv) -> z'``: one stage forward, the last input held and the last state
      simulated (the next step's warm start).
    """
    import casadi as ca

    n = cfg.mpc.horizon
    nz = n * NZS + NX
    z = ca.MX.sym('z', nz)
    x0 = ca.MX.sym('x0', NX)
    ref = ca.MX.sym('ref', 2, n + 1)
    pv = ca.MX.sym('pv', 6)
    pc = ca.MX.sym('pc', NPC)
    lbz = ca.MX.sym('lbz', nz)
    ubz = ca.MX.sym('ubz', nz)
    hp = ca.MX.sym('hp', HP_ROWS, n + 1)
    goff = ca.MX.sym('goff', SLOTS, n)
    z0 = ca.vertcat(x0, z[NX:])
    h, g, a, b, _, lba, uba = lin(z0, x0, ref, pv, pc, hp, goff)
    still = ca.MX.zeros(NX)
    lb = ca.vertcat(still, lbz[NX:] - z[NX:])
    ub = ca.vertcat(still, ubz[NX:] - z[NX:])
    bad_b = ca.sum1(1 - (ca.fabs(b) < ca.inf))
    qp_data = ca.Function('r2t_qp_data', [z, x0, ref, pv, pc, lbz, ubz, hp, goff],
                          [h, g, a, lba, uba, lb, ub, z0, bad_b])
    dz = ca.MX.sym('dz', nz)
    update = ca.Function('r2t_update', [z, dz],
                         [z + dz, ca.mmax(ca.fabs(dz)), ca.sum1(1 - (ca.fabs(dz) < ca.inf))])
    f = build_step_function(cfg)
    x_last = z[n * NZS:]
    u_last = z[(n - 1) * NZS + NX:n * NZS]
    shifted = ca.vertcat(z[NZS:n * NZS], x_last, u_last, f(x_last, u_last, pv))
    shift = ca.Function('r2t_shift', [z, pv], [shifted])
    return qp_data, update, shift


def _compile(fun, cfg: PlannerConfig) -> Any:
    """Generate C for ``fun``, compile it (cached by content) and return the loaded function.

    Returns ``fun`` unchanged (CasADi's virtual machine) when no C compiler is found.
    """
    import casadi as ca

    cc = shutil.which(os.environ.get('CC', 'gcc')) or shutil.which('cc')
    if cc is None:
        return fun
    cache = Path(os.path.expanduser(cfg.solver.cache_dir))
    with tempfile.TemporaryDirectory() as tmp:
        name = f'{fun.name()}.c'
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            fun.generate(name, {'with_header': False})
        finally:
            os.chdir(cwd)
        src = Path(tmp) / name
        flags = list(CFLAGS)
        tag = f'{ca.__version__}:{CODE_VERSION}:{" ".join(flags)}'
        key = hashlib.sha256(src.read_bytes() + tag.encode()).hexdigest()[:20]
        lib = cache / f'{fun.name()}_{key}.so'
        if not lib.is_file():
            _make_cache(cache)
            part = lib.with_suffix(f'.{os.getpid()}.part')
            cmd = [cc, *flags, '-fPIC', '-shared', '-o', str(part), str(src), '-lm']
            try:
                subprocess.run(cmd, check=True, capture_output=True, timeout=600)
            except (OSError, subprocess.SubprocessError) as e:
                detail = getattr(e, 'stderr', b'') or b''
                raise SolverError(f'compiling {fun.name()} with {cc} failed: {e} '
                                  f'{detail.decode(errors="replace")[:500]}') from e
            os.replace(part, lib)
    return ca.external(fun.name(), str(lib))


def _make_cache(cache: Path) -> None:
    """Create the compiled-function cache folder (``solver.cache_dir``).

    :raises mpc_planner_node.errors.ConfigError: it is a file, or cannot be created.
    """
    from mpc_planner_node.errors import ConfigError

    if cache.exists() and not cache.is_dir():
        raise ConfigError(f'solver.cache_dir {cache}: is a file, expected a folder (for the '
                          'compiled solver functions)')
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f'solver.cache_dir {cache}: cannot create the folder '
                          f'({e.strerror or e})') from e


def _qp_solver(cfg: PlannerConfig, h_sp: Any, a_sp: Any) -> Any:
    """Return the CasADi QP solver (``solver.qp_solver``) for the sparsities ``h_sp, a_sp``.

    :raises SolverError: CasADi cannot create it.
    """
    import casadi as ca

    n = cfg.mpc.horizon
    opts: dict[str, Any] = {'error_on_fail': False}
    name = cfg.solver.qp_solver
    if name == 'hpipm':
        opts.update({'N': n, 'nx': [NX] * (n + 1), 'nu': [NU] * n + [0],
                     'ng': [0] + [constraint_slots(cfg)] * n,
                     # 'speed_abs': the interior point without the residual computations
                     # (it stops on the duality measure): 7 instead of 9 iterations a step,
                     # each cheaper, and steps within 6e-3 of 'speed' on the real drive's
                     # QPs (measured).  One QP per step is an approximation anyway; a
                     # failed QP is retried (see step())
                     'hpipm': {'iter_max': 100, 'mode': 'speed_abs', 'warm_start': 0,
                               'res_g_max': 1e-5, 'res_b_max': 1e-8, 'res_d_max': 1e-8,
                               'res_m_max': 1e-6}})
    elif name == 'qpoases':
        opts.update({'printLevel': 'none', 'sparse': True})
    elif name == 'osqp':
        opts.update({'osqp': {'verbose': False, 'eps_abs': 1e-6, 'eps_rel': 1e-6,
                              'max_iter': 20000}, 'warm_start_primal': True})
    try:
        return ca.conic('r2t_qp', name, {'h': h_sp, 'a': a_sp}, opts)
    except RuntimeError as e:
        raise SolverError(f'cannot create the {name} QP solver: {e}') from e


@dataclass
class StepStats:
    """What one MPC step cost and how it went."""

    ok: bool
    qp_status: str
    t_lin_s: float
    t_qp_s: float
    iterations: int
    retried: bool = False
    fallback: bool = False
    #: the step needed the recovery QPs (see :meth:`RtiSolver.step`), and what they cost [s]
    recovered: bool = False
    t_recovery_s: float = 0.0
    #: interior-point iterations of the step's QPs, summed (HPIPM's ``iter_count``)
    qp_iterations: int = 0


class _Horizon:
    """What both solvers share: the decision vector ``z`` (numpy), rollouts and shifting."""

    cfg: PlannerConfig
    n: int
    nz: int
    pv: np.ndarray
    z: np.ndarray
    cold: bool

    def simulate(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return the plant state after one ``ts_s`` from ``x`` under ``u`` (compiled RK4)."""
        return np.asarray(self._f(x, u, self.pv)).ravel()

    def reset(self, x0: np.ndarray) -> None:
        """Start from scratch at ``x0`` (cold start).

        The initial guess is a feasible-ish rollout: steering and ``ax`` are brought back to
        zero at the input limits, the speed is held, so the first linearisation is sane.
        """
        b = self.cfg.bounds
        ts = self.cfg.mpc.ts_s
        ddmax = math.radians(b.ddelta_max_degps)
        z = np.empty(self.nz)
        x = np.asarray(x0, dtype=float).copy()
        for k in range(self.n):
            u = np.array([np.clip(-x[6] / ts, -ddmax, ddmax),
                          np.clip(-x[7] / ts, b.dax_min_mps3, b.dax_max_mps3)])
            z[k * NZS:k * NZS + NX] = x
            z[k * NZS + NX:(k + 1) * NZS] = u
            x = self.simulate(x, u)
            x[2] = min(max(x[2], b.vx_min_mps), b.vx_max_mps)
        z[self.n * NZS:] = x
        self.z = z
        self.cold = True

    def shift(self) -> None:
        """Shift the last solution one stage forward (the next step's warm start)."""
        n, z = self.n, self.z
        new = np.empty_like(z)
        new[:(n - 1) * NZS] = z[NZS:n * NZS]
        new[(n - 1) * NZS:(n - 1) * NZS + NX] = z[n * NZS:]
        u_last = z[(n - 1) * NZS + NX:n * NZS]
        new[(n - 1) * NZS + NX:n * NZS] = u_last
        new[n * NZS:] = self.simulate(z[n * NZS:], u_last)
        self.z = new

    @property
    def u0(self) -> np.ndarray:
        """The first input of the current solution."""
        return self.z[NX:NZS].copy()

    def predicted_states(self) -> np.ndarray:
        """Return the predicted states, shape ``(N+1, 8)``."""
        n = self.n
        z = self.z
        xs = z[:n * NZS].reshape(n, NZS)[:, :NX]
        return np.vstack([xs, z[n * NZS:]])


class _CorridorSource:
    """The corridor parameter ``hp`` of each QP (:mod:`mpc_planner_node.corridor`).

    On an axis-aligned rectangle the corridor of every point is the rectangle's four edges,
    so ``hp`` is computed once; on any other area it is rebuilt from the iterate before each
    QP (the previous solution, shifted, with the plant state as stage 0).
    """

    def __init__(self, cfg: PlannerConfig) -> None:
        import casadi as ca

        self.n = cfg.mpc.horizon
        self.builder = make_corridor(cfg)
        self.static = None
        if constraint_slots(cfg) == 0:
            x0, y0, x1, y1 = cfg.track.shape.bounds
            one = self.builder.halfplanes(np.array([[(x0 + x1) / 2, (y0 + y1) / 2]]))
            self.static = ca.DM(np.repeat(one, self.n + 1, axis=1))

    def points(self, z: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Return the predicted positions ``(N+1) x 2`` of ``z`` with stage 0 at ``x0``."""
        n = self.n
        pts = np.vstack([z[:n * NZS].reshape(n, NZS)[:, :2], z[n * NZS:n * NZS + 2]])
        pts[0] = x0[:2]
        return pts

    def at(self, zd: Any, x0: np.ndarray) -> Any:
        """Return ``hp`` (CasADi) for the iterate ``zd`` (CasADi) at plant state ``x0``."""
        import casadi as ca

        if self.static is not None:
            return self.static
        z = np.asarray(zd.full(), dtype=float).ravel()
        return ca.DM(self.builder.halfplanes(self.points(z, x0)))


class RtiSolver(_Horizon):
    """Real-time-iteration SQP for the paper's MPC (see the module docstring).

    The decision vector lives as a CasADi matrix between steps (``self.z`` converts on
    access): each numpy/CasADi crossing of a vector this size costs about 0.3 ms, so a step
    does its bookkeeping in compiled functions (:func:`build_rti_functions`).

    :param cfg: planner configuration.
    :raises SolverError: the QP plugin is missing or the compilation failed.
    """

    def __init__(self, cfg: PlannerConfig) -> None:
        import casadi as ca

        self.cfg = cfg
        self.n = cfg.mpc.horizon
        self.nz = self.n * NZS + NX
        t0 = time.perf_counter()
        lin = build_qp_function(cfg)
        step = build_step_function(cfg)
        qp_data, update, shift = build_rti_functions(cfg, lin)
        if cfg.solver.compile:
            qp_data, update, shift, step = (_compile(f, cfg)
                                            for f in (qp_data, update, shift, step))
        self._qp_data, self._update, self._shift = qp_data, update, shift
        self._f = step
        self.build_time_s = time.perf_counter() - t0
        self.pv = vehicle_vector(cfg.vehicle)
        self.pc = cost_vector(cfg)
        self._pvd, self._pcd = ca.DM(self.pv), ca.DM(self.pc)
        # the QP's bounds as CasADi vectors: normal, relaxed (a retry), free (the recovery)
        self._bounds = {
            key: tuple(ca.DM(v) for v in bounds_vectors(cfg, relaxed=key is not False,
                                                        free_position=key == 'free'))
            + (ca.DM(corridor_offsets(cfg, relaxed=key is not False,
                                      free_position=key == 'free')),)
            for key in (False, True, 'free')}
        self._corridor = _CorridorSource(cfg)
        self._qp = _qp_solver(cfg, lin.sparsity_out(0), lin.sparsity_out(2))
        self._zd = ca.DM.zeros(self.nz, 1)
        self._dz_max = math.inf
        self._qp_iters = 0
        self.cold = True
        self._ipopt: IpoptSolver | None = None
        self._last_fallback = False

    @property
    def z(self) -> np.ndarray:
        """The decision vector (a numpy copy; assigning one replaces it)."""
        return np.asarray(self._zd.full(), dtype=float).ravel()

    @z.setter
    def z(self, value: np.ndarray) -> None:
        import casadi as ca

        self._zd = ca.DM(np.asarray(value, dtype=float).reshape(-1))

    def shift(self) -> None:
        """Shift the last solution one stage forward (the next step's warm start)."""
        self._zd = self._shift(self._zd, self._pvd)

    @property
    def u0(self) -> np.ndarray:
        """The first input of the current solution."""
        return np.asarray(self._zd[NX:NZS].full(), dtype=float).ravel()

    def _qp_step(self, x0: np.ndarray, ref: np.ndarray, relaxed: bool | str
                 ) -> tuple[bool, str, float, float]:
        t0 = time.perf_counter()
        lbz, ubz, goff = self._bounds[relaxed]
        hp = self._corridor.at(self._zd, x0)
        h, g, a, lba, uba, lb, ub, z0, bad = self._qp_data(self._zd, x0, ref, self._pvd,
                                                          self._pcd, lbz, ubz, hp, goff)
        t1 = time.perf_counter()
        if float(bad) > 0:
            return False, 'non-finite linearisation', t1 - t0, 0.0
        try:
            sol = self._qp(h=h, g=g, a=a, lba=lba, uba=uba, lbx=lb, ubx=ub)
        except RuntimeError as e:  # CasADi refuses an ill-posed QP
            return False, f'QP error: {str(e).splitlines()[-1][:120]}', t1 - t0, 0.0
        t2 = time.perf_counter()
        stats = self._qp.stats()
        self._qp_iters += int(stats.get('iter_count', 0))
        ok = bool(stats.get('success', False))
        status = str(stats.get('return_status', ''))
        if ok:
            z_new, dz_max, bad = self._update(z0, sol['x'])
            if float(bad) > 0:
                ok, status = False, 'non-finite step'
            else:
                self._zd = z_new
                self._dz_max = float(dz_max)
        return ok, status, t1 - t0, t2 - t1

    def _helper(self) -> IpoptSolver:
        if self._ipopt is None:
            self._ipopt = IpoptSolver(self.cfg)
        return self._ipopt

    def step(self, x0: np.ndarray, ref: np.ndarray) -> StepStats:
        """Solve the MPC problem at plant state ``x0`` for reference ``ref`` (2 x N+1).

        Warm (the usual case): one SQP iteration.  Cold (after :meth:`reset`: the first step,
        after every inserted stop and after a fallback): up to ``solver.init_iterations`` SQP
        iterations from a rollout.  A failed QP is retried with the relaxed bounds.  If that
        fails too the step is *recovered* in bounded time (:meth:`_recover`): the same QP with
        the position bounds of the later stages dropped, then that from a fresh rollout.  Only
        when those fail as well is IPOPT tried (``solver.ipopt_fallback``, off by default),
        and otherwise the previous solution (shifted) is kept, the step is reported as a
        fallback and the next step starts cold.
        """
        if self._last_fallback:
            self.reset(x0)
        self._qp_iters = 0
        z_keep = self._zd  # the shifted solution; x0 enters through qp_data
        ok, status, retried, done, t_lin, t_qp = self._sqp(x0, ref)
        recovered, t_rec = False, 0.0
        if not ok:
            t0 = time.perf_counter()
            ok, st2 = self._recover(z_keep, x0, ref)
            t_rec = time.perf_counter() - t0
            recovered = ok
            status = f'{status}; recovery: {st2}'
        if not ok and self.cfg.solver.ipopt_fallback:
            ok, st2, tq = self._helper().solve_from(self._with_x0(z_keep, x0), x0, ref)
            t_qp += tq
            status = f'qp {status}; ipopt: {st2}'
            if ok:
                self.z = self._ipopt.z.copy()
        fallback = not ok
        self._last_fallback = fallback
        if fallback:
            self.z = self._with_x0(z_keep, x0)
        else:
            self.cold = False
        return StepStats(ok=ok, qp_status=status, t_lin_s=t_lin, t_qp_s=t_qp,
                         iterations=done, retried=retried, fallback=fallback,
                         recovered=recovered, t_recovery_s=t_rec, qp_iterations=self._qp_iters)

    def _sqp(self, x0: np.ndarray, ref: np.ndarray) -> tuple[bool, str, bool, int, float, float]:
        """Run the step's SQP iterations (one warm, up to ``init_iterations`` cold).

        A failed QP is retried once with the relaxed bounds.  Returns ``(ok, status, retried,
        iterations done, linearisation time, QP time)``.
        """
        t_lin = t_qp = 0.0
        iters = self.cfg.solver.init_iterations if self.cold else 1
        ok, status, retried = False, '', False
        done = 0
        for _ in range(iters):
            z_before = self._zd
            ok, status, tl, tq = self._qp_step(x0, ref, relaxed=False)
            t_lin += tl
            t_qp += tq
            if not ok:
                retried = True
                self._zd = z_before
                ok, st2, tl, tq = self._qp_step(x0, ref, relaxed=True)
                status = f'{status}; relaxed: {st2}'
                t_lin += tl
                t_qp += tq
            done += 1
            if not ok:
                self._zd = z_before
                break
            if self.cold and self._dz_max < 1e-4:
                break
        return ok, status, retried, done, t_lin, t_qp

    @staticmethod
    def _with_x0(zd: Any, x0: np.ndarray) -> np.ndarray:
        """Return the CasADi vector ``zd`` as numpy with its first state set to ``x0``."""
        z = np.asarray(zd.full(), dtype=float).ravel()
        z[:NX] = x0
        return z

    def _recover(self, z_keep: Any, x0: np.ndarray, ref: np.ndarray) -> tuple[bool, str]:
        """Solve a step the QP could not: bounded work, at most ``1 + 3`` QPs.

        First the QP from the shifted solution with the later stages' position bounds dropped
        (:func:`bounds_vectors` ``free_position``); then, from a fresh rollout, up to three
        such SQP iterations.  The first stages keep their bounds, and the adaptive position
        weights still pull the car inwards; the finished plan is checked against the track.
        """
        self._zd = z_keep
        ok, status, _, _ = self._qp_step(x0, ref, relaxed='free')
        if ok:
            return True, f'free position bounds: {status}'
        self.reset(x0)
        for i in range(3):
            z_before = self._zd
            ok, status, _, _ = self._qp_step(x0, ref, relaxed='free')
            if not ok:
                self._zd = z_before
                return i > 0, f'cold, free position bounds, iteration {i + 1}: {status}'
        return True, 'cold, free position bounds'


class IpoptSolver(_Horizon):
    """The same problem solved to convergence by IPOPT at every step (exact Hessian).

    Warm-started from the shifted previous solution; for comparison with the RTI.
    """

    def __init__(self, cfg: PlannerConfig) -> None:
        import casadi as ca

        self.cfg = cfg
        self.n = n = cfg.mpc.horizon
        self.nz = n * NZS + NX
        t0 = time.perf_counter()
        f, rs, ri, rt = _symbolic_parts(cfg)
        step = build_step_function(cfg)
        self._f = _compile(step, cfg) if cfg.solver.compile else step
        nlp = self._nlp_problem(rs, ri, rt, f)
        opts = {'ipopt': {'print_level': 0, 'max_iter': cfg.solver.ipopt_max_iter,
                          'tol': 1e-6, 'warm_start_init_point': 'yes',
                          'mu_init': 1e-3, 'sb': 'yes', 'max_cpu_time': 5.0},
                'print_time': False, 'error_on_fail': False}
        self._nlp = ca.nlpsol('r2t_ipopt', 'ipopt', nlp, opts)
        self.build_time_s = time.perf_counter() - t0
        self.pv = vehicle_vector(cfg.vehicle)
        self.pc = cost_vector(cfg)
        self.lbz, self.ubz = bounds_vectors(cfg)
        self._corridor = _CorridorSource(cfg)
        self._goff = corridor_offsets(cfg)[:constraint_slots(cfg)].ravel(order='F')
        self.z = np.zeros(self.nz)
        self._lam_g = np.zeros(n * NX + len(self._goff))
        self._lam_x = np.zeros(self.nz)
        self.cold = True
        self.last_iterations = 0

    def _nlp_problem(self, rs: Any, ri: Any, rt: Any, f: Any) -> dict[str, Any]:
        """Return the NLP: the cost, the dynamics gaps and the corridor rows (``g >= 0``)."""
        import casadi as ca

        n = self.n
        ns = constraint_slots(self.cfg)
        z = ca.MX.sym('z', self.nz)
        par = ca.MX.sym('p', 2 * (n + 1) + 6 + NPC + HP_ROWS * (n + 1) + ns * n)
        ref = ca.reshape(par[:2 * (n + 1)], 2, n + 1)
        pv = par[2 * (n + 1):2 * (n + 1) + 6]
        o = 2 * (n + 1) + 6
        pc = par[o:o + NPC]
        hp = ca.reshape(par[o + NPC:o + NPC + HP_ROWS * (n + 1)], HP_ROWS, n + 1)
        goff = ca.reshape(par[o + NPC + HP_ROWS * (n + 1):], ns, n)
        stages = ca.reshape(z[:n * NZS], NZS, n)
        xs, us = stages[:NX, :], stages[NX:, :]
        xall = ca.horzcat(xs, z[n * NZS:])
        xnext = ca.horzcat(xs[:, 1:], z[n * NZS:])
        gaps = f.map(n, 'serial')(xs, us, ca.repmat(pv, 1, n)) - xnext
        res_x = rs.map(n + 1, 'serial')(xall, ref, ca.repmat(pv, 1, n + 1),
                                        ca.repmat(pc, 1, n + 1), hp)
        res_u = ri.map(n, 'serial')(us, ca.repmat(pc, 1, n))
        cost = (ca.sumsqr(res_x) + ca.sumsqr(res_u)
                + ca.sumsqr(rt(z[n * NZS:], pc, hp[:, n])))
        nxm, nym = hp[0:ns, 1:], hp[SLOTS:SLOTS + ns, 1:]
        corr = (nxm * ca.repmat(xnext[0, :], ns, 1) + nym * ca.repmat(xnext[1, :], ns, 1)
                - hp[2 * SLOTS:2 * SLOTS + ns, 1:] - goff)
        return {'x': z, 'p': par, 'f': cost, 'g': ca.vertcat(ca.vec(gaps), ca.vec(corr))}

    def solve_from(self, z_init: np.ndarray, x0: np.ndarray, ref: np.ndarray,
                   lam: bool = False) -> tuple[bool, str, float]:
        """Solve from the guess ``z_init``; on success ``self.z`` holds the solution.

        :param lam: warm-start the multipliers from the previous solve as well.
        :returns: ``(ok, IPOPT return status, seconds)``.
        """
        hp = np.asarray(self._corridor.at(_as_dm(z_init), x0).full())
        par = np.concatenate([np.asarray(ref, dtype=float).ravel(order='F'), self.pv, self.pc,
                              hp.ravel(order='F'), self._goff])
        lb = self.lbz.copy()
        ub = self.ubz.copy()
        lb[:NX] = x0
        ub[:NX] = x0
        z0 = np.clip(np.asarray(z_init, dtype=float), lb, ub)
        kw = {'lam_g0': self._lam_g, 'lam_x0': self._lam_x} if lam else {}
        t0 = time.perf_counter()
        ngap = self.n * NX
        ubg = np.concatenate([np.zeros(ngap), np.full(len(self._goff), np.inf)])
        sol = self._nlp(x0=z0, p=par, lbx=lb, ubx=ub, lbg=0, ubg=ubg, **kw)
        dt = time.perf_counter() - t0
        stats = self._nlp.stats()
        ok = bool(stats.get('success', False))
        self.last_iterations = int(stats.get('iter_count', 0))
        if ok:
            self.z = np.asarray(sol['x']).ravel()
            self._lam_g = np.asarray(sol['lam_g']).ravel()
            self._lam_x = np.asarray(sol['lam_x']).ravel()
        return ok, str(stats.get('return_status', '')), dt

    def step(self, x0: np.ndarray, ref: np.ndarray) -> StepStats:
        """Solve the nonlinear problem at ``x0`` to convergence from the shifted solution.

        A failed solve is retried once from a fresh rollout; if that fails too the previous
        solution is kept (fallback).
        """
        z_keep = self.z.copy()
        ok, status, dt = self.solve_from(z_keep, x0, ref, lam=not self.cold)
        retried = False
        if not ok:
            retried = True
            self.reset(x0)
            ok, status, dt2 = self.solve_from(self.z, x0, ref)
            dt += dt2
        if ok:
            self.cold = False
        else:
            self.z = z_keep
            self.z[:NX] = x0
        return StepStats(ok=ok, qp_status=status, t_lin_s=0.0, t_qp_s=dt,
                         iterations=self.last_iterations, retried=retried, fallback=not ok)


def _as_dm(z: np.ndarray) -> Any:
    import casadi as ca

    return ca.DM(np.asarray(z, dtype=float).reshape(-1))


def make_solver(cfg: PlannerConfig) -> RtiSolver:
    """Return the solver ``cfg.solver.method`` names."""
    if cfg.solver.method == 'ipopt':
        return IpoptSolver(cfg)
    return RtiSolver(cfg)
