#!/usr/bin/env python3
"""Benchmark the offline planner on a real and a synthetic drive: fidelity, speed, failures.

Plans, with the default configuration (RTI: one Gauss-Newton SQP step per MPC step, HPIPM,
compiled linearisation; the equiripple low-pass and the 0.02 Hz drift removal):

* the **real drive** in ``test/data/real_drives`` (291 s, Toyota Corolla, phone
  accelerometer; ``--real-repeat N`` plans it N times end to end, 5 x = 24 min, for the speed
  target), and
* the seeded **synthetic urban drive** (:mod:`mpc_planner_node.urban`, ``--minutes``), and
* drives that start at **motorway speed** (27 m/s) and go urban
  (:func:`mpc_planner_node.urban.motorway_start_drive`, ``--motorway-seeds``, 5.5 min each),

then prints, per drive, the MSDV table against the raw on-road reference (ISO 2631-1 Wf, no
low-pass), the filters' kept share, the solver statistics and the targets of issue 13 as met or
not met:

* MSDV_y and MSDV_total within +-10 % of the road, MSDV_x within +-25 %;
* zero failed steps, every point inside the track with its margin;
* 25 min of driving planned in <= 60 s on 2 cores, p95 step <= 10 ms;
* no step, recovered ones included, longer than 100 ms of recovery;

and, at the end, the **open-loop fidelity table** of every drive (issue 25, via
:mod:`motion_sickness.fidelity`): MSDV_x, MSDV_y within +-10 % of the road, the correlation of
the weighted signals at the best lag (>= 0.7 for x, >= 0.85 for y), the worst octave band of
those holding >= 10 % of the road's dose (+-20 %), the worst running MSDV from 180 s (+-15 %),
and the yaw dose (MSDV of the yaw acceleration) against the road's.

    .venv/bin/python benchmarks/bench_planner.py                      # real 1x + synthetic 5 min
    .venv/bin/python benchmarks/bench_planner.py --real-repeat 5 --minutes 25   # the targets

Compilation of the generated C code happens once per code version (cached under
``~/.cache/road2track``) and is reported separately; it is not part of the per-step times.  The
machine's load is printed: on a shared or virtual machine the times are upper bounds.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import time

import numpy as np

#: The real drive, bundled in the repository (MIT licence beside it).
REAL = Path(__file__).resolve().parents[1] / 'test' / 'data' / 'real_drives' / \
    'corolla_auckland_trip1_20hz.csv'


def real_reference(path: Path, repeat: int):
    """Return the real drive as a raw Reference, repeated ``repeat`` times end to end."""
    from mpc_planner_node.reference import Reference, read_reference

    one = read_reference(path)
    if repeat == 1:
        return one
    dt = float(np.median(np.diff(one.t_s)))
    span = one.t_s[-1] - one.t_s[0] + dt
    t = np.concatenate([one.t_s - one.t_s[0] + i * span for i in range(repeat)])
    cat = [np.tile(a, repeat) for a in (one.ax_mps2, one.ay_mps2, one.v_mps)]
    return Reference(t, *cat, sources=(f'{path.name} x{repeat}',))


def run(name: str, ref, solver) -> dict:
    """Plan ``ref`` and return the measurements."""
    from mpc_planner_node.config import PlannerConfig
    from mpc_planner_node.pipeline import plan_references

    cfg = PlannerConfig()
    c0 = time.process_time()
    out = plan_references([ref], cfg, solver=solver, plan_id=name)
    cpu = time.process_time() - c0
    rep = out.report
    st = out.result.stats
    steps = np.array(st.step_time_s)
    sim_min = out.result.plan.duration_s / 60.0
    return {'name': name, 'rep': rep, 'minutes': sim_min, 'steps': len(steps),
            'wall_s': st.wall_time_s, 's_per_sim_min': st.wall_time_s / sim_min,
            'median_ms': float(np.median(steps) * 1e3),
            'p95_ms': float(np.percentile(steps, 95) * 1e3),
            'max_ms': float(steps.max() * 1e3),
            # where a step's time goes (medians): linearisation + bookkeeping in compiled
            # CasADi code, the QP (HPIPM), and the rest (Python, plant step, dose gain)
            'lin_ms': float(np.median(st.lin_time_s) * 1e3),
            'qp_ms': float(np.median(st.qp_time_s) * 1e3),
            'glue_ms': float(np.median(steps - np.array(st.lin_time_s) - np.array(st.qp_time_s))
                             * 1e3),
            'qp_iter': float(np.median(st.qp_iterations)) if st.qp_iterations else float('nan'),
            'cpu_s': cpu}


def cpu_model() -> str:
    """Return the CPU's model name.

    Hosts of one machine kind differ: times are comparable only on the same model.
    """
    try:
        with open('/proc/cpuinfo', encoding='ascii', errors='replace') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return 'CPU model unknown'


def verdict(ok: bool) -> str:
    """Return MET / NOT MET."""
    return 'MET' if ok else 'NOT MET'


def show(r: dict) -> None:
    """Print one drive's table and its targets."""
    from mpc_planner_node.fidelity import format_report

    rep = r['rep']
    print(f'\n=== {r["name"]}: {r["minutes"]:.1f} simulated min, {r["steps"]} MPC steps')
    print(format_report(rep))
    m = rep['msdv_mps1_5']
    s = rep['solver']
    in_track = not rep['violations'] and \
        rep['track']['min_edge_distance_m'] >= rep['track']['margin_m'] - 1e-9
    per25 = r['s_per_sim_min'] * 25
    rec = s.get('recovery_ms_max') or 0.0
    checks = [
        (f'MSDV_y {m["y"]["difference_pct"]:+.1f} % of the road (+-10 %)',
         abs(m['y']['difference_pct']) <= 10),
        (f'MSDV_total {m["total"]["difference_pct"]:+.1f} % (+-10 %)',
         abs(m['total']['difference_pct']) <= 10),
        (f'MSDV_x {m["x"]["difference_pct"]:+.1f} % (+-25 %)',
         abs(m['x']['difference_pct']) <= 25),
        (f'failed steps {s["failed_steps"]} (0)', s['failed_steps'] == 0),
        (f'inside the track with its margin (min edge distance '
         f'{rep["track"]["min_edge_distance_m"]:.2f} m)', in_track),
        (f'25 min planned in {per25:.0f} s ({r["s_per_sim_min"]:.2f} s per simulated minute; '
         f'<= 60 s)', per25 <= 60),
        (f'p95 step {r["p95_ms"]:.1f} ms (<= 10 ms; median {r["median_ms"]:.1f}, max '
         f'{r["max_ms"]:.0f})', r['p95_ms'] <= 10),
        (f'recoveries {s.get("recovered_steps", 0)}, longest {rec:.1f} ms (<= 100 ms)',
         rec <= 100),
    ]
    for text, ok in checks:
        print(f'  {verdict(ok):<8} {text}')
    print(f'  where a step goes (medians): linearisation {r["lin_ms"]:.2f} ms, QP '
          f'{r["qp_ms"]:.2f} ms ({r["qp_iter"]:.0f} HPIPM iterations), the rest '
          f'{r["glue_ms"]:.2f} ms; process CPU {r["cpu_s"]:.1f} s for {r["wall_s"]:.1f} s wall '
          f'(CPU per 25 min: {r["cpu_s"] / r["minutes"] * 25:.0f} s)')


def fidelity_row(r: dict) -> str:
    """One drive's row of the open-loop fidelity table."""
    fid = r['rep']['fidelity']
    ax = fid['axes']

    def pct(v):
        return '-' if v is None else f'{v:+.1f}'

    def worst_band(a):
        big = [b for b in ax[a]['bands'][:5] if b['road_share'] >= 0.1]
        w = max(big, key=lambda b: abs(b['difference_pct'] or 0), default=None)
        return '-' if w is None else f"{w['label']} {pct(w['difference_pct'])}"

    yaw = pct(ax['yaw']['difference_pct']) if 'yaw' in ax else '-'
    met = sum(t['met'] for t in fid['targets'])
    return (f"| {r['name']} | {pct(ax['x']['difference_pct'])} / {pct(ax['y']['difference_pct'])}"
            f" | {ax['x']['correlation']:.2f} / {ax['y']['correlation']:.2f} | "
            f"{worst_band('x')} / {worst_band('y')} | {pct(ax['x']['running_worst_pct'])} / "
            f"{pct(ax['y']['running_worst_pct'])} | {yaw} ({fid.get('yaw_source', '?')}) | "
            f"{met} of {len(fid['targets'])} |")


def print_fidelity_table(rows: list[dict]) -> None:
    """Print the open-loop fidelity table of every drive."""
    print('\nopen-loop fidelity, plan vs road (ISO 2631-1 Wf, unfiltered):')
    print('| drive | MSDV x / y % | corr x / y | worst band x / y % | running x / y % | '
          'yaw dose % | targets met |')
    print('|---|---|---|---|---|---|---|')
    for r in rows:
        print(fidelity_row(r))


def main() -> None:
    """Run the benchmark and print the tables and verdicts."""
    from mpc_planner_node.config import PlannerConfig
    from mpc_planner_node.ocp import make_solver
    from mpc_planner_node.reference import Reference
    from mpc_planner_node.urban import motorway_start_drive, urban_drive

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--real', type=Path, default=REAL, help='real drive CSV (t, ax, ay, v)')
    p.add_argument('--real-repeat', type=int, default=1, help='plan the real drive N times')
    p.add_argument('--minutes', type=float, default=5.0, help='synthetic drive length [min]')
    p.add_argument('--seed', type=int, default=1, help='synthetic drive seed')
    p.add_argument('--skip-synthetic', action='store_true')
    p.add_argument('--motorway-seeds', default='1',
                   help='comma-separated seeds of motorway-start drives ("" for none)')
    a = p.parse_args()
    note = f'{cpu_model()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at start'
    t0 = time.perf_counter()
    solver = make_solver(PlannerConfig())
    print(f'planner benchmark ({note}); solver build {time.perf_counter() - t0:.1f} s '
          '(compiled code cached)')
    rows = []
    if a.real.is_file():
        rows.append(run(f'real drive {a.real.name} x{a.real_repeat}',
                        real_reference(a.real, a.real_repeat), solver))
    else:
        print(f'real drive {a.real} not found: skipped')
    if not a.skip_synthetic:
        d = urban_drive(a.minutes * 60.0, seed=a.seed)
        rows.append(run(f'synthetic urban drive seed {a.seed}',
                        Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps,
                                  sources=('urban',)), solver))
    for seed in (int(x) for x in a.motorway_seeds.split(',') if x.strip()):
        d = motorway_start_drive(seed=seed)
        rows.append(run(f'motorway start seed {seed}',
                        Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps,
                                  sources=(f'motorway-{seed}',)), solver))
    for r in rows:
        show(r)
    print_fidelity_table(rows)
    print(f'\nload at the end: {os.getloadavg()[0]:.1f}')


if __name__ == '__main__':
    main()
