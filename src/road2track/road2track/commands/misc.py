"""``road2track misc``: MISC run files (summary, recovery after a crash) and a practice UI.

``road2track misc summary FILE...``
    Per-minute series and summary of MISC logger runs, recomputed from their event logs
    (``*_events.jsonl``, or a directory of them) by the paper's rules. ``--write`` writes the
    series and summary files of a run whose logger died before writing them (never
    overwriting existing ones).
``road2track misc practice``
    The experimenter's terminal UI without ROS, for training and for checking the keyboard and
    the beep before a session: the same session rules, files in ``--out`` (default a
    temporary directory).
"""

import argparse
import json
from pathlib import Path
import sys
from typing import Any

from misc_logger_node import (
    Beeper,
    LoggerSettings,
    MiscSession,
    OutputError,
    RunRecorder,
    SessionMeta,
    TerminalUI,
    atomic_write_text,
    rebuild_from_events,
    render,
    summary_csv_text,
    write_results,
)
from motion_sickness import MiscError
from road2track_core import ConfigError
from road2track_core.io.files import check_outputs

NAME = 'misc'
HELP = 'MISC runs: series and summary from event logs (crash recovery); offline practice UI'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this command's arguments to ``parser``."""
    sub = parser.add_subparsers(dest='misc_command', metavar='ACTION', required=True)
    s = sub.add_parser('summary', help='series and summary of runs from their event logs',
                       description='Recompute the per-minute MISC series and summary of MISC '
                                   'logger runs from their *_events.jsonl files.')
    s.add_argument('paths', nargs='+', metavar='FILE',
                   help='*_events.jsonl files, or directories holding them')
    s.add_argument('--json', action='store_true', help='print JSON (one object per run)')
    s.add_argument('--series', action='store_true', help='also print each per-minute series')
    s.add_argument('--csv', metavar='OUT', default='',
                   help='also write one summary row per run to OUT (a study table; the session '
                        'columns first); OUT must not exist')
    s.add_argument('--write', action='store_true',
                   help='write the missing *_misc.csv / *_summary.csv / *_summary.json of a run '
                        '(existing files are never overwritten)')
    p = sub.add_parser('practice', help='the terminal UI without ROS (training, key check)',
                       description='Run the MISC logger terminal UI offline: same keys, rules '
                                   'and files, no ROS.')
    p.add_argument('--participant', default='P00', help='participant id (P00)')
    p.add_argument('--condition', default='generated', help='condition (generated)')
    p.add_argument('--duration', type=float, default=300.0, metavar='S',
                   help='planned duration [s] (300)')
    p.add_argument('--period', type=float, default=60.0, metavar='S',
                   help='prompt period [s] (60)')
    p.add_argument('--window', type=float, default=20.0, metavar='S',
                   help='prompt window [s] (20)')
    p.add_argument('--stop-level', type=int, default=6, help='stop level (6)')
    p.add_argument('--beep', default='auto', choices=['auto', 'sound', 'bell', 'none'],
                   help='beep mode (auto)')
    p.add_argument('--out', default='', help='output directory (default: a temporary one)')


def run(args: argparse.Namespace) -> int:
    """Run the chosen action; return the exit status."""
    if args.misc_command == 'summary':
        return _summary(args)
    return _practice(args)


def _event_logs(paths: list[str]) -> list[Path]:
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob('*_events.jsonl'))
            if not found:
                raise FileNotFoundError(f'{p}: no *_events.jsonl file in this directory')
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise FileNotFoundError(f'{p}: no such file or directory')
    return out


def _summary(args: argparse.Namespace) -> int:

    try:
        logs = _event_logs(args.paths)
    except FileNotFoundError as e:
        print(f'road2track misc: {e}', file=sys.stderr)
        return 2
    problem = _csv_problem(args.csv, logs)
    if problem:
        print(f'road2track misc: {problem}', file=sys.stderr)
        return 2
    status = 0
    docs = []
    table = []
    for path in logs:
        rebuilt = _rebuilt(path)
        if rebuilt is None:
            status = 1
            continue
        meta, settings, series, summary = rebuilt
        d = summary.to_dict()
        table.append((meta, summary))
        doc = {'file': str(path), 'session': meta.to_dict(), 'summary': d}
        if args.series or args.json:
            doc['series'] = [{'minute': m.minute, 'misc': m.value, 'source': m.source}
                             for m in series]
        docs.append(doc)
        if args.write and not _write_rebuilt(path, meta, settings, series, summary):
            status = 1
        if not args.json:
            _print_run(meta, d, series if args.series else None)
    if args.json:
        print(json.dumps(docs if len(docs) != 1 else docs[0], indent=2))
    if args.csv:
        try:
            atomic_write_text(Path(args.csv), summary_csv_text(table))
        except OutputError as e:  # a full disk: one line, no temporary left
            print(f'road2track misc: --csv: {e}', file=sys.stderr)
            return 2
        print(f'wrote {args.csv} ({len(table)} runs)', file=sys.stderr)
    return status


def _rebuilt(path: Path) -> tuple | None:
    """The run of an event log (its notes printed), or None (the reason printed)."""
    notes: list[str] = []
    try:
        rebuilt = rebuild_from_events(path, notes)
    except (OutputError, MiscError, KeyError, TypeError, ValueError) as e:
        where = '' if str(path) in str(e) else f'{path}: '
        print(f'road2track misc: {where}{e}', file=sys.stderr)
        return None
    for note in notes:  # duplicated event lines, counted once
        print(f'road2track misc: note: {note}', file=sys.stderr)
    return rebuilt


def _csv_problem(csv: str | None, logs: list) -> str:
    """Return why ``--csv`` cannot be written ('' if it can): it exists, or is an input."""
    if csv and Path(csv).exists():
        return f'{csv} exists; choose a new file'
    try:
        check_outputs([('--csv', csv or None)], inputs=logs)
    except ValueError as e:
        return str(e)
    return ''


def _write_rebuilt(path: Path, meta: Any, settings: Any, series: list, summary: Any) -> bool:
    """Write the run's result files beside its event log (never over existing ones).

    :returns: False if writing them failed (a full disk; said on stderr in one line).
    """
    folder = path.parent
    targets = [folder / f'{meta.run_id}_{n}' for n in ('misc.csv', 'summary.csv', 'summary.json')]
    existing = [t for t in targets if t.exists()]
    if existing:
        print(f'road2track misc: {meta.run_id}: not written, '
              f'{", ".join(t.name for t in existing)} exist already', file=sys.stderr)
        return True  # nothing to do: the run's files are there
    try:
        write_results(folder, meta, settings, series, summary,
                      extra={'rebuilt_from': path.name})
    except OutputError as e:
        print(f'road2track misc: {meta.run_id}: {e}', file=sys.stderr)
        return False
    print(f'wrote {", ".join(str(t) for t in targets)}', file=sys.stderr)
    return True


def _print_run(meta: Any, d: dict, series: list | None) -> None:
    """Print one run's summary line (and its per-minute series, if given)."""
    mx = '-' if d['misc_max'] is None else d['misc_max']
    tmx = '-' if d['time_to_misc_max_s'] is None else f'{d["time_to_misc_max_s"]:.0f} s'
    print(f'{meta.run_id}: {meta.participant_id} {meta.condition} session '
          f'{meta.session_number}: {d["outcome"]} ({d["end_reason"]}) after '
          f'{d["duration_s"]:.0f} s; MISC_max {mx} at {tmx}; NDRT {d["ndrt_count"]}; '
          f'{d["n_prompts_answered"]}/{d["n_prompts"]} prompts answered')
    if series is not None:
        print('  ' + ' '.join('-' if m.value is None else str(m.value) for m in series))


def _practice(args: argparse.Namespace) -> int:
    import os
    import tempfile
    import time

    if not (os.isatty(sys.stdin.fileno()) and os.isatty(sys.stdout.fileno())):
        print('road2track misc practice: needs a terminal (stdin and stdout)', file=sys.stderr)
        return 2
    try:
        settings = LoggerSettings(period_s=args.period, window_s=args.window,
                                  stop_level=args.stop_level)
        meta = SessionMeta(args.participant, args.condition, 1, args.duration,
                           participant_id_pattern=r'.+',
                           conditions=(args.condition,)).with_run_id(time.time())
    except ConfigError as e:
        print(f'road2track misc practice: {e}', file=sys.stderr)
        return 2
    out = args.out or tempfile.mkdtemp(prefix='misc-practice-')
    recorder = RunRecorder(out, settings)
    recorder.bind(meta)
    ui = TerminalUI(sys.stdin.fileno(), sys.stdout.fileno())
    beeper = Beeper(args.beep, bell=ui.bell)

    def on_event(ev) -> None:
        if ev.kind == 'prompt':
            beeper.beep()

    session = MiscSession(meta, settings, sinks=[recorder, on_event])
    session.start()
    try:
        _practice_loop(session, ui, out)
    except KeyboardInterrupt:
        pass
    finally:
        session.shutdown()
        ui.close()
        beeper.close()
        recorder.close()
    print(f'practice run files: {", ".join(str(p) for p in recorder.paths.values())}')
    return 0


def _practice_loop(session: Any, ui: Any, out: str) -> None:
    """Feed the keys to the session and redraw, every 50 ms, until Ctrl-C."""
    import time

    while True:
        for key, t in ui.drain():
            session.key(key, at=t)
        session.tick()
        ui.draw(render(session, beep_note=f'practice mode (no ROS); files in {out}; '
                                          'Ctrl-C to quit'))
        time.sleep(0.05)
