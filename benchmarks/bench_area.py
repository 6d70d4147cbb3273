#!/usr/bin/env python3
"""Benchmark planning on test areas other than the paper's: fidelity and speed per area.

Plans the same drives on the paper's 175 m x 70 m rectangle (the baseline, measured in the
same run) and on other areas, and prints per area and drive the MSDV differences from the raw
road (ISO 2631-1 Wf, no low-pass), the closest approach to an edge (no-go zones included),
failed steps, and the planning time per simulated minute with its ratio to the rectangle's.
The targets of issue 27, printed as MET / NOT MET:

* every point inside the area, outside every no-go zone, at least the margin (1 m) from every
  edge, no failed step;
* MSDV_y and MSDV_total within +-10 % of the road, MSDV_x within +-15 %;
* at most 2.4 s of planning per simulated minute, judged on the process's CPU time (``cpu``),
  which other jobs on a shared machine inflate far less than the wall time (``s/min``, also
  printed).

Areas: an L of 9,800 m^2 (50 m wide arms), 150 m x 90 m with a 50 m x 20 m no-go island, a skid
pad of 120 m diameter (a 64-gon), the paper's track rotated by 37 deg and surveyed in WGS84
(GeoJSON, ENU tangent plane), a trapezoid, a U of 13,250 m^2 with 50 m arms (added after the
corridor was tuned: a shape the planner had not seen) and a hexagon with a light-mast no-go
zone.  Drives:
the seeded synthetic urban drive with many stops (``--minutes``, ``--seed``) and the bundled
real drive (291 s, Toyota Corolla).

    .venv/bin/python benchmarks/bench_area.py                     # urban 5 min + the real drive
    .venv/bin/python benchmarks/bench_area.py --areas L island --minutes 2 --no-real
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import time

import numpy as np

REAL = Path(__file__).resolve().parents[1] / 'test' / 'data' / 'real_drives' / \
    'corolla_auckland_trip1_20hz.csv'


def _circle(radius: float, n: int = 64, cx: float = 0.0, cy: float = 0.0) -> list:
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return [[cx + radius * math.cos(t), cy + radius * math.sin(t)] for t in a]


def _rotated_geojson(theta_deg: float) -> dict:
    from road2track_core.area import lonlat_of

    th = math.radians(theta_deg)
    ring = np.array([[0, 0], [175, 0], [175, 70], [0, 70]], dtype=float)
    e = ring[:, 0] * math.cos(th) - ring[:, 1] * math.sin(th)
    n = ring[:, 0] * math.sin(th) + ring[:, 1] * math.cos(th)
    lon, lat = lonlat_of('enu', (4.37, 52.0), e, n)
    pts = [[float(x), float(y)] for x, y in zip(lon, lat, strict=True)]
    return {'type': 'Polygon', 'coordinates': [pts + [pts[0]]]}


def areas() -> dict:
    """Return ``name -> Area`` of the benchmark's areas (the paper's first)."""
    from road2track_core.area import Area, area_from_geojson, paper_rectangle

    return {
        'paper': paper_rectangle(),
        'L': Area([(0, 0), (126, 0), (126, 50), (50, 50), (50, 120), (0, 120)], name='L'),
        'island': Area([(0, 0), (150, 0), (150, 90), (0, 90)],
                       [[(50, 35), (100, 35), (100, 55), (50, 55)]], name='island'),
        'skidpad': Area(_circle(60.0, cx=60.0, cy=60.0), name='skid pad'),
        'rotated': area_from_geojson(_rotated_geojson(37.0), name='paper rotated 37 deg'),
        'trapezoid': Area([(0, 0), (170, 0), (140, 75), (25, 75)], name='trapezoid'),
        'U': Area([(0, 0), (150, 0), (150, 110), (100, 110), (100, 45), (50, 45), (50, 110),
                   (0, 110)], name='U, 50 m arms'),
        'hexagon': Area([(p[0] + 65, p[1] + 60) for p in _circle(65.0, n=6)],
                        [_circle(3.0, n=12, cx=80.0, cy=70.0)], name='hexagon + mast'),
    }


def run(area, ref) -> dict:
    """Plan ``ref`` on ``area`` and return the measurements."""
    from mpc_planner_node.config import PlannerConfig
    from mpc_planner_node.pipeline import plan_references

    cfg = PlannerConfig.from_dict({'track': {'polygon': area.to_dict()}}
                                  if not area.is_paper_rectangle() else {})
    cpu0 = time.process_time()
    out = plan_references([ref], cfg, plan_id='bench')
    cpu = time.process_time() - cpu0
    rep, plan = out.report, out.result.plan
    m = rep['msdv_mps1_5']
    wall = out.result.stats.wall_time_s - out.result.stats.build_time_s
    return {'dx': m['x']['difference_pct'], 'dy': m['y']['difference_pct'],
            'dt': m['total']['difference_pct'],
            'edge': float(area.edge_distance(plan.x_m, plan.y_m).min()),
            'failed': rep['solver']['failed_steps'], 'viol': len(rep['violations']),
            's_per_min': wall / (plan.duration_s / 60.0),
            'cpu_per_min': (cpu - out.result.stats.build_time_s) / (plan.duration_s / 60.0)}


def main() -> None:
    """Run the benchmark and print its table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--areas', nargs='*', help='subset of the areas (default: all)')
    p.add_argument('--minutes', type=float, default=5.0, help='synthetic urban drive [min]')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--no-real', action='store_true', help='skip the real drive')
    args = p.parse_args()
    from mpc_planner_node.reference import Reference, read_reference
    from mpc_planner_node.urban import urban_drive

    d = urban_drive(args.minutes * 60, seed=args.seed)
    drives = {f'urban {args.minutes:g} min': Reference(
        d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps, sources=('urban',))}
    if not args.no_real:
        drives['real 291 s'] = read_reference(REAL)
    all_areas = areas()
    names = ['paper'] + [n for n in (args.areas or all_areas) if n != 'paper']
    print(f'load average {os.getloadavg()[0]:.1f}; planning time excludes the one-off build; '
          'x rect: CPU time against the paper rectangle\'s on the same drive')
    print(f'{"area":<22} {"drive":<14} {"x %":>6} {"y %":>6} {"tot %":>6} {"edge m":>7} '
          f'{"fail":>4} {"s/min":>6} {"cpu":>5} {"x rect":>6}  targets')
    base: dict[str, float] = {}
    for name in names:
        area = all_areas[name]
        for dname, ref in drives.items():
            t0 = time.perf_counter()
            r = run(area, ref)
            base.setdefault(dname, r['cpu_per_min'])
            ok = (r['edge'] >= 1.0 - 1e-6 and r['failed'] == 0 and r['viol'] == 0
                  and abs(r['dy']) <= 10 and abs(r['dt']) <= 10 and abs(r['dx']) <= 15
                  and r['cpu_per_min'] <= 2.4)
            print(f'{area.name or name:<22} {dname:<14} {r["dx"]:6.1f} {r["dy"]:6.1f} '
                  f'{r["dt"]:6.1f} {r["edge"]:7.2f} {r["failed"]:4d} {r["s_per_min"]:6.2f} '
                  f'{r["cpu_per_min"]:5.2f} {r["cpu_per_min"] / base[dname]:6.2f}  '
                  f'{"MET" if ok else "NOT MET"} '
                  f'({time.perf_counter() - t0:.0f} s)', flush=True)
    print(f'load average at the end {os.getloadavg()[0]:.1f}')


if __name__ == '__main__':
    main()
