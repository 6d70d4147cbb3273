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
import math
import time
from typing import Any

import numpy as np

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.corridor import HP_ROWS, SLOTS
from mpc_planner_node.ocp_bounds import (
    NZS,
    bounds_vectors,
    constraint_slots,
    corridor_offsets,
    cost_vector,
    make_corridor,
    prediction_substeps,
    terminal_radius,
    vehicle_vector,
)
from mpc_planner_node.ocp_model import (
    CFLAGS,
    CODE_VERSION,
    NPC,
    SolverError,
    _compile,
    _qp_solver,
    _symbolic_parts,
    build_qp_function,
    build_rti_functions,
    build_step_function,
)
from road2track_core.vehicle import NX

#: names kept importable from here (they moved to ocp_bounds / ocp_model)
__all__ = ['CFLAGS', 'CODE_VERSION', 'NPC', 'NZS', 'IpoptSolver', 'RtiSolver', 'SolverError',
           'StepStats', '_symbolic_parts', 'bounds_vectors', 'build_qp_function',
           'build_rti_functions', 'build_step_function', 'constraint_slots',
           'corridor_offsets', 'cost_vector', 'make_corridor', 'make_solver',
           'prediction_substeps', 'terminal_radius', 'vehicle_vector']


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

    def resume_along(self, x0: np.ndarray, s_m: float) -> None:
        """Start again at ``x0``, ``s_m`` along the current prediction (after an inserted stop).

        The guess is the rest of the prediction, from the first stage at least ``s_m`` along
        it, shifted (:meth:`shift`) to the front: a path known to stay inside the corridor and
        to end where the car can still turn (the terminal circle). A rollout from ``x0``
        instead runs straight on, and a stop made facing a near edge (an arm of a U) left the
        QP no way out. The steps after it start cold (``solver.init_iterations``).
        """
        xy = self.predicted_states()[:, :2]
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        for _ in range(min(int(np.searchsorted(arc, s_m - 1e-9)), self.n)):
            self.shift()
        z = self.z
        z[:NX] = x0
        self.z = z
        self.cold = True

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
