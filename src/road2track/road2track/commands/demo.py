"""``road2track demo``: watch the whole method work, from an on-road drive to the MSDV table."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from road2track import demo
from road2track_core import ConfigError

NAME = 'demo'
HELP = ('Recreate a bundled on-road drive on the 175 m x 70 m track (or the test area of '
        '--area) in closed loop (planner, CAN bridge, simulated vehicle, MSDV monitor, '
        'scripted MISC participant, recorder) and print the paper-style MSDV table')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='length of the on-road drive to recreate [s] (20-1800; default: '
                             'the whole --drive or --plan, else 180 s of the synthetic drive)')
    parser.add_argument('--seed', type=int, default=1,
                        help='seed of the synthetic urban on-road drive (default 1)')
    parser.add_argument('--drive', type=Path, metavar='FILE',
                        help='use this on-road drive instead of the synthetic one: a recording '
                             '(MCAP or bag folder with vehicle/state) or a CSV (t, ax, ay[, v, '
                             'yaw_rate]; SI units); its first --duration seconds (default: '
                             'all of it); with --plan, the on-road drive of the MSDV table')
    parser.add_argument('--plan', type=Path, metavar='PLAN.mcap',
                        help='drive this plan (from road2track plan) instead of planning; the '
                             'MSDV table compares it with --drive, else with the plan\'s own '
                             'reference (found beside the plan file)')
    parser.add_argument('--area', type=Path, metavar='FILE',
                        help='the test area: GeoJSON (a WGS84 Polygon; holes are no-go zones) '
                             'or a local metric polygon in YAML (outer, holes), as road2track '
                             'plan --area: the drive is planned on it, the simulated vehicle '
                             'drives on it and the bridge guards it; default: the paper\'s '
                             '175 m x 70 m, with --plan the plan\'s own area (a --plan made '
                             'for another area is refused)')
    parser.add_argument('--area-frame', choices=('enu', 'utm'), default=None,
                        help='metric frame of a GeoJSON area (default enu: the tangent plane '
                             'at its south-west corner)')
    parser.add_argument('--sim-params', type=Path, metavar='FILE',
                        help='ROS parameter file for the simulated vehicle: its follower.* and '
                             'vehicle.* parameters (e.g. follower.lookahead_min_m: 3.0), to try '
                             'a follower like your car\'s')
    parser.add_argument('-o', '--output', type=Path, metavar='DIR',
                        help='folder for the run (default road2track_demo/<UTC time>): a new '
                             'or empty folder, or one an earlier demo wrote (replaced as a whole '
                             'when the new run is complete); a folder holding any other file is '
                             'refused (exit 2)')
    parser.add_argument('--speed', type=float, default=None, metavar='N',
                        help='drive in simulated time at N times real time (also N < 1; 0: as '
                             'fast as the nodes allow); default: real time on the wall clock, '
                             'as on the car')
    parser.add_argument('--profile', default='medium',
                        help='susceptibility profile of the scripted participant')


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the table, the figure and the MCAP path."""
    why = demo.env_ok()
    if why:
        print(f'road2track demo: {why}', file=sys.stderr)
        return 2
    try:
        settings = demo.DemoSettings(out_dir=args.output or demo.default_out_dir(),
                                     duration_s=args.duration, seed=args.seed, drive=args.drive,
                                     profile=args.profile, speed=args.speed,
                                     plan=args.plan, sim_params=args.sim_params,
                                     area=args.area, area_frame=args.area_frame)
    except (ValueError, OSError) as e:
        print(f'road2track demo: {e}', file=sys.stderr)
        return 2

    def progress(text: str) -> None:
        print(text, flush=True)

    try:
        result = demo.run_demo(settings, progress)
    except demo.InputError as e:
        print(f'road2track demo: {e}', file=sys.stderr)
        return 2
    except demo.DemoError as e:
        print(f'road2track demo: {e}', file=sys.stderr)
        return 1
    except (ConfigError, OSError) as e:  # bad input (a --drive that is not text, a full disk)
        print(f'road2track demo: {e}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('road2track demo: interrupted; the nodes were stopped', file=sys.stderr)
        return 130
    _print_result(result, args.profile)
    return 0 if result.drive.get('finished') else 1


def _print_result(result, profile: str) -> None:
    """Print the demo's table, the scripted participant's ratings and where its files are."""
    print()
    print('MSDV per axis (ISO 2631-1 Wf, unfiltered, 10 Hz), participant '
          f'{result.participant}:')
    print(result.table_text)
    for note in result.notes:
        print(f'note: {note}')
    ratings = result.drive.get('misc_ratings') or []
    print(f'MISC ratings of the scripted participant ({profile}): '
          + (', '.join(str(v) for v in ratings) if ratings else 'none'))
    if result.drive.get('aborts'):
        print(f'the run was aborted: {result.drive["aborts"][-1]}')
    print()
    if result.area:
        print(f'test area:                {result.area}')
    print(f'driven path on the track: {result.figure}')
    print(f'recording (rosbag2 bag):  {result.run}')
    print(f'plan:                     {result.plan}')
    print(f'on-road drive:            {result.onroad}')
    print(f'everything:               {result.out_dir} ({result.drive["total_s"]:.0f} s)')
