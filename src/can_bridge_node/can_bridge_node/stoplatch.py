"""The bridge's stop latch: a stop request, once latched, holds until the operator re-arms.

A latched stop is sent in every command frame (``StopRequest``, ``StopReason``), with the
engage request withdrawn and streaming stopped (:class:`~can_bridge_node.bridge.BridgeCore`
asks :attr:`StopLatch.reason`).  The normal end of the plan (``plan_end``) is latched too, but
any other reason may still replace it; nothing else replaces a latched stop.  Only
:meth:`StopLatch.clear` (``BridgeCore.rearm``, the operator's ``can_bridge/rearm``) ends it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from road2track_core import EventLevel

#: StopReason values of the R2T_Command frame
STOP_REASONS = {'none': 0, 'abort': 1, 'plan_lost': 2, 'bus_lost': 3, 'safety_limit': 4,
                'operator': 5, 'plan_end': 6}


class StopLatch:
    """The latched stop request (module docstring).

    :param counts: the bridge's counters (``stops_latched`` is counted here).
    :param on_event: ``(EventLevel, text)`` for every stop latched or cleared.
    :param on_stop: ``(reason, text)`` for a stop latched with ``echo`` (the node publishes it
        as an ``abort``).
    """

    def __init__(self, counts: Counter[str], on_event: Callable[[EventLevel, str], None],
                 on_stop: Callable[[str, str], None]) -> None:
        self.counts = counts
        self.on_event = on_event
        self.on_stop = on_stop
        #: the latched reason (a key of :data:`STOP_REASONS`; ``'none'``: no stop)
        self.reason = 'none'
        #: what happened, for the operator
        self.text = ''

    @property
    def open(self) -> bool:
        """True when a stop may be latched now (none yet, or only the plan's end)."""
        return self.reason in ('none', 'plan_end')

    def latch(self, reason: str, text: str, echo: bool = True) -> bool:
        """Latch ``reason`` unless a stop other than ``plan_end`` is latched already.

        :returns: True if it was latched.
        """
        if not self.open:
            return False
        if reason not in STOP_REASONS or reason == 'none':
            known = [k for k in STOP_REASONS if k != 'none']
            raise ValueError(f'stop reason {reason!r}: expected one of {known}')
        self.reason, self.text = reason, text
        self.counts['stops_latched'] += 1
        self.on_event(EventLevel.INFO if reason == 'plan_end' else EventLevel.ERROR,
                      f'stop request latched ({reason}): {text}')
        if echo:
            self.on_stop(reason, text)
        return True

    def clear(self) -> str:
        """Clear the latch (operator action); return the reason that was latched."""
        old = self.reason
        self.reason, self.text = 'none', ''
        return old
