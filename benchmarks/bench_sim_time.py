"""Simulated-time benchmark: the speed factor a closed-loop demo achieves on this machine.

Runs ``road2track demo`` end to end with every node (bus, simulated vehicle, bridge, planner,
MSDV monitor, MISC logger with the scripted participant, recorder) in simulated time, at
``--speed`` (default 0: as fast as the lock-step allows), and prints the drive's simulated
length, its wall time and the factor achieved. Target (issue 18): a 25-min demo (1500 s) in
<= 5 min of wall time on the 2-core machine, i.e. a factor >= 5.

    .venv/bin/python benchmarks/bench_sim_time.py [--duration 1500] [--speed 0]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import tempfile
import time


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
    t0 = time.monotonic()
    res = run_demo(DemoSettings(out_dir=out, duration_s=args.duration, seed=args.seed,
                                speed=args.speed, extra_time_s=args.duration),
                   progress=lambda s: None)
    total = time.monotonic() - t0
    drive = res.drive
    wall = float(drive['driven_s'])
    factor = args.duration / wall if wall > 0 else float('nan')
    print(f'simulated drive: {args.duration:.0f} s (plan), finished: {drive.get("finished")}')
    print(f'wall time of the drive: {wall:.1f} s; factor achieved: {factor:.2f}x real time '
          f'(target >= 5x for a 1500 s demo)')
    print(f'whole demo incl. planning and analysis: {total:.0f} s; output {out}')
    print(json.dumps({'duration_s': args.duration, 'speed': args.speed, 'drive_wall_s': wall,
                      'factor': factor, 'demo_wall_s': total,
                      'finished': bool(drive.get('finished'))}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
