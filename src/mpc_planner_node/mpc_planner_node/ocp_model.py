"""The OCP's model in CasADi: stage residuals, the Gauss-Newton QP, compiling, the QP solver.

See :mod:`mpc_planner_node.ocp` for the problem (cost, dynamics, decision vector); this module
builds its CasADi functions (:func:`build_qp_function`, :func:`build_rti_functions`), compiles
them to C (cached by content) and creates the QP solver.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import tempfile
from typing import Any

import numpy as np

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.corridor import HP_ROWS, SLOTS
from mpc_planner_node.errors import ConfigError, Error
from mpc_planner_node.ocp_bounds import NZS, constraint_slots, prediction_substeps
from road2track_core.vehicle import NU, NX, rk4_step

NPC = 12  # length of the cost parameter vector
#: Version of the generated code; part of the compiled-function cache key.
CODE_VERSION = 8
#: Compiler flags of the generated code (-O3 / -march=native measured no faster here).
CFLAGS = ('-O2',)


class SolverError(Error, RuntimeError):
    """A solver could not be built (missing plugin, compilation failure)."""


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
