"""Benchmark of the plan's open-loop fidelity on varied drives (issue 25's open-loop targets).

Per drive the plan (``road2track plan``'s pipeline) against the raw road, ISO 2631-1 Wf:
MSDV_x and MSDV_y [%], the correlation of the weighted signals at their best lag, the worst
running-MSDV deviation from the third minute on [%], and the dose per octave band [% of the
road's; ``*``: a band holding at least 10 % of the road's dose, the ones the target covers],
then the targets missed (:data:`motion_sickness.fidelity.OPEN_LOOP_TARGETS`).

The drives: the bundled real drive whole, at 16.7 Hz cut to 200 s and from its first minute
on; the synthetic urban drive of seeds 1-5 (5 min); motorway starts (27 m/s, then urban) of
seeds 1-2 (5.5 min) and a long one (10 min, 4 min of motorway)::

    .venv/bin/python benchmarks/bench_open_loop.py
    .venv/bin/python benchmarks/bench_open_loop.py --drives real,urban3 \
        --config '{"reference": {"dose_bands": false}}'
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import time

import numpy as np

REAL = (Path(__file__).resolve().parents[1] / 'test' / 'data' / 'real_drives'
        / 'corolla_auckland_trip1_20hz.csv')


def _real_cut(fs: float, start_s: float, end_s: float):
    from mpc_planner_node.reference import Reference, read_reference

    r = read_reference(REAL)
    t = np.arange(start_s, min(end_s, r.t_s[-1]), 1.0 / fs)
    return Reference(t - t[0], *(np.interp(t, r.t_s, a) for a in (r.ax_mps2, r.ay_mps2,
                                                                   r.v_mps)),
                     sources=(f'real drive at {fs:g} Hz, {start_s:g}-{end_s:g} s',))


def _synthetic(d, name: str):
    from mpc_planner_node.reference import Reference

    return Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps, sources=(name,))


def drives() -> dict:
    """Return ``{name: () -> raw Reference}`` of the benchmark's drives."""
    from mpc_planner_node.reference import read_reference
    from mpc_planner_node.urban import motorway_start_drive, urban_drive

    out = {'real': lambda: read_reference(REAL),
           'real_16.7Hz_200s': lambda: _real_cut(16.7, 0.0, 200.0),
           'real_60-291s': lambda: _real_cut(20.0, 60.0, 291.0)}
    for s in (1, 2, 3, 4, 5):
        out[f'urban_seed{s}'] = lambda s=s: _synthetic(urban_drive(300.0, seed=s), f'urban {s}')
    for s in (1, 2):
        out[f'motorway_seed{s}'] = lambda s=s: _synthetic(motorway_start_drive(seed=s),
                                                          f'motorway start {s}')
    out['motorway_long_seed3'] = lambda: _synthetic(
        motorway_start_drive(600.0, seed=3, motorway_s=240.0), 'motorway start 3, 10 min')
    return out


def line(name: str, seconds: float, report: dict) -> tuple[str, bool]:
    """Return the table row of one plan's report, and whether every target is met."""
    fid = report['fidelity']
    ax = fid['axes']

    def bands(a: str) -> str:
        return ' '.join(f'{b["centre_hz"]:g}:{100 * b["ratio"] - 100:+.0f}'
                        f'{"*" if b["road_share"] >= 0.1 else ""}' for b in ax[a]['bands'][:5])

    miss = [t['name'] for t in fid['targets'] if not t['met']]
    return (f'{name:20s} {seconds:5.1f} s  x {ax["x"]["difference_pct"]:+5.1f} y '
            f'{ax["y"]["difference_pct"]:+5.1f}  corr x {ax["x"]["correlation"]:.2f} y '
            f'{ax["y"]["correlation"]:.2f}  running x {ax["x"]["running_worst_pct"]:+3.0f} y '
            f'{ax["y"]["running_worst_pct"]:+3.0f} | bands x {bands("x")} | y {bands("y")} | '
            f'missed: {", ".join(miss) or "none"}'), not miss


def main() -> int:
    """Run the benchmark (see the module docstring)."""
    from mpc_planner_node.config import PlannerConfig
    from mpc_planner_node.ocp import make_solver
    from mpc_planner_node.pipeline import plan_references

    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--drives', help='comma-separated names (default: all)')
    p.add_argument('--config', help='planner settings as JSON, over the defaults')
    a = p.parse_args()
    table = drives()
    names = a.drives.split(',') if a.drives else list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        p.error(f'unknown drive(s) {", ".join(unknown)}; known: {", ".join(table)}')
    cfg = PlannerConfig.from_dict(json.loads(a.config)) if a.config else PlannerConfig()
    print(f'load {os.getloadavg()[0]:.1f} at start; plan time per drive, then plan vs road')
    solver = make_solver(cfg)
    met = 0
    for name in names:
        ref = table[name]()
        t0 = time.perf_counter()
        out = plan_references([ref], cfg, solver=solver, plan_id=name)
        text, ok = line(name, time.perf_counter() - t0, out.report)
        met += ok
        print(text, flush=True)
    print(f'every open-loop target met on {met} of {len(names)} drives; load '
          f'{os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
