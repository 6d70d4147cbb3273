"""``road2track report``: the study report (HTML + CSV, optionally PDF) from the recordings.

``road2track report RUNS... -o report.html [--plan PLAN] [--pdf]`` reads MCAP recordings (files
or folders of them), groups them by participant and condition from their metadata, and writes
the paper's results: MSDV table, synchronised time traces, spectra, MSDV and MISC over time,
MISC_max correlation, the statistical tests and NDRT counts.  Missing or partial runs are listed
in the report.  ``--demo-study DIR`` first writes a small synthetic study with known effects
into DIR and reports on it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from road2track.commands._options import add_lowpass_option, bounded_int, duration, finite_float
from road2track_core import Condition
from road2track_core.io.files import (
    FileCheckError,
    check_output_folder,
    check_outputs,
    check_own_folder,
)
from road2track_report import (
    Error,
    InputError,
    Settings,
    StudySpec,
    find_mcap_files,
    generate_study,
)
from road2track_report.report import build_report

NAME = 'report'
HELP = "write the study report (the paper's results) from MCAP recordings"
#: Longest time option [s] (7 days).
MAX_S = 7 * 24 * 3600.0
#: Written into a --demo-study folder: a later --demo-study may write there again.
DEMO_MARKER = '.road2track-demo-study'


def check_report_outputs(runs: list[str], output: str, plan: str | None, pdf: bool,
                         own_folders: tuple[str, ...] = ()) -> None:
    """Refuse, before reading, report outputs that are an input or lie in an input folder.

    The outputs are ``output`` (.html), ``<stem>_files/`` and ``<stem>.pdf``; the inputs the
    recordings (files and folders) and the plan. ``own_folders`` (a demo study this command
    wrote) may hold the outputs.

    :raises road2track_core.io.files.FileCheckError: see
        :func:`road2track_core.io.files.check_outputs`.
    """
    html = Path(output)
    if html.suffix.lower() not in ('.html', '.htm'):
        raise InputError(f'-o {html}: expected an .html file name')
    own = [Path(f).resolve() for f in own_folders]
    folders = [Path(r) for r in runs if Path(r).is_dir() and Path(r).resolve() not in own]
    files = [Path(r) for r in runs if Path(r).is_file()] + ([Path(plan)] if plan else [])
    for folder in own:
        files += [p for p in folder.rglob('*.mcap')]
    check_outputs([('-o', html), ('--pdf', html.with_suffix('.pdf') if pdf else None)],
                  inputs=files, input_folders=folders)
    check_output_folder('-o', html.parent / f'{html.stem}_files', inputs=files,
                        input_folders=folders)
    # the folder is replaced as a whole: only if it holds nothing but an earlier report's files
    check_own_folder(f'-o {html}:', html.parent / f'{html.stem}_files', 'report')


def check_demo_folder(folder: str) -> None:
    """Refuse a --demo-study folder that holds other files (a demo never overwrites them).

    :raises road2track_core.io.files.FileCheckError: the folder exists, is not empty and was not
        written by an earlier --demo-study.
    """
    p = Path(folder)
    if p.exists() and not p.is_dir():
        raise FileCheckError(f'--demo-study {p}: is a file, expected a folder')
    if p.is_dir() and any(p.iterdir()) and not (p / DEMO_MARKER).exists():
        raise FileCheckError(f'--demo-study {p}: the folder holds other files; choose a new or '
                             'empty folder (a demo study never overwrites files)')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the report's arguments."""
    _add_io_arguments(parser)
    _add_analysis_arguments(parser)
    _add_run_arguments(parser)


def _add_io_arguments(parser: argparse.ArgumentParser) -> None:
    """The recordings, the plan and the outputs."""
    parser.add_argument('runs', nargs='*', metavar='RUNS',
                        help='MCAP recordings, or folders searched recursively for *.mcap')
    parser.add_argument('-o', '--output', default='report.html',
                        help='HTML file to write (an existing one is replaced); CSV and PNG '
                             'files go to <stem>_files/ beside it, which is replaced as a whole '
                             'only if it holds nothing but an earlier report (else refused, '
                             'exit 2) (default %(default)s)')
    parser.add_argument('--plan', default=None,
                        help='plan file (MCAP or CSV) of the generated case (default: the plan '
                             'recorded in the test-track runs)')
    parser.add_argument('--pdf', action='store_true',
                        help='also write <stem>.pdf (headless Chromium, else matplotlib)')

def _add_analysis_arguments(parser: argparse.ArgumentParser) -> None:
    """The analysis settings (:class:`road2track_report.analysis.Settings`)."""
    parser.add_argument('--participant', default=None, metavar='ID',
                        help='participant of the one-run table, time traces and spectra '
                             '(default: the first with complete runs in both conditions)')
    parser.add_argument('--event-start', type=duration(-MAX_S, hi=MAX_S), default=None,
                        metavar='S',
                        help='on-road time [s] near which the event window starts (default: '
                             'the first standstill departure)')
    parser.add_argument('--event-duration', type=duration(0, lo_open=True), default=120.0,
                        metavar='S',
                        help='length of the event window [s] (default %(default)s)')
    parser.add_argument('--fs', type=finite_float(0, 1000, lo_open=True), default=10.0,
                        metavar='HZ',
                        help='analysis rate [Hz] (default %(default)s, the paper\'s filter rate)')
    parser.add_argument('--spectra-fs', type=finite_float(0, 1000, lo_open=True),
                        default=None, metavar='HZ',
                        help='rate of the measured runs\' spectra [Hz] (default: --fs; 50 '
                             'shows the bus\' whole band, as the paper\'s figures)')
    add_lowpass_option(parser, "apply the paper's zero-phase low-pass before MSDV and time traces "
                       '(equiripple, the default design, or butterworth); the tables then '
                       "show the share of the unfiltered MSDV kept. Default: ISO 2631-1's "
                       'MSDV of the unfiltered signals')
    parser.add_argument('--no-lowpass', action='store_true',
                        help='no low-pass (the default; kept for older scripts)')
    parser.add_argument('--total-axes', default='x,y', metavar='AXES',
                        help='axes of the study-wide MSDV_total (default %(default)s, as the '
                             'paper); any of x,y,z,roll,pitch,yaw')
    parser.add_argument('--complete-tolerance', type=duration(0), default=5.0, metavar='S',
                        help='a run ending at most this before its planned duration is '
                             'complete [s] (default %(default)s)')


def _add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """How the report is made: processes, title, a demo study first."""
    parser.add_argument('--jobs', type=bounded_int(0, 64), default=0, metavar='N',
                        help='processes reading the recordings (default 0: one per core, up '
                             'to 8, for 8 files or more)')
    parser.add_argument('--title', default=None, help='title of the report')
    parser.add_argument('--demo-study', default=None, metavar='DIR',
                        help='first write a synthetic study with known effects into DIR '
                             '(8 participants, 5-minute runs, problem runs included) and '
                             'report on it')



def run(args: argparse.Namespace) -> int:
    """Write the report; 0 on success, 2 on bad input."""
    try:
        runs = list(args.runs)
        settings = _settings(args)
        _check_paths(args, runs)
        if args.demo_study:
            _write_demo_study(args.demo_study)
            runs.append(args.demo_study)
        result = build_report(runs, args.output, plan=args.plan, settings=settings,
                              pdf=args.pdf, title=args.title, jobs=args.jobs)
    except (Error, ValueError, OSError) as e:
        print(f'road2track report: {e}', file=sys.stderr)
        return 2
    _print_summary(result)
    return 0


def _settings(args: argparse.Namespace):
    """The analysis settings from the options.

    :raises road2track_report.InputError: no runs and no demo study, contradicting options or
        a bad setting.
    """
    if not args.runs and not args.demo_study:
        raise InputError('give MCAP files or folders (or --demo-study DIR)')
    axes = tuple(a.strip() for a in args.total_axes.split(',') if a.strip())
    if args.lowpass and args.no_lowpass:
        raise InputError('--lowpass and --no-lowpass contradict each other')
    return Settings(fs_hz=args.fs, lowpass=bool(args.lowpass),
                    lowpass_design=args.lowpass or 'equiripple', total_axes=axes,
                    example_participant=args.participant, event_start_s=args.event_start,
                    event_duration_s=args.event_duration,
                    complete_tolerance_s=args.complete_tolerance,
                    spectra_fs_hz=args.spectra_fs)


def _check_paths(args: argparse.Namespace, runs: list[str]) -> None:
    """Check, before anything is read or written, the demo folder, the inputs, the outputs.

    :raises road2track_report.InputError, road2track_core.io.files.FileCheckError: what is wrong.
    """
    if args.demo_study:
        check_demo_folder(args.demo_study)
    if Path(args.output).suffix.lower() not in ('.html', '.htm'):
        raise InputError(f'-o {args.output}: expected an .html file name')
    if runs:  # input errors first (no such file, no .mcap files), then the outputs

        find_mcap_files(runs)
    check_report_outputs(runs, args.output, args.plan, args.pdf,
                         (args.demo_study,) if args.demo_study else ())


def _write_demo_study(folder: str) -> None:
    """Write the synthetic study (with its problem runs) into ``folder``, marked as a demo."""
    Path(folder).mkdir(parents=True, exist_ok=True)
    (Path(folder) / DEMO_MARKER).write_text('written by road2track report --demo-study\n')
    truth = generate_study(folder, StudySpec(problems=True))
    print(f'demo study written to {folder} ({len(truth.run_paths)} runs; '
          f'built in: test-track MSDV {100 * (truth.spec.track_ratio - 1):+.0f} % '
          'against on-road)')


def _print_summary(result) -> None:
    """Print what was written and the headline numbers of a ``ReportResult``."""
    summary = result.summary
    print(f'report   {result.html_path}')
    print(f'tables   {result.folder}/ ({len(result.csv_files)} CSV, '
          f'{len(result.figure_files)} figures, summary.json)')
    if result.pdf_path is not None:
        print(f'pdf      {result.pdf_path} ({result.pdf_method})')
    runs = summary['runs']
    print(f'runs     {runs[Condition.ON_ROAD]} on-road, {runs[Condition.TEST_TRACK]} test-track; '
          f'{len(summary["paired_participants"])} paired participants')
    total = summary['msdv_mean'].get('total', {})
    if total.get(Condition.ON_ROAD) is not None and total.get(Condition.TEST_TRACK) is not None:
        pct = total.get('test-track_pct')
        print(f'MSDV     test-track {total[Condition.TEST_TRACK]:.3g}, '
              f'on-road {total[Condition.ON_ROAD]:.3g} '
              f'm/s^1.5' + (f' ({pct:+.1f} %)' if pct is not None else ''))
    problems = summary['problems']
    if problems:
        print(f'problems {len(problems)} (listed in the report):')
        for problem in problems:
            who = ' / '.join(part for part in (problem['participant'], problem['condition'])
                             if part) or problem['file']
            print(f'  {problem["problem"]:18s} {who}: {problem["detail"]}')
