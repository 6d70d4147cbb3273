"""Benchmark of the pilot correction (issue 25): its time on a 25-min drive, and what it does.

For a drive (the seeded synthetic urban drive of ``--minutes``, or ``--drive FILE``), with the
simulated vehicle in closed loop (every node, ``--speed 0``):

1. plan it (the demo's planning, timed: the baseline) and drive the plan: the pilot run;
2. correct the plan from the pilot (``mpc_planner_node.pilot.plan_with_pilots``: reading the
   run, the analysis, the re-plan; timed, target at most 60 s for 25 min, and as a ratio to
   the plain planning of step 1);
3. drive the corrected plan.

It prints the open-loop table (each plan's MSDV against the road: the plan report) and the
closed-loop table (each ride's MSDV: the demo's table, ``road2track report``'s analysis),
before and after the correction, for the default follower and, with ``--sloppy``, the sloppier
one (look-ahead 3 m + 0.6 s v, speed gain 1.0 1/s)::

    .venv/bin/python benchmarks/bench_pilot.py --minutes 25
    .venv/bin/python benchmarks/bench_pilot.py --sloppy \
        --drive test/data/real_drives/corolla_auckland_trip1_20hz.csv
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

SLOPPY = ('vehicle_sim_node:\n  ros__parameters:\n    follower.lookahead_min_m: 3.0\n'
          '    follower.lookahead_time_s: 0.6\n    follower.speed_gain_1ps: 1.0\n')
AXES = ('x', 'y', 'total')


def cpu_model() -> str:
    """Return the CPU's model name (hosts of one machine kind differ)."""
    try:
        with open('/proc/cpuinfo', encoding='ascii', errors='replace') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return 'CPU model unknown'


def drive(out: Path, plan: Path | None, csv: Path, sim_params: Path | None):
    """Drive ``plan`` (None: plan ``csv`` first) in closed loop; return the demo's result."""
    from road2track.demo import DemoSettings, run_demo

    return run_demo(DemoSettings(out_dir=out, drive=csv, speed=0.0, plan=plan,
                                 sim_params=sim_params, extra_time_s=180.0),
                    progress=lambda s: None)


def correct(csv: Path, run: Path, out: Path) -> tuple[Path, dict, dict]:
    """Correct the plan of ``csv`` from ``run``; return the plan, its report and the times."""
    from mpc_planner_node import pilot
    from mpc_planner_node.pipeline import write_outputs
    from mpc_planner_node.reference import average, preprocess, read_reference

    t0 = time.perf_counter()
    ref, _ = average([preprocess(read_reference(csv))])
    rec = pilot.read_pilot_run(run)
    t1 = time.perf_counter()
    pilot.correction_from_pilots(ref, [rec])
    t2 = time.perf_counter()
    res = pilot.plan_with_pilots([csv], [run], plan_id=f'{csv.stem}-corrected')
    t3 = time.perf_counter()
    plan = out / 'corrected.mcap'
    write_outputs(res, plan)
    return plan, res.report, {'read_s': t1 - t0, 'analysis_s': t2 - t1, 'total_s': t3 - t2,
                              'plans': res.report['pilot']['replans']['plans']}


def open_loop(report: dict) -> dict[str, float]:
    """Plan vs road [%] per axis, from a plan report."""
    return {a: report['msdv_mps1_5'][a]['difference_pct'] for a in AXES}


def closed_loop(result) -> dict[str, float]:
    """Ride vs road [%] per axis, from the demo's table."""
    t = result.table.set_index('axis')['test-track_pct']
    return {a: float(t[a]) for a in AXES}


def row(label: str, pct: dict[str, float]) -> str:
    """Return one table row: MSDV_x, MSDV_y, MSDV_total against the road [%]."""
    return f'  {label:34s}' + ''.join(f'{pct[a]:+9.1f} %' for a in AXES)


def follower_case(name: str, csv: Path, root: Path, sim_params: Path | None,
                  plan0: Path | None) -> dict:
    """Pilot (of ``plan0``, or of a plan made here), correction and corrected ride."""
    import json

    pilot_res = drive(root / f'{name}_pilot', plan0, csv, sim_params)
    if not pilot_res.drive['finished']:
        raise SystemExit(f'{name} follower: the pilot did not drive the plan to its end: '
                         f'{pilot_res.drive.get("note")}')
    before_plan = json.loads((pilot_res.out_dir / 'plan_report.json').read_text())
    plan1, report, times = correct(csv, pilot_res.run, pilot_res.out_dir)
    after = drive(root / f'{name}_corrected', plan1, csv, sim_params)
    return {'open_before': open_loop(before_plan), 'open_after': open_loop(report),
            'closed_before': closed_loop(pilot_res), 'closed_after': closed_loop(after),
            'expected': report['pilot']['expected_ride_difference_pct'], 'times': times,
            'drive_wall_s': pilot_res.drive['driven_wall_s'], 'plan0': pilot_res.plan,
            'planning_s': pilot_res.drive['planning_s'],
            'finished': pilot_res.drive['finished'] and after.drive['finished']}


def show(name: str, minutes: float, c: dict, baseline_s: float) -> None:
    """Print one follower's tables and the correction's time."""
    t = c['times']
    print(f'\n{name} follower ({minutes:.1f} min drive)      ' +
          ''.join(f'{"MSDV_" + a:>11s}' for a in AXES))
    print(row('open loop, plan before', c['open_before']))
    print(row('open loop, plan after', c['open_after']))
    print(row('closed loop, ride before (pilot)', c['closed_before']))
    print(row('closed loop, ride expected', c['expected']))
    print(row('closed loop, ride after', c['closed_after']))
    ok = all(abs(c['closed_after'][a]) <= 10.0 for a in AXES)
    print(f'  ride after within +-10 % of the road: {"MET" if ok else "NOT MET"}'
          + ('' if c['finished'] else ' (a drive did not reach the end of its plan)'))
    per25 = t['total_s'] / minutes * 25.0
    print(f'  correction: reading the run {t["read_s"]:.1f} s, analysis {t["analysis_s"]:.2f} s, '
          f'analysis + re-plan {t["total_s"]:.1f} s ({t["plans"]} plan(s); '
          f'{per25:.0f} s per 25 min: '
          f'{"MET" if per25 <= 60 else "NOT MET"}, target 60 s); '
          f'{t["total_s"] / baseline_s:.2f}x the plain planning of the drive '
          f'({baseline_s:.1f} s, same run)')


def main() -> int:
    """Run the benchmark (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--minutes', type=float, default=25.0, help='synthetic drive length')
    p.add_argument('--seed', type=int, default=1, help='synthetic drive seed')
    p.add_argument('--drive', type=Path, help='use this reference CSV instead')
    p.add_argument('--sloppy', action='store_true', help='also the sloppier follower')
    p.add_argument('-o', '--output', type=Path, help='folder (default: a temporary one)')
    a = p.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', '32')
    root = a.output or Path(tempfile.mkdtemp(prefix='bench_pilot_'))
    root.mkdir(parents=True, exist_ok=True)
    csv = a.drive
    if csv is None:
        from mpc_planner_node.urban import urban_drive, write_csv

        csv = root / f'urban_seed{a.seed}_{a.minutes:g}min.csv'
        write_csv(urban_drive(a.minutes * 60.0, seed=a.seed), csv)
    from mpc_planner_node.reference import read_reference

    minutes = read_reference(csv).duration_s / 60.0
    print(f'{cpu_model()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at start; '
          f'drive {csv} ({minutes:.1f} min); output {root}')
    cases = [('default', None)]
    if a.sloppy:
        (root / 'sloppy.yaml').write_text(SLOPPY)
        cases.append(('sloppy', root / 'sloppy.yaml'))
    plan0, baseline = None, None
    for name, params in cases:
        c = follower_case(name, csv, root, params, plan0)
        plan0, baseline = plan0 or c['plan0'], baseline or c['planning_s']  # the same run's
        show(name, minutes, c, baseline)
    print(f'\nload {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
