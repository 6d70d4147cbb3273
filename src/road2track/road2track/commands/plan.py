"""``road2track plan``: turn on-road drives into a track plan, with a fidelity report."""

import argparse
import sys

from mpc_planner_node import Error as PlannerError
from mpc_planner_node import (
    check_plan_outputs,
    check_solved,
    format_pilot,
    format_report,
    load_config,
    plan_files,
    plan_with_pilots,
    urban_drive,
    write_outputs,
    write_report,
    write_urban_csv,
)
from road2track.commands._options import bounded_int, duration, finite_float
from road2track_core.io.files import OutputSet, atomic_path, check_input, check_outputs

NAME = 'plan'
HELP = ('plan on-road reference drive(s) (CSV t,ax,ay[,v,yaw_rate] or suite MCAP) onto the '
        'test track with the paper\'s MPC; writes the plan, a report and a figure')

EXIT_OK, EXIT_VIOLATIONS, EXIT_INPUT = 0, 1, 2
#: Largest reference CSV read (a 10-hour drive at 50 Hz is about 100 MB).
MAX_CSV_BYTES = 512 * 10**6
#: Longest synthetic drive [s] (a day of driving; 50 Hz samples).
MAX_URBAN_S = 86400.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    _add_inputs_and_outputs(parser)
    _add_planning_options(parser)
    _add_urban_options(parser)


def _add_inputs_and_outputs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('references', nargs='*', metavar='REFERENCE',
                        help='reference drive(s): CSV with columns t, ax, ay[, v, yaw_rate] '
                             '(SI) or an MCAP recorded by the suite (topic vehicle/state); '
                             'several are aligned and averaged')
    parser.add_argument('-o', '--output', metavar='PLAN.mcap',
                        help='plan file to write (MCAP, topic "plan"); the outputs replace '
                             'existing files of their names as a set (all or none), never an '
                             'input')
    parser.add_argument('--csv', metavar='PLAN.csv', help='also write the plan as CSV')
    parser.add_argument('--config', metavar='FILE',
                        help='planner YAML (vehicle, track, weights, bounds, mpc, standstill, '
                             'solver); default: the paper\'s values')
    parser.add_argument('--area', metavar='FILE',
                        help='the test area: GeoJSON (a WGS84 Polygon; holes are no-go zones) '
                             'or a local metric polygon in YAML (outer, holes); overrides the '
                             'config\'s track section; default: the paper\'s 175 m x 70 m')
    parser.add_argument('--area-frame', choices=('enu', 'utm'), default=None,
                        help='metric frame of a GeoJSON area (default enu: the tangent plane '
                             'at its south-west corner)')
    parser.add_argument('--report', metavar='REPORT.json', help='write the report as JSON')
    parser.add_argument('--figure', metavar='FIG.png',
                        help='figure to write (default: next to the plan, .png)')
    parser.add_argument('--no-figure', action='store_true', help='do not draw the figure')


def _add_planning_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--align', choices=('xcorr', 'time'), default='xcorr',
                        help='how several references are aligned before averaging '
                             '(default: cross-correlation of ay)')
    parser.add_argument('--solver', choices=('rti', 'ipopt'),
                        help='override solver.method of the config')
    parser.add_argument('--plan-id', help='plan id (default: first reference name + UTC time)')
    parser.add_argument('--duration', type=duration(0, lo_open=True), metavar='S',
                        help='plan only the first S seconds of the reference')
    parser.add_argument('--max-gap', type=finite_float(0, 86400, lo_open=True), default=0.5,
                        metavar='S',
                        help='refuse references with a gap between two samples longer than '
                             'S seconds (default 0.5, as road2track msdv); a larger S plans '
                             'across such gaps by interpolation')
    parser.add_argument('--allow-violations', action='store_true',
                        help='write the plan even if a point breaks a guarantee (track margin, '
                             'speed bounds); exit status stays 1')
    parser.add_argument('--pilot', action='append', default=[], metavar='RUN',
                        help='a recorded test-track run (bag folder or MCAP) of an earlier plan '
                             'of this reference: the plan is corrected so that the ride, not '
                             'the plan, reproduces the road\'s dose; repeat it for a further '
                             'pilot of the corrected plan, in order (see mpc_planner_node.pilot)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def _add_urban_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--make-urban-reference', metavar='CSV',
                        help='instead of planning: write the seeded synthetic urban drive as '
                             'a reference CSV (see --urban-duration, --urban-seed)')
    parser.add_argument('--urban-duration', type=finite_float(10, MAX_URBAN_S, lo_open=True),
                        default=300.0, metavar='S',
                        help=f'length of the synthetic drive [s] (default 300, at most '
                             f'{MAX_URBAN_S:g})')
    parser.add_argument('--urban-seed', type=bounded_int(0, 2**32 - 1), default=1,
                        help='seed of the synthetic drive (0 to 2^32-1)')


def _progress_bar(quiet: bool):
    """Return ``(update, close)``; the bar appears at the first update (not for bad input)."""
    if quiet:
        return None, lambda: None
    from tqdm import tqdm

    bars = []

    def update(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(
                total=total, unit='step', desc='planning', file=sys.stderr,
                dynamic_ncols=True,
                bar_format='{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} '
                           '[{elapsed}<{remaining} remaining, {rate_fmt}]'))
        bar = bars[0]
        if bar.total != total:
            bar.reset(total=total)  # restarts the clock: solver build time is not counted
        bar.update(done - bar.n)

    def close() -> None:
        if bars:
            bars[0].close()

    return update, close


def _write_all(out, write_outputs, plan_path, csv_path, report_path, figure_path) -> list:
    """Write the outputs as a set: all replace the old files, or none does.

    Each output goes to a temporary beside it first; only when every one is written are they
    renamed into place (:class:`road2track_core.io.files.OutputSet`), so a failure (a read-only
    folder, a full disk, an error while drawing) leaves the files of an earlier run as they
    were and no temporaries behind.
    """
    from pathlib import Path

    with OutputSet() as outs:
        tmp = {name: outs.file(path) if path else None for name, path in
               (('plan', plan_path), ('csv', csv_path), ('report', report_path),
                ('figure', figure_path))}
        write_outputs(out, tmp['plan'], csv_path=tmp['csv'], report_path=tmp['report'],
                      figure_path=tmp['figure'])
    return [Path(p) for p in (plan_path, csv_path, report_path, figure_path) if p]


def run(args: argparse.Namespace) -> int:
    """Run the command; 0 ok, 1 guarantee violations, 2 bad input or configuration."""
    from pathlib import Path

    if args.make_urban_reference:
        return _make_urban_reference(args)
    if not args.references or not args.output:
        print('road2track plan: expected REFERENCE... and -o PLAN.mcap', file=sys.stderr)
        return EXIT_INPUT

    figure = None if args.no_figure else (args.figure or Path(args.output).with_suffix('.png'))
    try:
        out = _plan(args, figure)
    except (PlannerError, OSError, ValueError) as e:
        print(f'road2track plan: {e}', file=sys.stderr)
        return EXIT_INPUT
    print(format_report(out.report))
    if 'pilot' in out.report:
        print(format_pilot(out.report['pilot']))
    refused = _refusal(out, args.allow_violations)
    if refused:
        print(f'road2track plan: {refused}', file=sys.stderr)
        if args.report:
            write_report(out, args.report)
        return EXIT_VIOLATIONS
    try:
        written = _write_all(out, write_outputs, args.output, args.csv, args.report, figure)
    except (OSError, ValueError) as e:
        print(f'road2track plan: writing the outputs failed (no file replaced): {e}',
              file=sys.stderr)
        return EXIT_INPUT
    for p in written:
        print(f'wrote {p}')
    return EXIT_VIOLATIONS if out.report['violations'] else EXIT_OK


def _make_urban_reference(args: argparse.Namespace) -> int:
    """Write the seeded synthetic urban drive as a reference CSV (``--make-urban-reference``)."""
    try:
        check_outputs([('--make-urban-reference', args.make_urban_reference)],
                      inputs=list(args.references) + ([args.config] if args.config else []))
        d = urban_drive(args.urban_duration, seed=args.urban_seed)
        with atomic_path(args.make_urban_reference) as tmp:
            write_urban_csv(d, tmp)
    except (PlannerError, OSError, ValueError) as e:
        print(f'road2track plan: {e}', file=sys.stderr)
        return EXIT_INPUT
    path = args.make_urban_reference
    print(f'wrote {path} ({args.urban_duration:g} s, seed {args.urban_seed}, '
          f'{len(d.stops)} standstills)')
    return EXIT_OK


def _plan(args: argparse.Namespace, figure):
    """Check the inputs and outputs, load the configuration and plan the references.

    :raises mpc_planner_node.errors.Error, OSError, ValueError: bad input or configuration.
    """
    import dataclasses

    check_plan_outputs([*args.references, *args.pilot], args.output, csv_path=args.csv,
                       report_path=args.report, figure_path=figure, config_path=args.config)
    for ref in args.references:  # MCAP is read streaming; a CSV is held in memory
        if not str(ref).lower().endswith('.mcap'):
            check_input(ref, 'reference', max_bytes=MAX_CSV_BYTES)
    if args.area:
        check_input(args.area, 'area')
    cfg = load_config(args.config, area=args.area, frame=args.area_frame)
    if args.solver:
        cfg = dataclasses.replace(
            cfg, solver=dataclasses.replace(cfg.solver, method=args.solver))
    update, close = _progress_bar(args.quiet)
    try:
        if args.pilot:
            return plan_with_pilots(args.references, args.pilot, cfg=cfg, align=args.align,
                                    plan_id=args.plan_id, progress=update,
                                    max_duration_s=args.duration)
        return plan_files(args.references, cfg=cfg, align=args.align, plan_id=args.plan_id,
                          progress=update, max_duration_s=args.duration,
                          max_gap_s=args.max_gap)
    finally:
        close()


def _refusal(out, allow_violations: bool) -> str | None:
    """Why the plan is not written (the solver failed, or it breaks a guarantee), or None."""
    try:
        check_solved(out)
    except PlannerError as e:
        return str(e)
    if out.report['violations'] and not allow_violations:
        return ('the plan breaks a guarantee; not written (use '
                '--allow-violations to write it anyway for inspection)')
    return None
