"""Files of a run: an fsync'ed event log during the run, series and summary at the end.

For run id ``R`` in the output directory:

``R_events.jsonl``
    One JSON object per event (start, prompt, rating, ndrt, abort, notice, end), written and
    fsync'ed as it happens, so a crash or power cut loses nothing already entered.
    :func:`rebuild_from_events` turns it back into a series and a summary.
``R_ratings.csv``
    Every accepted rating as it is entered (fsync'ed per line).
``R_misc.csv``
    The per-minute series (``minute, prompt_time_s, misc, source, rating_time_s``), written
    atomically at the end of the run.
``R_summary.csv`` / ``R_summary.json``
    MISC_max, time to MISC_max, NDRT count, outcome, ... (atomic, at the end). The JSON also holds
    the series and the settings.

Every CSV row starts with the session columns (participant_id, condition, session_number,
run_id), so runs concatenate into one table.
"""

from collections.abc import Callable
import csv
import errno
import io
import json
import os
from pathlib import Path
from typing import Any

from misc_logger_node.errors import OutputError
from misc_logger_node.session import Event, LoggerSettings, SessionMeta
from motion_sickness import misc as rules
from road2track_core.io import files
from road2track_core.io.files import (
    FileCheckError,
    OutputSet,
    check_input,
    fsync_dir,
    iter_text_lines,
    shorten,
)

SESSION_COLUMNS = ('participant_id', 'condition', 'session_number', 'run_id')
SERIES_COLUMNS = SESSION_COLUMNS + ('minute', 'prompt_time_s', 'misc', 'source',
                                    'rating_time_s')
RATING_COLUMNS = SESSION_COLUMNS + ('run_time_s', 'wall_time_s', 'misc', 'role', 'channel',
                                    'minute')
SUMMARY_COLUMNS = SESSION_COLUMNS + (
    'planned_duration_s', 'duration_s', 'outcome', 'end_reason', 'misc_max',
    'time_to_misc_max_s', 'series_max', 'minute_of_series_max', 'ndrt_count', 'n_ratings',
    'n_prompts', 'n_prompts_answered', 'reached_stop_level', 'terminated')


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file, fsync and rename (never half a file).

    :raises OutputError: the file cannot be written (a full disk): one line naming it; the
        temporary file is removed and an older file of that name kept.
    """
    try:
        files.atomic_write_text(path, text)
    except OSError as e:
        raise OutputError(str(e) if isinstance(e, files.WriteError)
                          else f'cannot write {path}: {e.strerror or e}') from e


#: The files of run ``R`` in the output folder (the incremental ones, then the results).
RUN_FILES = ('events.jsonl', 'ratings.csv', 'misc.csv', 'summary.csv', 'summary.json')


def _csv_text(columns: tuple[str, ...], rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator='\n')
    w.writeheader()
    for row in rows:
        w.writerow({k: _cell(row.get(k)) for k in columns})
    return buf.getvalue()


def _cell(v: Any) -> Any:
    if v is None:
        return ''
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return f'{v:.3f}'
    return v


def summary_csv_text(runs: list[tuple[SessionMeta, rules.MiscSummary]]) -> str:
    """Return the summary CSV (header + one row per run, session columns first)."""
    return _csv_text(SUMMARY_COLUMNS, [dict(_session_cells(meta), **summary.to_dict())
                                       for meta, summary in runs])


def series_rows(meta: SessionMeta, series: list[rules.MinuteValue]) -> list[dict[str, Any]]:
    """Return the series CSV rows (session columns first)."""
    s = _session_cells(meta)
    return [dict(s, minute=m.minute, prompt_time_s=m.prompt_time_s, misc=m.value,
                 source=m.source, rating_time_s=m.rating_time_s) for m in series]


def _session_cells(meta: SessionMeta) -> dict[str, Any]:
    return {'participant_id': meta.participant_id, 'condition': meta.condition,
            'session_number': meta.session_number, 'run_id': meta.run_id}


def write_results(folder: Path, meta: SessionMeta, settings: LoggerSettings,
                  series: list[rules.MinuteValue], summary: rules.MiscSummary,
                  extra: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write ``R_misc.csv``, ``R_summary.csv`` and ``R_summary.json`` atomically.

    :returns: ``{'series': path, 'summary_csv': path, 'summary_json': path}``.
    """
    folder = Path(folder)
    rid = meta.run_id
    paths = {'series': folder / f'{rid}_misc.csv',
             'summary_csv': folder / f'{rid}_summary.csv',
             'summary_json': folder / f'{rid}_summary.json'}
    doc = {'session': meta.to_dict(), 'summary': summary.to_dict(),
           'series': [{'minute': m.minute, 'prompt_time_s': m.prompt_time_s, 'misc': m.value,
                       'source': m.source, 'rating_time_s': m.rating_time_s} for m in series],
           'settings': settings_dict(settings)}
    if extra:
        doc.update(extra)
    _write_set({paths['series']: _csv_text(SERIES_COLUMNS, series_rows(meta, series)),
                paths['summary_csv']: summary_csv_text([(meta, summary)]),
                paths['summary_json']: json.dumps(_rounded(doc), indent=2) + '\n'})
    return paths


def _write_set(texts: dict[Path, str]) -> None:
    """Write the files as a set (all or none; no temporary left after a failure).

    :raises OutputError: a file cannot be written (a full disk): one line naming it.
    """
    path = next(iter(texts))
    try:
        with OutputSet() as outs:
            for path, text in texts.items():
                with open(outs.file(path), 'w', encoding='utf-8', newline='') as f:
                    f.write(text)
    except OSError as e:
        what = 'the disk is full' if e.errno in (errno.ENOSPC, errno.EDQUOT) else (
            e.strerror or str(e))
        raise OutputError(f'cannot write {path} (and the other result files of the run): '
                          f'{what}; none was written') from e


def _rounded(obj: Any, ndigits: int = 3) -> Any:
    """Round the floats of a JSON document to ``ndigits`` (run times to the millisecond)."""
    if isinstance(obj, float):
        return round(obj, ndigits)
    if isinstance(obj, dict):
        return {k: _rounded(v, ndigits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_rounded(v, ndigits) for v in obj]
    return obj


def settings_dict(settings: LoggerSettings) -> dict[str, Any]:
    """Return the settings as a plain dict."""
    return {k: getattr(settings, k) for k in settings.__dataclass_fields__}


class RunRecorder:
    """A session sink writing the run's files (see the module docstring).

    A write that fails during the run (disk full, USB stick pulled) does not stop the session:
    the error goes to ``on_error`` (and :attr:`errors` counts them), the ratings still go out as
    messages, and the recorder keeps trying with the next event.

    :param folder: output directory (created if missing).
    :param settings: the session's settings (recorded in the event log and summary).
    :param on_error: called with a message when writing a file fails.
    :raises OutputError: the directory cannot be created or written.
    """

    def __init__(self, folder: str | os.PathLike, settings: LoggerSettings,
                 on_error: Callable[[str], None] | None = None) -> None:
        self.folder = Path(folder).expanduser()
        self.settings = settings
        self.on_error = on_error
        self.errors = 0
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f'output directory {self.folder}: cannot create it ({e})') from e
        if not os.access(self.folder, os.W_OK):
            raise OutputError(f'output directory {self.folder}: not writable')
        self.meta: SessionMeta | None = None
        self.paths: dict[str, Path] = {}
        self._events = None
        self._ratings = None

    def bind(self, meta: SessionMeta) -> None:
        """Open the run's incremental files for ``meta`` (at the start event).

        :raises OutputError: files of this run id exist already (a run is never overwritten).
        """
        self.meta = meta
        rid = meta.run_id
        self.paths = {'events': self.folder / f'{rid}_events.jsonl',
                      'ratings': self.folder / f'{rid}_ratings.csv'}
        for p in (self.folder / f'{rid}_{name}' for name in RUN_FILES):  # results too
            if p.exists() or p.is_symlink():
                raise OutputError(f'{p} exists: run id {rid!r} was used before; choose another '
                                  'session.run_id (a run is never overwritten)')
        try:
            # 'x': fail rather than overwrite; line buffering + fsync per line.
            self._events = open(self.paths['events'], 'x', encoding='utf-8', buffering=1)
            self._ratings = open(self.paths['ratings'], 'x', encoding='utf-8', buffering=1,
                                 newline='')
        except OSError as e:
            raise OutputError(f'cannot create the files of run {rid} in {self.folder}: {e}') from e
        self._ratings.write(','.join(RATING_COLUMNS) + '\n')
        self._sync(self._ratings)
        fsync_dir(self.folder)

    @staticmethod
    def _sync(f) -> None:
        f.flush()
        os.fsync(f.fileno())

    def __call__(self, event: Event) -> None:
        """Record one event (the session calls this); a write failure goes to ``on_error``."""
        if self._events is None:
            return
        try:
            self._record(event)
        except (OSError, ValueError) as e:     # ValueError: a file closed under us
            self.errors += 1
            msg = (f'writing the run files failed ({type(e).__name__}: {e}); the {event.kind} '
                   'event is only in the published messages')
            if self.on_error is not None:
                self.on_error(msg)
            else:
                raise OutputError(msg) from e

    def _record(self, event: Event) -> None:
        d = event.to_dict()
        d.pop('series', None)
        if event.kind == 'start':
            d['session'] = self.meta.to_dict()
            d['settings'] = settings_dict(self.settings)
        self._events.write(json.dumps(d, sort_keys=True) + '\n')
        self._sync(self._events)
        if event.kind == 'rating':
            row = dict(_session_cells(self.meta), run_time_s=event.run_time_s,
                       wall_time_s=event.wall_time_s, misc=event.value, role=event.role,
                       channel=event.channel, minute=event.minute)
            buf = io.StringIO()
            csv.DictWriter(buf, fieldnames=list(RATING_COLUMNS), lineterminator='\n').writerow(
                {k: _cell(row[k]) for k in RATING_COLUMNS})
            self._ratings.write(buf.getvalue())
            self._sync(self._ratings)
        elif event.kind == 'end':
            self.paths.update(write_results(self.folder, self.meta, self.settings,
                                            event.series, event.summary))

    def close(self) -> None:
        """Close the incremental files (safe to call twice)."""
        for name in ('_events', '_ratings'):
            f = getattr(self, name)
            if f is not None:
                f.close()
                setattr(self, name, None)


#: Largest event log read (a 2-hour run logs well under 5 MB).
MAX_EVENT_LOG_BYTES = 256 * 10**6


def _read_numbered(path: str | os.PathLike
                   ) -> tuple[list[tuple[int, dict[str, Any]]], list[tuple[int, int]]]:
    """Return the log's ``(line number, event)`` and its duplicated lines ``(line, first)``.

    An event line equal to an earlier one (the same JSON object: every event carries its wall
    time, so the logger never writes one twice; a copy tool or a resumed transfer does) is
    dropped, so that it is counted once.
    """

    def bad_json(text: str) -> float:
        raise ValueError(f'{text} is not a number in an event log')

    out: list[tuple[int, dict[str, Any]]] = []
    seen: dict[str, int] = {}
    duplicates: list[tuple[int, int]] = []
    pending: tuple[int, str, Exception] | None = None
    try:
        check_input(path, 'event log', max_bytes=MAX_EVENT_LOG_BYTES)
        for lineno, line in iter_text_lines(path):
            if not line.strip():
                continue
            if pending is not None:  # a bad line that was not the last one
                raise OutputError(f'{path}: line {pending[0]} is not JSON ({pending[2]})')
            try:
                obj = json.loads(line, parse_constant=bad_json)
            except (json.JSONDecodeError, ValueError, RecursionError) as e:
                pending = (lineno, line, e)  # a torn last line (power cut) is skipped
                continue
            if not isinstance(obj, dict):
                raise OutputError(f'{path}: line {lineno}: expected a JSON object, got '
                                  f'{shorten(line.strip(), 60)}')
            key = json.dumps(obj, sort_keys=True)
            if key in seen:
                duplicates.append((lineno, seen[key]))
                continue
            seen[key] = lineno
            out.append((lineno, obj))
    except FileCheckError as e:
        raise OutputError(str(e)) from None
    except OutputError:
        raise
    except OSError as e:
        raise OutputError(f'cannot read event log {path}: {e}') from e
    return out, duplicates


def duplicates_note(path: str | os.PathLike, duplicates: list[tuple[int, int]]) -> str:
    """Return the one-line note on an event log's duplicated lines ('' if none)."""
    if not duplicates:
        return ''
    shown = ', '.join(f'{n} (= line {first})' for n, first in duplicates[:5])
    more = f' and {len(duplicates) - 5} more' if len(duplicates) > 5 else ''
    return (f'{path}: {len(duplicates)} duplicated event line{"s" if len(duplicates) > 1 else ""}'
            f' counted once: line {shown}{more}')


def read_events(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Read an event log; a torn last line (power cut mid-write) is skipped.

    Lines are read with a bounded length (a binary file is refused at its first line).

    :raises OutputError: the file cannot be read, is not UTF-8 text, or a line other than the
        last is not a JSON object.
    """
    return [obj for _, obj in _read_numbered(path)[0]]


def rebuild_from_events(path: str | os.PathLike, notes: list[str] | None = None
                        ) -> tuple[SessionMeta, LoggerSettings, list[rules.MinuteValue],
                                   rules.MiscSummary]:
    """Recompute series and summary from an event log (e.g. after a crash).

    A log without an ``end`` event is taken to end at its last event (reason ``shutdown``).
    A duplicated event line is counted once (:func:`_read_numbered`).

    :param notes: gets a line about the log's duplicated event lines, if it has any.

    :raises OutputError: not an event log of this logger, or an event with a missing or
        mistyped field (the message names the line).
    """
    numbered, duplicates = _read_numbered(path)
    if duplicates and notes is not None:
        notes.append(duplicates_note(path, duplicates))
    start = next(((n, e) for n, e in numbered if e.get('kind') == 'start' and 'session' in e),
                 None)
    if start is None:
        raise OutputError(f'{path}: expected an event log with a start event (session and '
                          'settings); is this a MISC logger *_events.jsonl file?')
    where = {'line': start[0]}

    def bad(e: Exception) -> OutputError:
        what = f'no field {e}' if isinstance(e, KeyError) else str(e)
        return OutputError(f'{path}: line {where["line"]}: {what}')

    try:
        meta, settings = _start_of(start[1])
        ratings, prompts, ndrt, end = _collect(numbered, where)
        if end is not None:
            where['line'] = next(n for n, e in numbered if e is end)
            end_s = rules.check_run_time(end['run_time_s'], 'end time')
            reason = str(end['end_reason'])
        else:
            end_s = 0.0
            for n, e in numbered:
                where['line'] = n
                if e.get('run_time_s') is not None:
                    end_s = max(end_s, rules.check_run_time(e['run_time_s'], 'event time'))
            reason = rules.END_SHUTDOWN
    except (KeyError, TypeError, ValueError) as e:
        raise bad(e) from e
    cfg = settings.series_config(meta.planned_duration_s)
    series = rules.minute_series(ratings, end_s, cfg, prompts)
    summary = rules.summarize(ratings, series, end_s, reason, cfg, ndrt)
    return meta, settings, series, summary


def _start_of(start: dict) -> tuple[SessionMeta, LoggerSettings]:
    """Return the run's metadata and settings from its start event (KeyError, TypeError)."""
    s = start['session']
    if not isinstance(s, dict):
        raise TypeError(f'start event: expected a session object, got {type(s).__name__}')
    fields = LoggerSettings.__dataclass_fields__
    given = start.get('settings', {})
    if not isinstance(given, dict):
        raise TypeError('start event: expected a settings object')
    settings = LoggerSettings(**{k: v for k, v in given.items() if k in fields})
    meta = SessionMeta(str(s['participant_id']), str(s['condition']),
                       int(s['session_number']), float(s['planned_duration_s']),
                       str(s['run_id']), participant_id_pattern=r'.+',
                       conditions=(str(s['condition']),))
    return meta, settings


def _collect(numbered: list[tuple[int, dict]], where: dict
             ) -> tuple[list[rules.Rating], list[float], int, dict | None]:
    """Return the ratings, prompt times, NDRT count and end event of the log.

    ``where['line']`` follows the event being read (for the error message).
    """
    ratings, prompts, ndrt, end = [], [], 0, None
    for n, e in numbered:
        where['line'] = n
        kind = e.get('kind')
        if kind == 'rating':
            ratings.append(rules.Rating(e['run_time_s'], e['value'], str(e.get('channel', ''))))
        elif kind == 'prompt':
            prompts.append(rules.check_run_time(e['run_time_s'], 'prompt time'))
        elif kind == 'ndrt':
            count = e.get('count', 0)
            if isinstance(count, bool) or not isinstance(count, int) or count < 0:
                raise TypeError(f'ndrt event: expected a count >= 0, got {count!r}')
            ndrt = max(ndrt, count)
        elif kind == 'end' and end is None:
            end = e
    return ratings, prompts, ndrt, end
