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


def correct(csv: Path, runs: list[Path], out: Path) -> tuple[Path, dict, dict]:
    """Correct the plan of ``csv`` from ``runs``; return the plan, its report and the times."""
    from mpc_planner_node import pilot
    from mpc_planner_node.pipeline import write_outputs
    from mpc_planner_node.reference import average, preprocess, read_reference

    t0 = time.perf_counter()
    ref, _ = average([preprocess(read_reference(csv))])
    recs = [pilot.read_pilot_run(r) for r in runs]
    t1 = time.perf_counter()
    pilot.correction_from_pilots(ref, recs)
    t2 = time.perf_counter()
    res = pilot.plan_with_pilots([csv], runs, plan_id=f'{csv.stem}-corrected{len(runs)}')
    t3 = time.perf_counter()
    plan = out / f'corrected{len(runs)}.mcap'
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


def during_plan(result, csv: Path) -> dict[str, float]:
    """Ride during its plan vs the road ``csv`` [%] (``mpc_planner_node.pilot``)."""
    from motion_sickness.msdv import compute_msdv
    from mpc_planner_node.pilot import read_pilot_run, ride_during_plan
    from mpc_planner_node.reference import read_reference

    ride = ride_during_plan(read_pilot_run(result.run))
    r = read_reference(csv)
    road = compute_msdv(r.t_s, {'x': r.ax_mps2, 'y': r.ay_mps2})
    ref = {'x': road.axes['x'].msdv, 'y': road.axes['y'].msdv, 'total': road.msdv_total}
    return {a: 100.0 * (ride[a] / ref[a] - 1.0) for a in AXES}


def follower_case(name: str, csv: Path, root: Path, sim_params: Path | None,
                  plan0: Path | None, second: bool) -> dict:
    """Pilot (of ``plan0``, or of a plan made here), correction and corrected ride.

    With ``second``: a second pilot (the corrected ride), the correction from both, and the
    ride of that plan.
    """
    import json

    pilot_res = drive(root / f'{name}_pilot', plan0, csv, sim_params)
    if not pilot_res.drive['finished']:
        raise SystemExit(f'{name} follower: the pilot did not drive the plan to its end: '
                         f'{pilot_res.drive.get("note")}')
    before_plan = json.loads((pilot_res.out_dir / 'plan_report.json').read_text())
    plan1, report, times = correct(csv, [pilot_res.run], pilot_res.out_dir)
    after = drive(root / f'{name}_corrected', plan1, csv, sim_params)
    c = {'open_before': open_loop(before_plan), 'open_after': open_loop(report),
         'closed_before': closed_loop(pilot_res), 'closed_after': closed_loop(after),
         'during_before': during_plan(pilot_res, csv), 'during_after': during_plan(after, csv),
         'expected': report['pilot']['expected_ride_difference_pct'], 'times': times,
         'drive_wall_s': pilot_res.drive['driven_wall_s'], 'plan0': pilot_res.plan,
         'planning_s': pilot_res.drive['planning_s'],
         'finished': pilot_res.drive['finished'] and after.drive['finished']}
    if second:
        plan2, report2, c['times2'] = correct(csv, [pilot_res.run, after.run], after.out_dir)
        after2 = drive(root / f'{name}_corrected2', plan2, csv, sim_params)
        c.update({'open_after2': open_loop(report2), 'closed_after2': closed_loop(after2),
                  'during_after2': during_plan(after2, csv),
                  'expected2': report2['pilot']['expected_ride_difference_pct']})
        c['finished'] = c['finished'] and after2.drive['finished']
    return c


def show(name: str, minutes: float, c: dict, baseline_s: float) -> None:
    """Print one follower's tables and the correction's time."""
    t = c['times']
    print(f'\n{name} follower ({minutes:.1f} min drive)      ' +
          ''.join(f'{"MSDV_" + a:>11s}' for a in AXES))
    print(row('open loop, plan before', c['open_before']))
    print(row('open loop, plan after 1 pilot', c['open_after']))
    print(row('ride during plan, before (pilot)', c['during_before']))
    print(row('ride during plan, expected', c['expected']))
    print(row('ride during plan, after 1 pilot', c['during_after']))
    print(row('whole recording, before (pilot)', c['closed_before']))
    print(row('whole recording, after 1 pilot', c['closed_after']))
    if 'closed_after2' in c:
        print(row('open loop, plan after 2 pilots', c['open_after2']))
        print(row('ride during plan, expected (2)', c['expected2']))
        print(row('ride during plan, after 2 pilots', c['during_after2']))
        print(row('whole recording, after 2 pilots', c['closed_after2']))
        worst = {k: max(abs(c[k][a]) for a in AXES)
                 for k in ('during_after', 'during_after2', 'closed_after', 'closed_after2')}
        print(f'  worst axis error, 1 -> 2 pilots: during the plan {worst["during_after"]:.1f}'
              f' -> {worst["during_after2"]:.1f} %, whole recording '
              f'{worst["closed_after"]:.1f} -> {worst["closed_after2"]:.1f} %')
    ok = all(abs(c['closed_after'][a]) <= 10.0 and abs(c['during_after'][a]) <= 10.0
             for a in AXES)
    print(f'  ride after 1 pilot within +-10 % of the road (during the plan and the whole '
          f'recording): {"MET" if ok else "NOT MET"}'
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
    p.add_argument('--second', action='store_true',
                   help='also a second pilot (the corrected ride) and its correction')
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
        c = follower_case(name, csv, root, params, plan0, a.second)
        plan0, baseline = plan0 or c['plan0'], baseline or c['planning_s']  # the same run's
        show(name, minutes, c, baseline)
    print(f'\nload {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
