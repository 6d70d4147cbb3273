"""The MISC logging session: prompts, ratings, NDRT counts and the stop rule (no rclpy).

:class:`MiscSession` is a state machine driven by an injectable :class:`Clock`; the node feeds it
key presses, keypad ratings and service calls and calls :meth:`MiscSession.tick` a few times a
second, and turns the :class:`Event` objects it emits into messages, files and screen lines. Tests
drive it with a :class:`FakeClock` and run an hour-long session in milliseconds.

Rules (see also :mod:`motion_sickness.misc` for the per-minute series):

* The run starts with prompt 0; prompt k is due ``k * period_s`` after the start on the
  **monotonic** clock, so a wall-clock jump (NTP, daylight saving, manual set) never moves a
  prompt. Jumps are reported as notices; message stamps follow the wall clock.
* A rating within ``window_s`` after the latest prompt answers it (role ``prompt``); any other
  rating is a self-report (role ``self_report``). Both are kept; the series decides.
* A rating >= ``stop_level`` ends the run (abort, source ``misc``); so does the stop key
  (pressed twice within ``stop_confirm_s``, source ``stop_key``) and an abort from elsewhere.
* After the last planned prompt's window closes the run is complete.
* Keyboard (:mod:`misc_logger_node.keyboard`): the same key again within ``debounce_s`` is a
  key bounce (ignored); two different keys within ``chord_s`` are "two keys at once" (both
  refused). A rating key is taken ``chord_s`` after it was pressed, time-stamped at the press.
* Clocks (:mod:`misc_logger_node.clocks`): the sources, and the watch that reports jumps.
* Nothing is refused or ignored without a ``notice`` event saying what and why.
"""

import bisect
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
import datetime as _dt
import re
from typing import Any

from misc_logger_node.clocks import Clock, ClockWatch, FakeClock, NodeClock, SystemClock
from misc_logger_node.errors import ConfigError, Error
from misc_logger_node.keyboard import (
    ABORT_STOP_KEY,
    CHANNEL_KEYBOARD,
    KEY_HELP,
    KEY_STOP,
    KEY_TEN,
    KEYS_NDRT,
    KEYS_START,
    Keyboard,
)
from motion_sickness import misc as rules
from road2track_core import SESSION_CONDITIONS, AbortSource, EventLevel, Param, check_fields

__all__ = [
    'ABORT_MISC', 'ABORT_STOP_KEY', 'CHANNELS', 'CHANNEL_KEYBOARD', 'CHANNEL_KEYPAD',
    'CHANNEL_SERVICE', 'DEFAULT_CONDITIONS', 'DEFAULT_PARTICIPANT_PATTERN', 'KEYS_NDRT',
    'KEYS_START', 'KEY_HELP', 'KEY_STOP', 'KEY_TEN', 'LOGGER_PARAMS', 'ROLE_PROMPT',
    'ROLE_SELF_REPORT', 'SESSION_PARAMS',
    'Clock', 'ConfigError', 'Error', 'Event', 'FakeClock', 'LoggerSettings', 'MiscSession',
    'NodeClock', 'SessionMeta', 'Sink', 'SystemClock',
]

#: Input channels (``MiscRating.header.frame_id`` of the published ratings).
CHANNEL_KEYPAD = 'keypad'
CHANNEL_SERVICE = 'service'
CHANNELS = (CHANNEL_KEYBOARD, CHANNEL_KEYPAD, CHANNEL_SERVICE)

#: Roles of an accepted rating.
ROLE_PROMPT = 'prompt'
ROLE_SELF_REPORT = 'self_report'

#: Abort sources as the session writes them (``AbortSource.key``; the stop key's is the
#: keyboard's).
ABORT_MISC = AbortSource.MISC.key

DEFAULT_PARTICIPANT_PATTERN = r'^P\d{2,3}$'
DEFAULT_CONDITIONS = tuple(str(c) for c in SESSION_CONDITIONS)
_RUN_ID_RE = re.compile(r'^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$')

#: The logger node's ``session.*`` parameters: the one place of their names, defaults, ranges
#: and descriptions (the node declares them, :class:`SessionMeta` checks the rows with a
#: ``field``).
SESSION_PARAMS = (
    Param('session.participant_id', '', 'Participant id, e.g. P07 (required; must match '
          'session.participant_id_pattern).', read_only=True),
    Param('session.participant_id_pattern', DEFAULT_PARTICIPANT_PATTERN,
          'Regular expression the participant id must match in full.', read_only=True),
    Param('session.condition', '', 'Condition of this run (required), one of '
          'session.conditions, e.g. on-road or test-track.', read_only=True),
    Param('session.conditions', list(DEFAULT_CONDITIONS), 'Allowed conditions.',
          read_only=True),
    Param('session.session_number', 1, 'Session number of this participant (1, 2, ...).',
          read_only=True, min_value=1, max_value=1000, field='session_number'),
    Param('session.planned_duration_s', 1500.0, 'Planned ride length [s]; prompts run to it '
          'and the series is filled to it.', read_only=True, min_value=1.0, max_value=86400.0,
          field='planned_duration_s'),
    Param('session.run_id', '', 'Run id (file-name safe); empty = '
          '<participant>-s<session>-<condition>-<UTC start>.', read_only=True),
)

#: The logger node's input and clock parameters: :class:`LoggerSettings` checks them (their
#: defaults are the dataclass's: ``test_session.py`` checks it). ``prompt.period_s``,
#: ``prompt.window_s`` and ``stop.level`` are :data:`motion_sickness.misc.SERIES_PARAMS`.
LOGGER_PARAMS = (
    Param('stop.confirm_s', 3.0, 'The stop key must be pressed again within this time [s]; '
          '0 = a single press stops.', read_only=True, min_value=0.0, max_value=30.0,
          field='stop_confirm_s'),
    Param('input.debounce_s', 0.25, 'The same key (or keypad value) again within this time is '
          'a bounce and ignored [s].', read_only=True, min_value=0.0, max_value=5.0,
          field='debounce_s'),
    Param('input.chord_s', 0.08, 'Two different keys within this time are refused as two keys '
          'at once [s] (< input.debounce_s).', read_only=True, min_value=0.0, max_value=1.0,
          field='chord_s'),
    Param('clock.jump_threshold_s', 1.0, 'Report a wall-clock step larger than this [s].',
          read_only=True, min_value=0.0, max_value=3600.0, field='clock_jump_threshold_s'),
    Param('clock.stall_threshold_s', 2.0, 'Report ticks further apart than this [s].',
          read_only=True, min_value=0.1, max_value=3600.0, field='stall_threshold_s'),
)


@dataclass(frozen=True)
class SessionMeta:
    """Session metadata stamped into every message and output.

    :param participant_id: e.g. ``P07``; must match ``participant_id_pattern``.
    :param condition: e.g. ``on-road`` or ``test-track``; must be one of ``conditions``.
    :param session_number: 1, 2, ... (the paper had two sessions per participant).
    :param planned_duration_s: planned ride length [s].
    :param run_id: unique name of the run (file-name safe); ``''`` makes one from the others
        and the start time.
    :param participant_id_pattern: regular expression the participant id must match in full.
    :param conditions: allowed conditions.
    """

    participant_id: str
    condition: str
    session_number: int
    planned_duration_s: float
    run_id: str = ''
    participant_id_pattern: str = DEFAULT_PARTICIPANT_PATTERN
    conditions: tuple[str, ...] = DEFAULT_CONDITIONS

    def __post_init__(self) -> None:
        try:
            pattern = re.compile(self.participant_id_pattern)
        except re.error as e:
            raise ConfigError(f'participant_id_pattern {self.participant_id_pattern!r} is not a '
                              f'regular expression: {e}') from e
        if not isinstance(self.participant_id, str) or not pattern.fullmatch(self.participant_id):
            raise ConfigError(f'participant id: expected the format {self.participant_id_pattern}'
                              f' (e.g. P07), got {self.participant_id!r}')
        object.__setattr__(self, 'conditions', tuple(self.conditions))
        if self.condition not in self.conditions:
            raise ConfigError(f'condition: expected one of {list(self.conditions)}, '
                              f'got {self.condition!r}')
        check_fields(self, SESSION_PARAMS, ConfigError)  # session_number, planned_duration_s
        object.__setattr__(self, 'planned_duration_s', float(self.planned_duration_s))
        if self.run_id and not _RUN_ID_RE.match(self.run_id):
            raise ConfigError(f'run id: expected letters, digits, ".", "_" or "-" (a file name), '
                              f'got {self.run_id!r}')

    def with_run_id(self, wall_time_s: float) -> 'SessionMeta':
        """Return a copy with ``run_id`` set (``<pid>-s<n>-<condition>-<UTC start>``)."""
        if self.run_id:
            return self
        stamp = _dt.datetime.fromtimestamp(wall_time_s, _dt.UTC).strftime('%Y%m%dT%H%M%SZ')
        cond = re.sub(r'[^A-Za-z0-9.-]+', '-', self.condition)
        rid = f'{self.participant_id}-s{self.session_number}-{cond}-{stamp}'
        return SessionMeta(self.participant_id, self.condition, self.session_number,
                           self.planned_duration_s, rid, self.participant_id_pattern,
                           self.conditions)

    def to_dict(self) -> dict[str, Any]:
        """Return the fields of ``SessionInfo`` (participant, condition, number, duration, id)."""
        return {'participant_id': self.participant_id, 'condition': self.condition,
                'session_number': self.session_number,
                'planned_duration_s': self.planned_duration_s, 'run_id': self.run_id}


@dataclass(frozen=True)
class LoggerSettings:
    """Timing and input-handling settings of the session.

    :param period_s: time between prompts [s].
    :param window_s: a rating this soon after a prompt answers it [s].
    :param stop_level: a rating at or above it ends the run.
    :param debounce_s: the same key again within this time is a bounce [s].
    :param chord_s: two different keys within this time are "two keys at once" [s].
    :param stop_confirm_s: the stop key must be pressed again within this time [s]; 0 = once.
    :param clock_jump_threshold_s: a wall-clock step larger than this is reported [s].
    :param stall_threshold_s: ticks further apart than this are reported as a stall [s].
    """

    period_s: float = 60.0
    window_s: float = 20.0
    stop_level: int = 6
    debounce_s: float = 0.25
    chord_s: float = 0.08
    stop_confirm_s: float = 3.0
    clock_jump_threshold_s: float = 1.0
    stall_threshold_s: float = 2.0

    def __post_init__(self) -> None:
        check_fields(self, LOGGER_PARAMS, ConfigError)
        if self.chord_s >= self.debounce_s > 0:
            raise ConfigError(f'chord_s ({self.chord_s}) must be shorter than debounce_s '
                              f'({self.debounce_s})')
        try:
            rules.SeriesConfig(period_s=self.period_s, window_s=self.window_s,
                               planned_duration_s=0.0, stop_level=self.stop_level)
        except rules.MiscError as e:
            raise ConfigError(str(e)) from e

    def series_config(self, planned_duration_s: float) -> rules.SeriesConfig:
        """Return the :class:`motion_sickness.misc.SeriesConfig` for a planned duration."""
        return rules.SeriesConfig(period_s=self.period_s, window_s=self.window_s,
                                  planned_duration_s=planned_duration_s,
                                  stop_level=self.stop_level)


@dataclass
class Event:
    """Something that happened in the session (one line of the event log).

    ``kind`` is one of ``start``, ``prompt``, ``rating``, ``ndrt``, ``abort``,
    ``external_abort``, ``end``, ``notice``. The other fields are set where they apply.
    """

    kind: str
    run_time_s: float | None
    wall_time_s: float
    text: str = ''
    level: EventLevel | None = None   # notice: info / warning / error
    value: int | None = None          # rating
    role: str | None = None           # rating: prompt / self_report
    channel: str | None = None        # rating, ndrt: keyboard / keypad / service
    minute: int | None = None         # rating, prompt
    count: int | None = None          # ndrt: total so far
    source: str | None = None         # abort: misc / stop_key; external_abort: sender
    late_s: float | None = None       # prompt: how late it was issued
    window_s: float | None = None     # prompt
    end_reason: str | None = None     # end
    series: list[rules.MinuteValue] | None = field(default=None, repr=False)
    summary: rules.MiscSummary | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the set fields as a JSON-ready dict."""
        d = {}
        for k, v in asdict(self).items():
            if v is None or (k == 'text' and v == ''):
                continue
            d[k] = v
        if self.summary is not None:
            d['summary'] = self.summary.to_dict()
        return d


Sink = Callable[[Event], None]


class MiscSession:
    """One run of the MISC protocol.

    :param meta: session metadata (a run id is made at :meth:`start` if empty).
    :param settings: timing and input handling.
    :param clock: the time source (default: the system clocks).
    :param sinks: called with every :class:`Event`, in order.
    """

    def __init__(self, meta: SessionMeta, settings: LoggerSettings | None = None,
                 clock: Clock | None = None, sinks: list[Sink] | None = None) -> None:
        self.meta = meta
        self.settings = settings or LoggerSettings()
        self.series_config = self.settings.series_config(meta.planned_duration_s)
        self.clock = clock or SystemClock()
        self.sinks: list[Sink] = list(sinks or [])
        self.ratings: list[rules.Rating] = []
        self.prompt_times: list[float] = []
        self.ndrt_count = 0
        self.last_rating: rules.Rating | None = None
        self.end_event: Event | None = None
        self.notices: list[Event] = []
        self._t0_mono: float | None = None
        self._clocks = ClockWatch(self.clock, self.settings.clock_jump_threshold_s,
                                  self.settings.stall_threshold_s, self.quiet_notice)
        self._keys = Keyboard(self)
        self._last_keypad: tuple[int, float] | None = None

    # -- state -----------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        """True once :meth:`start` ran."""
        return self._t0_mono is not None

    @property
    def running(self) -> bool:
        """True between :meth:`start` and the end of the run."""
        return self.started and self.end_event is None

    @property
    def ended(self) -> bool:
        """True once the run has ended (completed, terminated or shut down)."""
        return self.end_event is not None

    def run_time(self) -> float | None:
        """Return the run time now [s], ``None`` before the start, frozen at the end."""
        if self._t0_mono is None:
            return None
        if self.end_event is not None:
            return self.end_event.run_time_s
        return self.now_mono() - self._t0_mono

    @property
    def next_prompt_index(self) -> int:
        """Index of the next prompt to issue."""
        return len(self.prompt_times)

    def time_to_next_prompt(self) -> float | None:
        """Return seconds until the next prompt, ``None`` if no further prompt is planned."""
        t = self.run_time()
        if t is None or not self.running or self.next_prompt_index > self._last_prompt_index():
            return None
        return max(0.0, self.next_prompt_index * self.settings.period_s - t)

    def current_minute(self) -> int | None:
        """Return the index of the latest prompt issued (``None`` before the start)."""
        return len(self.prompt_times) - 1 if self.prompt_times else None

    def in_window(self) -> bool:
        """True while the latest prompt can still be answered."""
        t = self.run_time()
        return (t is not None and bool(self.prompt_times)
                and t <= self.prompt_times[-1] + self.settings.window_s)

    @property
    def stop_armed(self) -> bool:
        """True while a second press of the stop key would stop the run."""
        return self.running and self._keys.stop_armed(self.now_mono())

    # -- time ------------------------------------------------------------------------------
    def now_mono(self) -> float:
        """Return the session's monotonic time now [s] (never goes back; :class:`ClockWatch`)."""
        return self._clocks.mono()

    def check_clocks(self) -> None:
        """Report a wall-clock step or a stall (ticks too far apart) as a notice."""
        self._clocks.check(lambda: self.running)

    @property
    def start_mono(self) -> float | None:
        """The monotonic time of the start [s] (None before it)."""
        return self._t0_mono

    def _emit(self, event: Event) -> Event:
        for sink in self.sinks:
            sink(event)
        return event

    def _event(self, kind: str, **kw: Any) -> Event:
        return Event(kind=kind, run_time_s=self.run_time(), wall_time_s=self.clock.time(), **kw)

    def notice(self, level: EventLevel, text: str) -> Event:
        """Emit a ``notice`` (``info``/``warning``/``error``) from outside, e.g. the node."""
        return self._notice(level, text)

    def quiet_notice(self, level: EventLevel, text: str) -> Event:
        """Emit a ``notice`` without looking at the clocks first (the session's parts)."""
        return self._notice(level, text, check=False)

    def _notice(self, level: EventLevel, text: str, check: bool = True) -> Event:
        if check:
            self.check_clocks()
        ev = self._event('notice', level=level, text=text)
        self.notices.append(ev)
        del self.notices[:-50]
        return self._emit(ev)

    def _last_prompt_index(self) -> int:
        return self.series_config.planned_minutes

    def _end_time(self) -> float:
        """Run time at which a run that is not aborted completes."""
        last_prompt = self._last_prompt_index() * self.settings.period_s
        return max(self.meta.planned_duration_s, last_prompt + self.settings.window_s)

    # -- run control -----------------------------------------------------------------------
    def start(self) -> Event:
        """Start the run now: make the run id, emit ``start`` and prompt 0.

        :raises Error: the run was started before.
        """
        if self.started:
            raise Error('start: the run has already been started')
        self.check_clocks()
        self.meta = self.meta.with_run_id(self.clock.time())
        self._t0_mono = self.now_mono()
        ev = self._emit(self._event('start', text=f'run {self.meta.run_id} started'))
        self.tick()
        return ev

    def tick(self) -> None:
        """Advance the session: take pending keys, issue due prompts, complete the run."""
        if not self.running:
            return
        self.check_clocks()
        if self._keys.pending is not None and self.now_mono() - self._keys.pending.t_mono >= \
                self.settings.chord_s:
            self._keys.commit_pending()
        if not self.running:
            return
        t = self.run_time()
        due = []
        while (self.next_prompt_index + len(due) <= self._last_prompt_index()
               and (self.next_prompt_index + len(due)) * self.settings.period_s <= t + 1e-9):
            due.append(self.next_prompt_index + len(due))
        for k in due:
            late = t - k * self.settings.period_s
            self.prompt_times.append(t)
            text = f'prompt {k}: beep, ask for the MISC rating'
            if late > self.settings.stall_threshold_s:
                text += f' (issued {late:.1f} s late)'
                self._notice(EventLevel.WARNING,
                             f'prompt {k} was due at {k * self.settings.period_s:.0f} s '
                             f'and is issued {late:.1f} s late', check=False)
            self._emit(self._event('prompt', minute=k, late_s=late,
                                   window_s=self.settings.window_s, text=text))
        if t >= self._end_time():
            self._end(rules.END_PLANNED_DURATION, 'planned duration reached')

    def stop(self, source: str = ABORT_STOP_KEY,
             reason: str = 'participant asked to stop') -> bool:
        """End the run now with an abort (the stop key, or an operator request).

        :returns: True if the run was running.
        """
        if not self.running:
            self._notice(EventLevel.WARNING, f'stop ({reason}) ignored: '
                         f'{self.not_running_reason()}')
            return False
        self.check_clocks()
        self._emit(self._event('abort', source=source, text=reason))
        self._end(rules.END_STOP_KEY if source == ABORT_STOP_KEY else rules.END_ABORT, reason)
        return True

    def external_abort(self, sender: str, reason: str,
                       end_reason: str = rules.END_ABORT) -> bool:
        """End the run because another node published an abort (not re-published).

        :param sender: who sent it (for the messages).
        :param reason: its reason text.
        :param end_reason: ``END_ABORT``, or ``END_STOP_KEY`` for a stop button elsewhere
            (e.g. on the CAN keypad).
        :returns: True if the run was running.
        """
        if not self.running:
            self._notice(EventLevel.INFO, f'abort from {sender} ({reason}) while '
                                 f'{self.not_running_reason()}')
            return False
        self.check_clocks()
        rules.outcome_of(end_reason)
        self._emit(self._event('external_abort', source=sender, text=reason))
        self._end(end_reason, f'abort from {sender}: {reason}')
        return True

    def shutdown(self) -> None:
        """End a running run because the logger is shutting down (outcome ``incomplete``)."""
        if self.running:
            self._end(rules.END_SHUTDOWN, 'logger shut down before the planned end')

    def _end(self, end_reason: str, text: str) -> None:
        if self._keys.pending is not None:
            # A key pressed before the end is still taken (it may itself end the run).
            self._keys.commit_pending()
            if self.end_event is not None:
                return
        t = self.run_time()
        series = rules.minute_series(self.ratings, t, self.series_config, self.prompt_times)
        summary = rules.summarize(self.ratings, series, t, end_reason, self.series_config,
                                  self.ndrt_count)
        ev = self._event('end', end_reason=end_reason, text=f'run ended: {text} '
                         f'({summary.outcome})', series=series, summary=summary)
        self.end_event = ev
        self._keys.pending = None
        self._emit(ev)

    def not_running_reason(self) -> str:
        """Why input is not taken now: the run has not started, or it has ended."""
        return 'the run has not started' if not self.started else 'the run has ended'

    # -- input -----------------------------------------------------------------------------
    def key(self, ch: str, at: float | None = None) -> None:
        """Handle one key press of the experimenter's keyboard (:class:`Keyboard`).

        :param ch: the key (one character).
        :param at: when it was pressed, on this session's monotonic clock (default: now); a
            reader thread passes the time it read the key, so a late drain is not a chord.
        """
        self._keys.key(ch, at)

    def submit(self, value: Any, channel: str = CHANNEL_SERVICE) -> tuple[bool, str]:
        """Enter a rating (keypad, service; the keyboard goes through :meth:`key`).

        :returns: ``(accepted, message)``; a refused rating has a notice with the message.
        """
        if channel not in CHANNELS:
            msg = f'rating {value!r} refused: unknown channel {channel!r} (expected {CHANNELS})'
            self._notice(EventLevel.ERROR, msg)
            return False, msg
        self.check_clocks()
        try:
            v = rules.check_misc_value(value)
        except rules.MiscError as e:
            msg = f'rating from {channel} refused: {e}'
            self._notice(EventLevel.ERROR, msg, check=False)
            return False, msg
        if channel == CHANNEL_KEYPAD:
            now = self.now_mono()
            last = self._last_keypad
            self._last_keypad = (v, now)
            if last is not None and last[0] == v and now - last[1] < self.settings.debounce_s:
                msg = (f'keypad MISC {v} ignored: same value {now - last[1]:.3f} s after the '
                       'previous one (bounce)')
                self._notice(EventLevel.WARNING, msg, check=False)
                return False, msg
        return self.take_rating(v, channel, self.now_mono())

    def take_rating(self, value: int, channel: str, t_mono: float) -> tuple[bool, str]:
        """Log MISC ``value`` from ``channel`` pressed at ``t_mono``; a prompt's answer or not."""
        if not self.running:
            msg = f'MISC {value} from {channel} not logged: {self.not_running_reason()}'
            self._notice(EventLevel.ERROR, msg, check=False)
            return False, msg
        t = max(0.0, t_mono - self._t0_mono)
        # The prompt at or before the press (a key pressed just before a prompt is not its
        # answer even if it is taken after the prompt was issued).
        k = bisect.bisect_right(self.prompt_times, t + 1e-9) - 1
        minute = k if k >= 0 else None
        role = ROLE_PROMPT if (k >= 0 and t <= self.prompt_times[k] + self.settings.window_s) \
            else ROLE_SELF_REPORT
        rating = rules.Rating(t, value, channel)
        self.ratings.append(rating)
        self.last_rating = rating
        what = f'answer to prompt {minute}' if role == ROLE_PROMPT else 'self-report'
        ev = Event(kind='rating', run_time_s=t, wall_time_s=self.clock.time(), value=value,
                   role=role, channel=channel, minute=minute,
                   text=f'MISC {value} ({what}, {channel})')
        self._emit(ev)
        if value >= self.settings.stop_level:
            reason = f'MISC {value} reached the stop level {self.settings.stop_level}'
            self._emit(self._event('abort', source=ABORT_MISC, text=reason))
            self._end(rules.END_STOP_LEVEL, reason)
        return True, ev.text

    def ndrt(self, channel: str = CHANNEL_SERVICE) -> bool:
        """Count one NDRT event (keyboard goes through :meth:`key`)."""
        self.check_clocks()
        return self.count_ndrt(channel)

    def count_ndrt(self, channel: str) -> bool:
        """Count one NDRT event from ``channel`` (no clock check; :meth:`ndrt` does one)."""
        if not self.running:
            self._notice(EventLevel.ERROR, f'NDRT event from {channel} not counted: '
                                  f'{self.not_running_reason()}', check=False)
            return False
        self.ndrt_count += 1
        self._emit(self._event('ndrt', count=self.ndrt_count, channel=channel,
                               text=f'NDRT event {self.ndrt_count}'))
        return True

