"""The experimenter's terminal screen: what the session shows, and a raw-key terminal.

:func:`render` turns a :class:`~misc_logger_node.session.MiscSession` into screen lines (pure,
testable). :class:`TerminalUI` puts a terminal into cbreak mode (keys arrive one by one, Ctrl-C
still interrupts), reads keys on a thread with their time stamps, and redraws the screen in the
alternate buffer; it restores the terminal on close.
"""

from collections.abc import Iterator
import os
import queue
import select
import termios
import threading
import time
import tty

from misc_logger_node.session import KEY_HELP, MiscSession
from motion_sickness import misc as rules
from road2track_core import EventLevel

#: Line styles understood by :class:`TerminalUI`.
STYLES = {None: '', 'bold': '\x1b[1m', 'reverse': '\x1b[7m', 'alert': '\x1b[1;37;41m',
          'dim': '\x1b[2m'}
_RESET = '\x1b[0m'


def _mmss(seconds: float | None) -> str:
    if seconds is None:
        return '--:--'
    s = int(max(0.0, seconds))
    return f'{s // 60:02d}:{s % 60:02d}'


def render(session: MiscSession, width: int = 80, n_notices: int = 6,
           beep_note: str = '', alert: str = '') -> list[tuple[str, str | None]]:
    """Return the screen as ``(text, style)`` lines for the session's current state.

    :param alert: a line shown in red under the title (e.g. a file error), if not empty.
    """
    m = session.meta
    rule = '-' * min(width, 78)
    lines: list[tuple[str, str | None]] = [
        (f'MISC logger  {m.participant_id}  {m.condition}  session {m.session_number}  '
         f'run {m.run_id}', 'bold'),
        (rule, 'dim'),
    ]
    if alert:
        lines.insert(1, (alert[:width], 'alert'))
    lines += _state_lines(session)
    lines += _rating_lines(session, width)
    lines.append((rule, 'dim'))
    for ev in session.notices[-n_notices:]:
        stamp = _mmss(ev.run_time_s)
        style = 'alert' if ev.level == EventLevel.ERROR else None
        lines.append((f'{stamp} {ev.level:7s} {ev.text}'[:width], style))
    lines.extend([('', None)] * max(0, n_notices - len(session.notices[-n_notices:])))
    lines.append((rule, 'dim'))
    lines.append((f'keys: {KEY_HELP}, Ctrl-C = quit'[:width], 'dim'))
    if beep_note:
        lines.append((beep_note[:width], 'dim'))
    return lines


def _state_lines(session: MiscSession) -> list[tuple[str, str | None]]:
    """Return the run state line and the prompt line."""
    t = session.run_time()
    lines: list[tuple[str, str | None]] = []
    if not session.started:
        lines.append(('WAITING: press Enter to start the run', 'reverse'))
    elif session.ended:
        ev = session.end_event
        s = ev.summary
        style = 'alert' if s.outcome == 'terminated' else 'reverse'
        lines.append((f'RUN ENDED: {s.outcome.upper()} ({ev.end_reason}) at {_mmss(t)}', style))
    else:
        lines.append((f'RUNNING  elapsed {_mmss(t)} of {_mmss(session.meta.planned_duration_s)}'
                      f'   minute {session.current_minute()}', 'bold'))
    nxt = session.time_to_next_prompt()
    if session.running:
        if session.in_window():
            k = session.current_minute()
            left = session.prompt_times[k] + session.settings.window_s - t
            lines.append((f'>>> PROMPT {k}: ASK FOR MISC NOW ({left:4.1f} s left) <<<',
                          'reverse'))
        else:
            lines.append((f'next prompt in {nxt:4.0f} s' if nxt is not None else
                          'no further prompt (final window closed)', None))
    else:
        lines.append(('', None))
    return lines


def _rating_lines(session: MiscSession, width: int) -> list[tuple[str, str | None]]:
    """Return the last rating, the counts and the per-minute series (or the stop question)."""
    t = session.run_time()
    r = session.last_rating
    lines: list[tuple[str, str | None]] = []
    if r is None:
        lines.append(('last MISC   --   (no rating yet)', 'bold'))
    else:
        ago = (t - r.t_s) if t is not None else 0.0
        lines.append((f'last MISC   {r.value:2d}   at {_mmss(r.t_s)} ({ago:.0f} s ago, '
                      f'{r.channel})', 'bold'))
    lines.append((f'NDRT count  {session.ndrt_count:2d}', 'bold'))
    lines.append((f'ratings {len(session.ratings)}   prompts {len(session.prompt_times)}   '
                  f'stop level {session.settings.stop_level}', None))
    if session.stop_armed:
        lines.append(('STOP? press s again to stop the run', 'alert'))
    elif session.ended and session.end_event is not None:
        s = session.end_event.summary
        lines.append((f'MISC_max {s.misc_max if s.misc_max is not None else "-"}   time to '
                      f'MISC_max {_mmss(s.time_to_misc_max_s)}   NDRT {s.ndrt_count}', 'bold'))
        series = ' '.join('-' if m.value is None else str(m.value)
                          for m in session.end_event.series)
        lines.append((f'per minute: {series}'[:width], None))
    elif session.running and session.prompt_times:
        lines.append((f'per minute so far: {_series_so_far(session)}'[:width], None))
    else:
        lines.append(('', None))
    return lines


def _series_so_far(session: MiscSession) -> str:
    """Return the per-minute values of the prompts issued so far ('-' = missing)."""
    t = session.run_time()
    series = rules.minute_series(session.ratings, t, session.series_config,
                                 session.prompt_times)
    return ' '.join('-' if m.value is None else str(m.value) for m in series
                    if m.source != rules.SOURCE_FILLED and m.prompt_time_s <= t)


class TerminalUI:
    """A cbreak-mode terminal: timestamped key reader thread plus full-screen redraw.

    :param in_fd: terminal to read keys from.
    :param out_fd: terminal to draw on.
    :raises OSError: ``in_fd`` is not a terminal.
    """

    def __init__(self, in_fd: int, out_fd: int) -> None:
        if not os.isatty(in_fd):
            raise OSError(f'ui: file descriptor {in_fd} is not a terminal (set ui.mode off)')
        self.in_fd = in_fd
        self.out_fd = out_fd
        self._saved = termios.tcgetattr(in_fd)
        tty.setcbreak(in_fd)
        self.keys: queue.Queue[tuple[str, float]] = queue.Queue()
        self._stop = threading.Event()
        self._write('\x1b[?1049h\x1b[?25l\x1b[2J')
        self._thread = threading.Thread(target=self._read_loop, name='misc-keys', daemon=True)
        self._thread.start()

    def _write(self, text: str) -> None:
        data = text.encode('utf-8', 'replace')
        while data:
            try:
                n = os.write(self.out_fd, data)
            except InterruptedError:
                continue
            except OSError:
                return
            data = data[n:]

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.in_fd], [], [], 0.1)
                if not ready:
                    continue
                data = os.read(self.in_fd, 64)
            except (OSError, ValueError):
                return
            t = time.monotonic()
            if not data:
                return
            for key in split_keys(data.decode('utf-8', 'replace')):
                self.keys.put((key, t))

    def drain(self) -> Iterator[tuple[str, float]]:
        """Yield the keys read since the last call, with their monotonic read times."""
        while True:
            try:
                yield self.keys.get_nowait()
            except queue.Empty:
                return

    def draw(self, lines: list[tuple[str, str | None]]) -> None:
        """Redraw the whole screen."""
        out = ['\x1b[H']
        for text, style in lines:
            out.append(f'{STYLES.get(style, "")}{text}{_RESET}\x1b[K\r\n')
        out.append('\x1b[J')
        self._write(''.join(out))

    def bell(self) -> None:
        """Ring the terminal bell."""
        self._write('\a')

    def close(self) -> None:
        """Stop the reader, restore the terminal (safe to call twice)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._write('\x1b[?25h\x1b[?1049l')
        try:
            termios.tcsetattr(self.in_fd, termios.TCSADRAIN, self._saved)
        except termios.error:
            pass


def split_keys(text: str) -> list[str]:
    """Split terminal input into keys; an escape sequence (arrow key, F-key) is one key."""
    keys: list[str] = []
    i = 0
    while i < len(text):
        ch = text[i]
        if ch == '\x1b':
            j = i + 1
            if j < len(text) and text[j] in '[O':
                j += 1
                while j < len(text) and not (text[j].isalpha() or text[j] == '~'):
                    j += 1
                j += 1
            keys.append(text[i:min(j, len(text))])
            i = j
        else:
            keys.append(ch)
            i += 1
    return keys
