"""The experimenter's keyboard in a MISC session: key map, bounces, chords, stop confirmation.

No rclpy.

A key press is handled by :class:`Keyboard`, a part of the session
(:class:`misc_logger_node.session.MiscSession`): the same key again within ``debounce_s`` is a
key bounce (ignored); two different keys within ``chord_s`` are "two keys at once" (both
refused). A rating key is taken ``chord_s`` after it was pressed, time-stamped at the press;
the stop key stops the run when pressed twice within ``stop_confirm_s``.
"""

from dataclasses import dataclass
import math
from typing import Any, Protocol

from road2track_core import AbortSource, EventLevel

#: The keyboard's input channel (``MiscRating.header.frame_id``).
CHANNEL_KEYBOARD = 'keyboard'
#: The abort source of the stop key (``AbortSource.key``).
ABORT_STOP_KEY = AbortSource.STOP_KEY.key

#: Keyboard map: keys 0-9 are MISC 0-9.
KEY_TEN = 't'             # MISC 10
KEYS_NDRT = ('n', ' ')    # one NDRT event
KEY_STOP = 's'            # stop the run (press twice)
KEYS_START = ('\r', '\n')  # start the run (when it does not start by itself)
KEY_HELP = '0-9 = MISC 0-9, t = MISC 10, n/space = NDRT event, s s = stop the run'


class KeyboardHost(Protocol):
    """What the keyboard needs of its session (:class:`misc_logger_node.session.MiscSession`)."""

    settings: Any
    started: bool
    running: bool
    start_mono: float | None

    def start(self) -> Any:
        """Start the run."""

    def stop(self, source: str, reason: str) -> bool:
        """End the run with an abort."""

    def not_running_reason(self) -> str:
        """Why input is not taken now."""

    def check_clocks(self) -> None:
        """Report clock trouble."""

    def now_mono(self) -> float:
        """Monotonic time now [s]."""

    def quiet_notice(self, level: EventLevel, text: str) -> Any:
        """Emit a notice without looking at the clocks again."""

    def take_rating(self, value: int, channel: str, t_mono: float) -> tuple[bool, str]:
        """Log a rating pressed at ``t_mono``."""

    def count_ndrt(self, channel: str) -> bool:
        """Count one NDRT event."""


@dataclass
class _PendingKey:
    key: str
    value: int | None     # None = NDRT
    t_mono: float


class Keyboard:
    """The keyboard state of one session: the held key, the last key, a burst, the stop key.

    The key held for the chord window, the last key (bounces), a refused burst of keys, and
    until when the stop key is armed.

    :param session: the session the keys go to.
    """

    def __init__(self, session: KeyboardHost) -> None:
        self._session = session
        self.pending: _PendingKey | None = None
        self._burst_until = -math.inf           # keys before this are part of a refused chord
        self._last_key: tuple[str, float] | None = None
        self._stop_armed_until = -math.inf

    def stop_armed(self, now: float) -> bool:
        """True if a second press of the stop key at ``now`` would stop the run."""
        return now <= self._stop_armed_until

    def key(self, ch: str, at: float | None = None) -> None:
        """Handle one key press of the experimenter's keyboard.

        :param ch: the key (one character).
        :param at: when it was pressed, on this session's monotonic clock (default: now); a
            reader thread passes the time it read the key, so a late drain is not a chord.
        """
        s = self._session
        s.check_clocks()
        now = s.now_mono()
        if at is not None:
            now = min(now, max(at, s.start_mono if s.start_mono is not None else at))
        if not s.started and ch in KEYS_START:
            s.start()
            return
        if ch == KEY_STOP or ch == KEY_STOP.upper():
            self._stop_key(now)
            return
        if ch.isdigit() and len(ch) == 1:
            value: int | None = int(ch)
        elif ch in (KEY_TEN, KEY_TEN.upper()):
            value = 10
        elif ch in KEYS_NDRT:
            value = None
        else:
            s.quiet_notice(EventLevel.WARNING, f'key {ch!r} is not a command ({KEY_HELP})')
            return
        key = 'n' if value is None else ch.lower()
        if self._refused_key(ch, key, value, now):
            return
        self._take_key(ch, key, value, now)

    def _refused_key(self, ch: str, key: str, value: int | None, now: float) -> bool:
        """Return True (with a notice) if a key is refused: no run, or a bounce."""
        s = self._session
        if not s.running:
            what = 'NDRT event' if value is None else f'MISC {value}'
            s.quiet_notice(EventLevel.ERROR, f'{what} from keyboard not '
                                  f'{"counted" if value is None else "logged"}: '
                                  f'{s.not_running_reason()}')
            return True
        last = self._last_key
        self._last_key = (key, now)
        if last is not None and last[0] == key and now - last[1] < s.settings.debounce_s:
            s.quiet_notice(EventLevel.WARNING, f'key {ch!r} ignored: pressed again after '
                                    f'{(now - last[1]) * 1e3:.0f} ms (key bounce)')
            return True
        return False

    def _take_key(self, ch: str, key: str, value: int | None, now: float) -> None:
        """Hold a key for the chord window (two keys at once are refused), then commit it."""
        s = self._session
        if self.pending is not None and now - self.pending.t_mono < s.settings.chord_s:
            first = self.pending.key
            self.pending = None
            self._burst_until = now + s.settings.chord_s
            s.quiet_notice(EventLevel.ERROR, f'two keys at once ({first!r} and {ch!r}): neither '
                         'taken, enter the rating again')
            return
        if now < self._burst_until:
            self._burst_until = now + s.settings.chord_s
            s.quiet_notice(EventLevel.ERROR, f'key {ch!r} refused: part of several keys at once')
            return
        if self.pending is not None:
            self.commit_pending()
        self.pending = _PendingKey(key, value, now)
        if s.settings.chord_s == 0:
            self.commit_pending()

    def commit_pending(self) -> None:
        """Take the key held for the chord window (a rating or an NDRT event), if any."""
        s = self._session
        p, self.pending = self.pending, None
        if p is None:
            return
        if p.value is None:
            s.count_ndrt(CHANNEL_KEYBOARD)
        else:
            s.take_rating(p.value, CHANNEL_KEYBOARD, p.t_mono)

    def _stop_key(self, now: float) -> None:
        s = self._session
        if not s.running:
            s.quiet_notice(EventLevel.WARNING, f'stop key ignored: {s.not_running_reason()}')
            return
        if self.pending is not None:
            self.commit_pending()
            if not s.running:
                return
        if s.settings.stop_confirm_s <= 0 or now <= self._stop_armed_until:
            if self._last_key is not None and self._last_key[0] == KEY_STOP and \
                    now - self._last_key[1] < s.settings.debounce_s:
                s.quiet_notice(EventLevel.WARNING, 'stop key pressed again within '
                                        f'{s.settings.debounce_s * 1e3:.0f} ms (key bounce); '
                                        'press it once more to stop')
                self._last_key = (KEY_STOP, now)
                return
            self._stop_armed_until = -math.inf
            s.stop(ABORT_STOP_KEY, 'stop key: participant asked to stop')
            return
        self._stop_armed_until = now + s.settings.stop_confirm_s
        self._last_key = (KEY_STOP, now)
        s.quiet_notice(EventLevel.INFO, f'press s again within {s.settings.stop_confirm_s:.0f} s '
                             'to STOP the run')
