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

The plan of the drive is kept in ``--plan-cache`` (planning is not part of the closed loop's
factor); the benchmark prints how long planning took, or that the plan came from the cache.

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


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=1500.0, help='drive length [s]')
    ap.add_argument('--speed', type=float, default=0.0, help='rate factor (0: unlimited)')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--plan-cache', type=Path, default=None,
                    help='folder of plans made before (planning is not part of the factor; '
                         'default road2track.demo.default_plan_cache()); "none": always plan')
    ap.add_argument('-o', '--output', type=Path, default=None)
    return ap.parse_args()


class _Marks:
    """The CPU of the demo's process tree at the drive's start and at its last progress line."""

    def __init__(self) -> None:
        self.start: dict[int, tuple[str, float]] = {}
        self.last: dict[int, tuple[str, float]] = {}
        self.span = float('nan')  # drive time [s] of the last progress line
        self.lines: list[str] = []

    def __call__(self, text: str) -> None:
        # the demo prints "planner/start" when the drive begins and "drive:" when it ended
        if text.startswith('  planner/start'):
            self.start = _cpu_of_tree(os.getpid())
        elif text.startswith('  t = '):  # "  t =   130 s / 1500 s ...", drive time
            self.last = _cpu_of_tree(os.getpid())  # the nodes are gone at the end
            self.span = float(text.split()[2])
        elif text.startswith('  plan'):
            self.lines.append(text)

    def per_process(self) -> dict[str, float]:
        """Return {process name: CPU seconds between the marks}."""
        per: dict[str, float] = {}
        for pid, (name, cpu) in self.last.items():
            per[name] = per.get(name, 0.0) + cpu - self.start.get(pid, (name, 0.0))[1]
        return per


def _print_cpu(per: dict[str, float], span: float) -> float | None:
    """Print the CPU per simulated second of each process; return that of all of them."""
    cpu_total = sum(per.values())
    if not per:
        return None
    print(f'CPU time per simulated second (first {span:.0f} s of the drive):')
    for name, cpu in sorted(per.items(), key=lambda kv: -kv[1]):
        print(f'  {name:40s} {cpu / span:6.3f} s/s')
    bound = (os.cpu_count() or 1) * span / cpu_total if cpu_total > 0 else float('nan')
    print(f'  {"all":40s} {cpu_total / span:6.3f} s/s -> at most {bound:.1f}x real time '
          f'on {os.cpu_count()} idle cores')
    return cpu_total / span


def main() -> int:
    """Run the benchmark; print the numbers (and a JSON line)."""
    args = _args()
    from road2track.demo import DemoSettings, default_plan_cache, run_demo

    out = args.output or Path(tempfile.mkdtemp(prefix='bench_sim_time_'))
    cache = (default_plan_cache() if args.plan_cache is None else
             None if str(args.plan_cache).lower() == 'none' else args.plan_cache)
    marks = _Marks()
    load0 = os.getloadavg()[0]
    t0 = time.monotonic()
    res = run_demo(DemoSettings(out_dir=out, duration_s=args.duration, seed=args.seed,
                                speed=args.speed, extra_time_s=args.duration,
                                plan_cache=cache), progress=marks)
    total = time.monotonic() - t0
    drive = res.drive
    sim, wall = float(drive['driven_s']), float(drive['driven_wall_s'])
    factor = sim / wall if wall > 0 else float('nan')
    print(f'planning: {drive["planning_s"]:.0f} s '
          f'({"from the plan cache" if drive["plan_cached"] else "planned now"}; not part of '
          f'the factor)')
    print(f'simulated drive: {sim:.0f} s of a {args.duration:.0f} s plan, finished: '
          f'{drive.get("finished")}')
    print(f'wall time of the drive: {wall:.1f} s; factor achieved: {factor:.2f}x real time '
          f'(target >= 5x for a 1500 s demo); load average {load0:.1f} at the start, '
          f'{os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} cores')
    per = marks.per_process()
    cpu = _print_cpu(per, marks.span)
    print(f'whole demo incl. planning and analysis: {total:.0f} s; output {out}')
    print(json.dumps({'duration_s': args.duration, 'speed': args.speed, 'drive_sim_s': sim,
                      'drive_wall_s': wall, 'factor': factor, 'demo_wall_s': total,
                      'planning_s': drive['planning_s'], 'plan_cached': drive['plan_cached'],
                      'cpu_s_per_sim_s': cpu,
                      'cpu_s_per_sim_s_by_process': {k: v / marks.span for k, v in per.items()},
                      'load_average': os.getloadavg()[0],
                      'finished': bool(drive.get('finished'))}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
