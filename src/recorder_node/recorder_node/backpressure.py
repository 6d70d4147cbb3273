"""Back-pressure reports of the recorder's write queue (no rclpy)."""

from __future__ import annotations

from collections.abc import Callable
import time

from road2track_core import EventLevel


class QueueWatch:
    """Reports a growing write queue once, its end once, and dropped messages once a second.

    :param warn_messages: queue length that starts a back-pressure report.
    :param max_messages: queue length beyond which messages are dropped.
    :param on_event: ``on_event(level, text)``.
    """

    def __init__(self, warn_messages: int, max_messages: int,
                 on_event: Callable[[str, str], None]) -> None:
        self.warn_messages = warn_messages
        self.max_messages = max_messages
        self._on_event = on_event
        self._warned = False
        self._reported_full = 0
        self._reported_full_at = 0.0

    def check(self, queued: int, dropped_full: int) -> None:
        """Report what changed: ``queued`` messages wait, ``dropped_full`` dropped so far."""
        if queued >= self.warn_messages and not self._warned:
            self._warned = True
            self._on_event(EventLevel.WARNING, f'back-pressure: {queued} messages wait to be '
                           f'written (limit {self.max_messages}; beyond it messages are '
                           'dropped)')
        elif self._warned and queued < self.warn_messages // 2:
            self._warned = False
            self._on_event(EventLevel.INFO, f'back-pressure over: {queued} messages wait')
        now = time.monotonic()
        if dropped_full != self._reported_full and now - self._reported_full_at >= 1.0:
            self._reported_full = dropped_full
            self._reported_full_at = now
            self._on_event(EventLevel.ERROR, f'{dropped_full} messages dropped so far: the '
                           f'write queue was full ({self.max_messages})')
