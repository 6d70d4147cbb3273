"""Simulated-time benchmark: the speed factor a closed-loop demo achieves on this machine.

Runs ``road2track demo`` end to end with every node (bus, simulated vehicle, bridge, planner,
MSDV monitor, MISC logger with the scripted participant, recorder) in simulated time, at
``--speed`` (default 0: as fast as the lock-step allows), and prints the drive's simulated
length, its wall time and the factor achieved. Target (issue 18): a 25-min demo (1500 s) in
<= 5 min of wall time on the 2-core machine, i.e. a factor >= 5.

The factor depends on how much of the machine the graph gets. So the benchmark also prints
what does not: the CPU time every process of the graph (the nodes and the demo's own process,
which serves the CAN bus) spent per simulated second of the drive, per process, and the
factor that CPU time allows on ``os.cpu_count()`` idle cores (an upper bound: the lock-step
also waits for messages in flight).

    .venv/bin/python benchmarks/bench_sim_time.py [--duration 1500] [--speed 0]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import tempfile
import time

HZ = os.sysconf('SC_CLK_TCK')


def _cpu_of_tree(root: int) -> dict[int, tuple[str, float]]:
    """Return {pid: (name, CPU seconds)} of ``root`` and its descendants (from /proc)."""
    parent: dict[int, int] = {}
    for p in os.listdir('/proc'):
        if p.isdigit():
            try:
                with open(f'/proc/{p}/stat') as f:
                    parent[int(p)] = int(f.read().rsplit(')', 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    tree, todo = [], [root]
    while todo:
        pid = todo.pop()
        tree.append(pid)
        todo += [c for c, pp in parent.items() if pp == pid]
    out = {}
    for pid in tree:
        try:
            with open(f'/proc/{pid}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
            with open(f'/proc/{pid}/cmdline') as f:
                cmd = [c for c in f.read().split('\0') if c]
        except OSError:
            continue
        name = 'demo process (CAN bus server, monitor)' if pid == root else next(
            (os.path.basename(c) for c in cmd[1:3] if not c.startswith('-')),
            os.path.basename(cmd[0]) if cmd else str(pid))
        out[pid] = (name, (int(fields[11]) + int(fields[12])) / HZ)
    return out


def main() -> int:
    """Run the benchmark; print the numbers (and a JSON line)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=1500.0, help='drive length [s]')
    ap.add_argument('--speed', type=float, default=0.0, help='rate factor (0: unlimited)')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('-o', '--output', type=Path, default=None)
    args = ap.parse_args()

    from road2track.demo import DemoSettings, run_demo

    out = args.output or Path(tempfile.mkdtemp(prefix='bench_sim_time_'))
    marks: dict[str, dict[int, tuple[str, float]]] = {}
    span = [float('nan')]  # drive time [s] of the last progress line

    def progress(text: str) -> None:
        # the demo prints "planner/start" when the drive begins and "drive:" when it ended
        if text.startswith('  planner/start'):
            marks['start'] = _cpu_of_tree(os.getpid())
        elif text.startswith('  t = '):  # "  t =   130 s / 1500 s ...", drive time
            marks['last'] = _cpu_of_tree(os.getpid())  # the nodes are gone at the end
            span[0] = float(text.split()[2])

    t0 = time.monotonic()
    res = run_demo(DemoSettings(out_dir=out, duration_s=args.duration, seed=args.seed,
                                speed=args.speed, extra_time_s=args.duration),
                   progress=progress)
    total = time.monotonic() - t0
    drive = res.drive
    sim, wall = float(drive['driven_s']), float(drive['driven_wall_s'])
    factor = sim / wall if wall > 0 else float('nan')
    print(f'simulated drive: {sim:.0f} s of a {args.duration:.0f} s plan, finished: '
          f'{drive.get("finished")}')
    print(f'wall time of the drive: {wall:.1f} s; factor achieved: {factor:.2f}x real time '
          f'(target >= 5x for a 1500 s demo); load average {os.getloadavg()[0]:.1f} on '
          f'{os.cpu_count()} cores')
    per: dict[str, float] = {}
    a, b = marks.get('start', {}), marks.get('last', {})
    for pid, (name, cpu) in b.items():
        per[name] = per.get(name, 0.0) + cpu - a.get(pid, (name, 0.0))[1]
    span = span[0]  # the CPU between the drive's start and its last progress line
    cpu_total = sum(per.values())
    if per:
        print(f'CPU time per simulated second (first {span:.0f} s of the drive):')
        for name, cpu in sorted(per.items(), key=lambda kv: -kv[1]):
            print(f'  {name:40s} {cpu / span:6.3f} s/s')
        bound = (os.cpu_count() or 1) * span / cpu_total if cpu_total > 0 else float('nan')
        print(f'  {"all":40s} {cpu_total / span:6.3f} s/s -> at most {bound:.1f}x real time '
              f'on {os.cpu_count()} idle cores')
    print(f'whole demo incl. planning and analysis: {total:.0f} s; output {out}')
    print(json.dumps({'duration_s': args.duration, 'speed': args.speed, 'drive_sim_s': sim,
                      'drive_wall_s': wall, 'factor': factor, 'demo_wall_s': total,
                      'cpu_s_per_sim_s': cpu_total / span if per else None,
                      'cpu_s_per_sim_s_by_process': {k: v / span for k, v in per.items()},
                      'load_average': os.getloadavg()[0],
                      'finished': bool(drive.get('finished'))}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
