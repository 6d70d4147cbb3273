"""The bridge's bus link: open, reconnect, receive thread, supervision (no ROS).

:class:`BusLink` owns the CAN bus, as ros2_socketcan's ``socket_can_receiver`` owns its socket
apart from the node.  Its receive thread opens the bus and keeps it open (reconnecting with a
doubling backoff), decodes every frame with the :class:`~can_bridge_node.decoder.BusDecoder`,
hands vehicle states, keypad ratings and raw frames on, and supervises the message timeouts,
foreign senders and bus silence.  While streaming is on (:meth:`BusLink.set_stream`) the
thread also runs the bridge's streaming cycle (``LinkHooks.tick``) between frames and right
after a vehicle state, so no other thread runs Python at the bus rate and a state never waits
behind a cycle.  Without the thread (:meth:`BusLink.attach`, simulated time) the caller polls.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
import math
import threading
import time

import can

from can_bridge_node.decoder import BusDecoder, DecodedState, KeypadEvent
from can_bridge_node.mapping import VehicleMapping
from road2track_core import EventLevel
from road2track_core.can import BusSettings, TransportError, close_bus, open_bus

#: the receive thread supervises timeouts and the bus at least this often while frames
#: arrive (and after every vehicle state) [s]
SUPERVISE_S = 0.002
#: a streaming cycle due while frames keep arriving runs at most this late [s]
TICK_SLACK_S = 0.002
#: while vehicle states arrive (and no stop is latched) a due streaming cycle waits for the
#: next state, this long at most, and runs right after it: never while a state's frames are
#: on their way (a 50 Hz bus sends a state every 0.02 s; 1.5 periods cover its jitter) [s]
TICK_DEFER_S = 0.03


@dataclass(frozen=True)
class LinkHooks:
    """What the link hands on, and what it asks the bridge (all called from the link).

    :param state: ``(DecodedState)`` for every decoded vehicle state, first of all.
    :param keypad: ``(KeypadEvent)`` for every keypad rating.
    :param frame: ``(can.Message, is_rx)`` for every frame received or sent (None: not asked).
    :param event: ``(EventLevel, text)`` on every bus fault and reconnect.
    :param tick: ``(now)``: run a due streaming cycle.
    :param tick_failed: ``(exception)``: a streaming cycle raised (the thread goes on).
    :param supervise: ``(now)``: the bridge's own checks after the link's supervision.
    :param may_defer: whether a due cycle may wait for the next state (no stop latched).
    """

    state: Callable[[DecodedState], None]
    keypad: Callable[[KeypadEvent], None]
    frame: Callable[[can.Message, bool], None] | None
    event: Callable[[EventLevel, str], None]
    tick: Callable[[float], object]
    tick_failed: Callable[[Exception], None]
    supervise: Callable[[float], None]
    may_defer: Callable[[], bool]


class BusLink:
    """The CAN bus, its receive thread and its supervision (module docstring).

    :param bus: transport settings.
    :param decoder: the receive side (mapping, checks, timeouts).
    :param counts: the bridge's counters (``tx_frames``, ``tx_errors``, ``connects``,
        ``reconnects``, ``interface_down`` are counted here).
    :param hooks: see :class:`LinkHooks`.
    :param bus_silence_s: no frame at all for this long is reported as a silent bus [s].
    :param reconnect_min_s: first reconnect delay [s] (doubles up to ``reconnect_max_s``).
    :param reconnect_max_s: largest reconnect delay [s].
    """

    def __init__(self, bus: BusSettings, decoder: BusDecoder, counts: Counter[str],
                 hooks: LinkHooks, bus_silence_s: float = 0.25, reconnect_min_s: float = 0.1,
                 reconnect_max_s: float = 2.0) -> None:
        self.bus_settings = bus
        self.decoder = decoder
        self.mapping: VehicleMapping = decoder.mapping
        self.counts = counts
        self.hooks = hooks
        self.bus_silence_s = bus_silence_s
        self.reconnect_min_s, self.reconnect_max_s = reconnect_min_s, reconnect_max_s
        self._tx_lock = threading.Lock()
        self._bus: can.BusABC | None = None
        self._broken = False
        self._connected = False
        #: the last bus fault ('' while the bus works)
        self.bus_error = ''
        #: no frame for ``bus_silence_s`` at the last supervision
        self.silent = False
        self._stop_evt = threading.Event()
        self.thread: threading.Thread | None = None
        #: received raw frames waiting to be handed to ``hooks.frame`` (see :meth:`_flush_rx`)
        self._pending_rx: list[can.Message] = []
        #: the last vehicle state and its receive time (one tuple: read without a lock)
        self.latest: tuple[DecodedState | None, float] = (None, -math.inf)
        #: every frame sent, ``(can id, payload)``, when set to a list (tests, benchmarks)
        self.sent_log: list[tuple[int, bytes]] | None = None
        #: frame time stamp to state handed on, and the bridge's own share of it [s]
        self.latency: deque[float] = deque(maxlen=500)
        self.processing: deque[float] = deque(maxlen=500)
        #: streaming from the receive thread (see :meth:`set_stream`): tick period [s], next
        self._tick_period: float | None = None
        self._next_tick = -math.inf
        #: the last frame handled made a vehicle state
        self._after_state = False
        self._backoff = reconnect_min_s
        self._good_since_open = self._fresh_open = False

    # -- lifecycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the receive thread (it opens the bus and keeps it open)."""
        if self.thread is None:
            self.thread = threading.Thread(target=self._rx_loop, name='can-bridge-rx',
                                           daemon=True)
            self.thread.start()

    def close(self) -> None:
        """Stop the receive thread and close the bus (safe twice)."""
        self._stop_evt.set()
        if self.thread is not None:
            self.thread.join(3)
            self.thread = None
        with self._tx_lock:
            close_bus(self._bus)
            self._bus = None

    def attach(self, bus: can.BusABC) -> None:
        """Use an already open bus and drive reception with :meth:`poll` (no thread)."""
        with self._tx_lock:
            self._bus = bus
            self._broken = False
            self._connected = True
        self.counts['connects'] += 1

    def poll(self, now: float, max_frames: int = 100000) -> int:
        """Handle every frame waiting on an attached bus, then supervise; return how many."""
        n = 0
        while n < max_frames:
            msg = self._bus.recv(0.0)
            if msg is None:
                break
            self._handle(msg, now)
            n += 1
        self._flush_rx()
        self.supervise(now)
        return n

    @property
    def connected(self) -> bool:
        """True while the bus is open and working."""
        return self._connected and not self._broken

    def set_stream(self, period_s: float | None) -> None:
        """Run the streaming cycle from the receive thread every ``period_s`` (None: stop)."""
        if period_s is not None and self._tick_period is None:
            self._next_tick = time.monotonic()
        self._tick_period = period_s

    # -- receive thread ---------------------------------------------------------------------
    def _tick_if_due(self, now: float, slack: float = 0.0) -> None:
        """Tick when a streaming cycle is due (``slack`` s overdue at least)."""
        period = self._tick_period
        if period is None or now < self._next_tick + slack:
            return
        # the next cycle one period after this one's due time, never a burst to catch up
        self._next_tick = max(self._next_tick + period, now)
        try:
            self.hooks.tick(now)
        except Exception as e:  # noqa: BLE001 - the receive thread must keep supervising
            self.hooks.tick_failed(e)

    def _until_tick(self, limit: float, slack: float = 0.0) -> float:
        """Seconds to wait for a frame: ``limit``, or less when a streaming cycle is due."""
        if self._tick_period is None:
            return limit
        return min(limit, max(0.0, self._next_tick + slack - time.monotonic()))

    def _tick_defer(self, now: float) -> float:
        """How long a due cycle may wait for the next vehicle state (see TICK_DEFER_S)."""
        flowing = now - self.latest[1] < 2 * TICK_DEFER_S
        return TICK_DEFER_S if flowing and self.hooks.may_defer() else 0.0

    def _wait(self, seconds: float) -> None:
        """Wait ``seconds`` (or until :meth:`close`), ticking when cycles are due."""
        end = time.monotonic() + seconds
        while not self._stop_evt.is_set():
            now = time.monotonic()
            self._tick_if_due(now)
            if now >= end:
                return
            self._stop_evt.wait(self._until_tick(end - now))

    def _reopen(self) -> bool:
        """Close a broken bus and open it again; False (after the backoff wait) if it fails."""
        with self._tx_lock:
            close_bus(self._bus)
            self._bus = None
            self._connected = False
        try:
            bus = open_bus(self.bus_settings)
        except TransportError as e:
            self._set_bus_error(str(e))
            self.supervise(time.monotonic())
            self._back_off()
            return False
        with self._tx_lock:
            self._bus = bus
            self._broken = False
            self._connected = True
        self.decoder.reset_timeouts()
        self._good_since_open = False
        self._fresh_open = True
        return True

    def _back_off(self) -> None:
        self._wait(self._backoff)
        self._backoff = min(2 * self._backoff, self.reconnect_max_s)

    def _next_frame(self) -> can.Message | None:
        """The next received frame, or None after waiting 20 ms at most.

        Frames already waiting are handled first; the raw frames of can/rx are handed on, and a
        due streaming cycle runs, only when none is waiting: neither delays a vehicle state.
        While states arrive, a due cycle waits until a state was handled and no frame waits
        (:data:`TICK_DEFER_S` at most): frames that piled up, e.g. after the machine stalled,
        are all handled first.
        """
        msg = self._bus.recv(0.0)
        if msg is None:
            self._flush_rx()
            now = time.monotonic()
            # right after a state nothing of the next one is on its way: the cycle's moment
            defer = 0.0 if self._after_state else self._tick_defer(now)
            self._tick_if_due(now, defer)
            self._after_state = False
            msg = self._bus.recv(self._until_tick(0.02, self._tick_defer(now)))
        return msg

    def _interface_down(self, e: Exception) -> None:
        if not self._fresh_open or not self.bus_error:
            self.counts['interface_down'] += 1
        self._broken = True
        self._set_bus_error(f'interface down: {type(e).__name__}: {e}')
        if not self._good_since_open:
            self._back_off()

    def _opened_ok(self) -> None:
        """The (re)opened bus works (a socket on a down interface opens too)."""
        self._fresh_open = False
        self.counts['reconnects' if self.counts['connects'] else 'connects'] += 1
        if self.counts['reconnects']:
            self.hooks.event(EventLevel.INFO,
                             f'CAN bus {self.bus_settings.describe()} reconnected')
        self.bus_error = ''

    def _rx_loop(self) -> None:
        """The receive thread: (re)open the bus, handle every frame, supervise, stream."""
        self._backoff = self.reconnect_min_s
        self._good_since_open = self._fresh_open = False
        last_supervised = -math.inf
        while not self._stop_evt.is_set():
            if (self._bus is None or self._broken) and not self._reopen():
                continue
            try:
                msg = self._next_frame()
            except Exception as e:  # noqa: BLE001 - any backend failure means the bus is gone
                self._interface_down(e)
                continue
            if self._fresh_open:
                self._opened_ok()
            now = time.monotonic()
            state = False
            if msg is not None:
                if not self._good_since_open:
                    self._good_since_open = True
                    self._backoff = self.reconnect_min_s
                state = self._handle(msg, now)
                self._after_state = state
            # supervision after every vehicle state (the pose check), and otherwise at most
            # every SUPERVISE_S: every timeout and the bus silence are longer by far, and a
            # flood of frames no longer pays for it per frame
            if state or msg is None or now - last_supervised >= SUPERVISE_S:
                last_supervised = now
                self.supervise(now)
            # a flood leaves no gap between frames: then the cycle runs late by TICK_SLACK_S
            # (TICK_DEFER_S while states arrive) at most
            self._tick_if_due(now, max(TICK_SLACK_S, self._tick_defer(now)))

    def _set_bus_error(self, text: str) -> None:
        if text != self.bus_error:
            self.bus_error = text
            self.hooks.event(EventLevel.ERROR, f'CAN bus {self.bus_settings.describe()}: {text}')

    def _handle(self, msg: can.Message, now: float) -> bool:
        """Decode one received frame and hand its result on; True if it made a state."""
        t0 = time.perf_counter()
        out = self.decoder.feed(msg.arbitration_id, msg.data, msg.timestamp,
                                is_error_frame=msg.is_error_frame, rx_time=now,
                                is_extended=bool(msg.is_extended_id))
        # the state first: it is what the latency target is about; the raw frame after it.
        # It is handed on before the bridge's streaming lock could be waited for.
        if isinstance(out, DecodedState):
            self.hooks.state(out)
            # frame time stamp -> state handed on (published), on the PC's clock; and the
            # bridge's own share of it: decode and hand-on of the frame that completed the state
            self.latency.append(time.time() - msg.timestamp)
            self.processing.append(time.perf_counter() - t0)
            self.latest = (out, now)
        elif isinstance(out, KeypadEvent):
            self.hooks.keypad(out)
        if self.hooks.frame is not None:
            self._pending_rx.append(msg)
            if len(self._pending_rx) >= 256:   # a flood: do not let the backlog grow
                self._flush_rx()
        return isinstance(out, DecodedState)

    def _flush_rx(self) -> None:
        """Hand the received raw frames to ``hooks.frame``, in order."""
        if not self._pending_rx:
            return
        pending, self._pending_rx = self._pending_rx, []
        for msg in pending:
            self.hooks.frame(msg, True)

    # -- supervision and sending ------------------------------------------------------------
    def supervise(self, now: float) -> None:
        """Report foreign senders, message timeouts and bus silence; then the bridge's checks."""
        foreign = self.decoder.take_foreign_fault()
        if foreign is not None:
            self.hooks.event(EventLevel.ERROR, foreign)
        for name in self.decoder.check_timeouts(now):
            self.hooks.event(
                EventLevel.ERROR if name == self.mapping.trigger else EventLevel.WARNING,
                f'{name}: no valid frame for {self.mapping.messages[name].timeout_s:g} s '
                '(timeout)')
        silent = now - self.decoder.last_rx_time > self.bus_silence_s
        if silent and not self.silent:
            self.hooks.event(EventLevel.ERROR,
                             f'CAN bus silent: no frame for {self.bus_silence_s:g} s')
        self.silent = silent
        self.hooks.supervise(now)

    def vehicle_ok(self) -> bool:
        """True while the bus works and the trigger message arrives valid."""
        return self.connected and self.mapping.trigger not in self.decoder.timed_out() and \
            self.decoder.healthy_trigger()

    def problem(self) -> str:
        """What is wrong with the bus or the vehicle state, for a ``bus_lost`` stop."""
        if not self.connected:
            return self.bus_error or 'CAN interface down'
        if self.silent:
            return f'CAN bus silent for more than {self.bus_silence_s:g} s'
        return (f'no valid {self.mapping.trigger} frame for '
                f'{self.mapping.messages[self.mapping.trigger].timeout_s:g} s '
                f'(last error: {self.decoder.last_error or "none"})')

    def send(self, frames: list[tuple[int, bytes]]) -> None:
        """Send ``(can id, payload)`` frames in order; a failure marks the bus broken."""
        with self._tx_lock:
            bus = self._bus
            for fid, data in frames:
                msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False,
                                  timestamp=time.time())
                if bus is None or self._broken:
                    self.counts['tx_errors'] += 1
                    continue
                try:
                    bus.send(msg, timeout=0.01)
                except Exception as e:  # noqa: BLE001 - any backend failure: bus is gone
                    self.counts['tx_errors'] += 1
                    self._broken = True
                    self._set_bus_error(f'send failed: {type(e).__name__}: {e}')
                    continue
                self.counts['tx_frames'] += 1
                if self.sent_log is not None:
                    self.sent_log.append((fid, bytes(data)))
                if self.hooks.frame is not None:
                    self.hooks.frame(msg, False)
