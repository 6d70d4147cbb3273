#!/usr/bin/env python3
"""Benchmark the offline planner: seconds per simulated minute, time per MPC step, failures.

Plans the seeded synthetic urban drive (:mod:`mpc_planner_node.urban`) with the fast solver
(RTI: one Gauss-Newton SQP step per MPC step, HPIPM, compiled linearisation) and with IPOPT
(converged every step, exact Hessian, warm start) on the same reference (IPOPT on its first
``--ipopt-seconds`` only: it is ~10x slower), and prints measured numbers.  The design target is
a 25-minute drive (15,000 steps, Np = 90) in at most 60 s on 2 cores with no failed steps.

    .venv/bin/python benchmarks/bench_planner.py                 # 5 min RTI + 30 s IPOPT
    .venv/bin/python benchmarks/bench_planner.py --minutes 25    # the full target drive
    .venv/bin/python benchmarks/bench_planner.py --qp qpoases    # another QP solver

Compilation of the generated C code happens once per code version (cached under
``~/.cache/road2track``) and is reported separately; it is not part of the per-step times.
"""

import argparse
import dataclasses
import os
import time

import numpy as np


def run(method: str, minutes: float, seed: int, qp: str, jobs_note: str) -> dict:
    """Plan ``minutes`` of the synthetic drive with ``method`` and return the measurements."""
    from mpc_planner_node.config import PlannerConfig
    from mpc_planner_node.ocp import make_solver
    from mpc_planner_node.pipeline import plan_urban

    cfg = PlannerConfig()
    cfg = dataclasses.replace(cfg, solver=dataclasses.replace(cfg.solver, method=method,
                                                              qp_solver=qp))
    t0 = time.perf_counter()
    solver = make_solver(cfg)
    build = time.perf_counter() - t0
    out = plan_urban(minutes * 60.0, seed=seed, cfg=cfg, solver=solver)
    s = out.report['solver']
    r = out.result.stats
    steps = np.array(r.step_time_s)
    sim_min = out.result.plan.duration_s / 60.0
    planning_s = float(steps.sum())
    return {
        'method': s['method'], 'minutes': sim_min, 'steps': len(steps),
        'build_s': build, 'wall_s': r.wall_time_s,
        's_per_sim_min': r.wall_time_s / sim_min,
        'solve_s_per_sim_min': planning_s / sim_min,
        'median_ms': float(np.median(steps) * 1e3), 'p95_ms': float(np.percentile(steps, 95)
                                                                    * 1e3),
        'max_ms': float(steps.max() * 1e3),
        'lin_ms': s['linearise_ms_median'], 'qp_ms': s['qp_ms_median'],
        'failed': s['failed_steps'], 'retried': s['retried_steps'],
        'fallback': s['fallback_steps'], 'violations': len(out.report['violations']),
        'msdv_y_pct': out.report['msdv_mps1_5']['y']['difference_pct'],
        'msdv_x_ratio': out.report['msdv_mps1_5']['x']['ratio'],
        'note': jobs_note,
    }


def main() -> None:
    """Run the benchmark and print one line per solver."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--minutes', type=float, default=5.0, help='RTI drive length [min]')
    p.add_argument('--ipopt-seconds', type=float, default=30.0,
                   help='IPOPT drive length [s] (0: skip)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--qp', default='hpipm', help='QP solver of the RTI')
    a = p.parse_args()
    load = os.getloadavg()[0]
    note = f'{os.cpu_count()} cores, load {load:.1f} at start'
    rows = [run('rti', a.minutes, a.seed, a.qp, note)]
    if a.ipopt_seconds > 0:
        rows.append(run('ipopt', a.ipopt_seconds / 60.0, a.seed, a.qp, note))
    print(f'planner benchmark: synthetic urban drive seed {a.seed}, Np = 90, Ts = 0.1 s '
          f'({note})')
    hdr = (f'{"solver":<12}{"sim min":>8}{"steps":>7}{"s/sim min":>10}{"median ms":>10}'
           f'{"p95 ms":>8}{"max ms":>9}{"lin ms":>8}{"qp ms":>7}{"failed":>7}{"retried":>8}'
           f'{"fallbk":>7}{"MSDV_y %":>9}')
    print(hdr)
    for r in rows:
        print(f'{r["method"]:<12}{r["minutes"]:>8.2f}{r["steps"]:>7}{r["s_per_sim_min"]:>10.2f}'
              f'{r["median_ms"]:>10.2f}{r["p95_ms"]:>8.2f}{r["max_ms"]:>9.0f}'
              f'{(r["lin_ms"] or 0):>8.2f}{(r["qp_ms"] or 0):>7.2f}{r["failed"]:>7}'
              f'{r["retried"]:>8}{r["fallback"]:>7}{r["msdv_y_pct"]:>9.1f}')
    rti = rows[0]
    print(f'RTI: solver build {rti["build_s"]:.1f} s (compiled code cached); '
          f'projected 25-minute drive: {rti["s_per_sim_min"] * 25:.0f} s '
          f'(target <= 60 s), solve time only {rti["solve_s_per_sim_min"] * 25:.0f} s')
    if len(rows) > 1:
        print(f'IPOPT / RTI median step time: {rows[1]["median_ms"] / rti["median_ms"]:.1f}x')


if __name__ == '__main__':
    main()
