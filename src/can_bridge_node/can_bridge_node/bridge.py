"""The bridge core (no ROS): bus I/O thread, plan streaming, stop logic, diagnostics.

:class:`BridgeCore` owns the CAN bus.  A receive thread decodes every frame with
:class:`~can_bridge_node.decoder.BusDecoder`, supervises timeouts and reconnects with backoff
when the interface goes away.  :meth:`BridgeCore.tick` streams the verified plan to the
vehicle's path follower as a window ahead of the vehicle's progress, sends the command frame
(engage / stop / speed request) and the heartbeat, and checks every frame against the safety
limits before sending it.  After :meth:`BridgeCore.stream` the receive thread itself ticks at
``stream.rate_hz``, between frames and right after a vehicle state, so no other thread runs
Python at the bus rate and a state never waits behind a streaming cycle (the bridge-added
latency, ``benchmarks/bench_can.py``); without the thread (:meth:`BridgeCore.attach`, simulated
time) the caller ticks.

Stop logic: a stop request is *latched* (sent on every tick, engage withdrawn, streaming
stopped) on an abort, when the bus or the vehicle state is lost, the plan is lost or the MISC
logger falls silent (:mod:`can_bridge_node.misc_watch`) after the vehicle was engaged, when a
frame would break a safety limit, and at the end of the plan.  Only
:meth:`BridgeCore.rearm` clears it.  The node turns the reported stop into an ``abort`` message.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
import math
import threading
import time
from typing import Any

import can
import numpy as np

from can_bridge_node.decoder import BusDecoder, DecodedState, KeypadEvent
from can_bridge_node.errors import ConfigError, SafetyError
from can_bridge_node.mapping import VehicleMapping, check_own_ids, load_mapping
from can_bridge_node.misc_watch import TIMEOUT_PARAM as MISC_TIMEOUT_PARAM
from can_bridge_node.misc_watch import MiscWatch
from can_bridge_node.plan import normalize_sha256
from can_bridge_node.safety import SafetyLimits
from road2track_core.can.codec import Codec, suite_codec
from road2track_core.can.errors import TransportError
from road2track_core.can.transport import BusSettings, close_bus, open_bus
from road2track_core.params import Param, check_fields
from road2track_core.plan import TrackPlan
from road2track_core.status import Level, Status
from road2track_core.vocabulary import EventLevel

#: StopReason values of the R2T_Command frame
STOP_REASONS = {'none': 0, 'abort': 1, 'plan_lost': 2, 'bus_lost': 3, 'safety_limit': 4,
                'operator': 5, 'plan_end': 6}
#: BridgeState values of the R2T_Heartbeat frame
BRIDGE_STATES = {'init': 0, 'waiting_plan': 1, 'ready': 2, 'streaming': 3, 'stopping': 4,
                 'fault': 5}
#: Status levels of :meth:`BridgeCore.diagnostics` (``diagnostic_msgs/DiagnosticStatus``);
#: events to ``on_event`` carry an :class:`~road2track_core.vocabulary.EventLevel`.
OK, WARN, ERROR = Level.OK, Level.WARN, Level.ERROR
#: a vehicle state older than this is not used for the streaming progress or the pose check [s]
STATE_FRESH_S = 0.5
#: the receive thread supervises timeouts and the bus at least this often while frames
#: arrive (and after every vehicle state) [s]
SUPERVISE_S = 0.002
#: a streaming cycle due while frames keep arriving runs at most this late [s]
TICK_SLACK_S = 0.002
#: while vehicle states arrive (and no stop is latched) a due streaming cycle waits for the
#: next state, this long at most, and runs right after it: never while a state's frames are
#: on their way (a 50 Hz bus sends a state every 0.02 s; 1.5 periods cover its jitter) [s]
TICK_DEFER_S = 0.03


#: The ``stream.*`` parameters: the one place of their names, defaults, ranges and descriptions
#: (the node declares them, :class:`StreamSettings` checks its fields against them).
STREAM_PARAMS = (
    Param('stream.lookahead_s', 8.0, 'plan time streamed ahead of the vehicle progress [s]',
          True, 0.5, 120.0, field='lookahead_s'),
    Param('stream.rate_hz', 20.0, 'rate of path streaming and command frames [Hz]', True,
          1.0, 200.0, field='rate_hz'),
    Param('stream.max_new_points_per_tick', 40, 'new plan points sent per cycle at most', True,
          1, 1000, field='max_new_points_per_tick'),
    Param('stream.refresh_points_per_tick', 4, 'window points re-sent per cycle (round robin)',
          True, 0, 1000, field='refresh_points_per_tick'),
    Param('stream.heartbeat_rate_hz', 10.0, 'heartbeat frame rate [Hz]', True, 0.1, 100.0,
          field='heartbeat_rate_hz'),
)

#: The ``engage.*`` / ``supervision.*`` timing parameters and the pose tolerance of
#: :class:`BridgeSettings`.
SUPERVISION_PARAMS = (
    Param('engage.target_timeout_s', 0.5, 'plan/target silence that counts as plan lost [s]',
          True, 0.05, 10.0, field='target_timeout_s'),
    Param('supervision.bus_silence_s', 0.25, 'no frame at all for this long: bus silent [s]',
          True, 0.02, 10.0, field='bus_silence_s'),
    Param('supervision.reconnect_min_s', 0.1, 'first reconnect delay [s] (doubles)', True,
          0.01, 10.0, field='reconnect_min_s'),
    Param('supervision.reconnect_max_s', 2.0, 'largest reconnect delay [s]', True, 0.01, 60.0,
          field='reconnect_max_s'),
    Param('safety.pose_tolerance_m', 1.0, 'a reported vehicle position this far outside the '
          'track bounds stops the vehicle [m] (buses that report a pose)', True, 0.01, 50.0,
          field='pose_tolerance_m'),
    MISC_TIMEOUT_PARAM,  # engage.misc_timeout_s: can_bridge_node.misc_watch
)


@dataclass(frozen=True)
class StreamSettings:
    """How the plan is streamed to the path follower.

    :param lookahead_s: window of plan time ahead of the vehicle's progress [s].
    :param rate_hz: streaming / command frame rate [Hz].
    :param max_new_points_per_tick: points entering the window sent per tick at most.
    :param refresh_points_per_tick: points of the window re-sent per tick (round robin), so a
        follower that missed a frame gets it again.
    :param heartbeat_rate_hz: heartbeat frame rate [Hz].
    """

    lookahead_s: float = 8.0
    rate_hz: float = 20.0
    max_new_points_per_tick: int = 40
    refresh_points_per_tick: int = 4
    heartbeat_rate_hz: float = 10.0

    def __post_init__(self) -> None:
        check_fields(self, STREAM_PARAMS, ConfigError)


@dataclass(frozen=True)
class BridgeSettings:
    """Everything the bridge core needs; the node maps its parameters onto this once.

    :param bus: transport settings.
    :param mapping: vehicle-bus mapping file (bundled name or path).
    :param dbc: DBC overriding the mapping's ``dbc`` entry ('' = the mapping's).
    :param stream: streaming settings.
    :param safety: safety limits.
    :param expected_sha256: the only plan SHA-256 the bridge streams ('' = see below).
    :param allow_unverified_plan: with no expected hash, stream any self-consistent plan
        (demo / simulation only).
    :param require_planner_target: engage only while the planner publishes ``plan/target``.
    :param target_timeout_s: ``plan/target`` silence that counts as the plan lost [s].
    :param bus_silence_s: no frame at all for this long is reported as a silent bus [s].
    :param reconnect_min_s: first reconnect delay [s] (doubles up to ``reconnect_max_s``).
    :param reconnect_max_s: largest reconnect delay [s].
    :param pose_tolerance_m: a reported vehicle position this far outside the track bounds
        latches a safety stop [m] (only where the bus reports a pose).
    :param require_misc_logger: engage only while the MISC logger beats
        (:meth:`BridgeCore.on_misc_heartbeat`); its silence after engaging latches a stop
        (``abort``). The node's parameter ``engage.require_misc_logger`` defaults to true; the
        core alone (lock-step simulations, replays, benchmarks) has no graph to hear a logger
        in, so here the default is false.
    :param misc_timeout_s: heartbeat silence that counts as the logger lost [s].
    """

    bus: BusSettings = field(default_factory=BusSettings)
    mapping: str = 'mapping_road2track.yaml'
    dbc: str = ''
    stream: StreamSettings = field(default_factory=StreamSettings)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    expected_sha256: str = ''
    allow_unverified_plan: bool = False
    require_planner_target: bool = True
    target_timeout_s: float = 0.5
    bus_silence_s: float = 0.25
    reconnect_min_s: float = 0.1
    reconnect_max_s: float = 2.0
    pose_tolerance_m: float = 1.0
    require_misc_logger: bool = False
    misc_timeout_s: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'expected_sha256',
                           normalize_sha256(self.expected_sha256, 'plan.expected_sha256'))
        check_fields(self, SUPERVISION_PARAMS, ConfigError)
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ConfigError(f'reconnect_max_s ({self.reconnect_max_s}) must be >= '
                              f'reconnect_min_s ({self.reconnect_min_s})')


#: One diagnostic status of the core (``road2track_core.status.Status``).
DiagStatus = Status


def _noop(*_: Any) -> None:
    return None


class BridgeCore:
    """See the module docstring.

    Callbacks (all optional; called from the receive thread or from :meth:`tick`):

    :param on_state: ``(DecodedState)`` for every decoded vehicle state.
    :param on_keypad: ``(KeypadEvent)`` for every keypad rating.
    :param on_frame: ``(can.Message, is_rx)`` for every frame received or sent.
    :param on_event: ``(EventLevel, text)`` on every fault / state change (log it, publish
        diag).
    :param on_stop: ``(reason, text)`` when a stop request is latched (not for an incoming
        abort, nor for the normal end of the plan).
    :raises ConfigError: bad mapping, DBC or settings.
    """

    def __init__(self, settings: BridgeSettings,
                 on_state: Callable[[DecodedState], None] = _noop,
                 on_keypad: Callable[[KeypadEvent], None] = _noop,
                 on_frame: Callable[[can.Message, bool], None] | None = None,
                 on_event: Callable[[EventLevel, str], None] = _noop,
                 on_stop: Callable[[str, str], None] = _noop,
                 mapping: VehicleMapping | None = None) -> None:
        self.settings = settings
        self.mapping = mapping or load_mapping(settings.mapping, dbc=settings.dbc or None)
        check_own_ids(self.mapping)  # the car's DBC on the suite's own ids: refused
        self.decoder = BusDecoder(self.mapping)
        self.tx_codec: Codec = suite_codec()
        self.on_state = self._guard(on_state)
        self.on_keypad = self._guard(on_keypad)
        self.on_frame = self._guard(on_frame) if on_frame is not None else None
        self.on_event, self.on_stop = self._guard(on_event), self._guard(on_stop)
        self.counts: Counter[str] = Counter({k: 0 for k in (
            'tx_frames', 'tx_errors', 'connects', 'reconnects', 'interface_down',
            'plans_accepted', 'plans_rejected', 'safety_violations', 'stops_latched',
            'callback_errors')})
        self.last_callback_error = ''
        self._init_bus_state()
        self._init_stream_state()
        #: the MISC logger interlock (see :mod:`can_bridge_node.misc_watch`)
        self.misc = MiscWatch(settings.require_misc_logger, settings.misc_timeout_s)
        self.sent_log: list[tuple[int, bytes]] | None = None
        self._latency: deque[float] = deque(maxlen=500)
        self._processing: deque[float] = deque(maxlen=500)

    def _init_bus_state(self) -> None:
        self._lock = threading.RLock()
        self._tx_lock = threading.Lock()
        # one tick at a time (the receive thread's and a caller's, e.g. a stop request's): the
        # frames of one tick go on the bus before the next tick's, counters in order
        self._tick_lock = threading.Lock()
        self._bus: can.BusABC | None = None
        self._broken = False
        self._connected = False
        self._bus_error = ''
        self._stop_evt = threading.Event()
        self._thread: threading.Thread | None = None
        self._tx_counter: dict[str, int] = {}
        # received raw frames waiting to be handed to on_frame (see _flush_rx)
        self._pending_rx: list[can.Message] = []
        self._silent = False
        self._diag_snapshot: Counter[str] = Counter()
        #: streaming from the receive thread (see :meth:`stream`): tick period [s], next tick
        self._tick_period: float | None = None
        self._next_tick = -math.inf
        #: the last frame handled made a vehicle state
        self._after_state = False

    def _init_stream_state(self) -> None:
        self.plan: TrackPlan | None = None
        self.last_rejection = ''
        self.progress = 0
        #: where the progress comes from: follower, pose, planner or none
        self.progress_source = 'none'
        self.window_end = -1
        self._sent_hi = -1
        self._refresh_next = 0
        self._target_index: int | None = None
        self._target_time = -math.inf
        self._state: DecodedState | None = None
        self._state_time = -math.inf
        self.engaged = False
        self._was_engaged = False
        self.stop_reason = 'none'
        self.stop_text = ''
        self._last_hb = -math.inf

    def _guard(self, fn: Callable[..., None]) -> Callable[..., None]:
        """Wrap a user callback: an exception in it is counted, never kills the bus thread."""
        def call(*args: Any) -> None:
            try:
                fn(*args)
            except Exception as e:  # noqa: BLE001 - the bridge must keep supervising the bus
                self.counts['callback_errors'] += 1
                self.last_callback_error = f'{getattr(fn, "__name__", fn)}: {e!r}'
        return call

    # -- lifecycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the receive thread (it opens the bus and keeps it open)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._rx_loop, name='can-bridge-rx',
                                            daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop the receive thread and close the bus (safe twice)."""
        self._stop_evt.set()
        if self._thread is not None:
            self._thread.join(3)
            self._thread = None
        with self._tx_lock:
            close_bus(self._bus)
            self._bus = None

    def __enter__(self) -> BridgeCore:
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def attach(self, bus: can.BusABC) -> None:
        """Use an already open bus and drive reception with :meth:`poll` (no thread).

        For lock-step simulations, replays and benchmarks: together with ``tick(now)`` the
        whole bridge then runs on the caller's clock.
        """
        with self._tx_lock:
            self._bus = bus
            self._broken = False
            self._connected = True
        self.counts['connects'] += 1

    def poll(self, now: float | None = None, max_frames: int = 100000) -> int:
        """Handle every frame waiting on an attached bus, then supervise timeouts.

        :param now: the caller's monotonic time [s] (default ``time.monotonic()``).
        :returns: number of frames handled.
        """
        now = time.monotonic() if now is None else now
        n = 0
        while n < max_frames:
            msg = self._bus.recv(0.0)
            if msg is None:
                break
            self._handle(msg, now)
            n += 1
        self._flush_rx()
        self._supervise(now)
        return n

    @property
    def connected(self) -> bool:
        """True while the bus is open and working."""
        return self._connected and not self._broken

    # -- receive thread ---------------------------------------------------------------------
    def stream(self, on: bool) -> None:
        """Start (``on``) or stop streaming from the receive thread at ``stream.rate_hz``.

        The receive thread then calls :meth:`tick` itself, between frames: no other thread
        runs Python code at the bus rate, so nothing competes with a vehicle state for the
        interpreter (the node's executor only wakes for its topics and diagnostics).  Without a
        receive thread (:meth:`attach`) the caller ticks.
        """
        with self._tick_lock:
            if on and self._tick_period is None:
                self._next_tick = time.monotonic()
            self._tick_period = 1.0 / self.settings.stream.rate_hz if on else None

    def _tick_if_due(self, now: float, slack: float = 0.0) -> None:
        """Tick when a streaming cycle is due (``slack`` s overdue at least)."""
        period = self._tick_period
        if period is None or now < self._next_tick + slack:
            return
        # the next cycle one period after this one's due time, never a burst to catch up
        self._next_tick = max(self._next_tick + period, now)
        try:
            self.tick(now)
        except Exception as e:  # noqa: BLE001 - the receive thread must keep supervising
            self.counts['callback_errors'] += 1
            self.last_callback_error = f'tick: {e!r}'
            self.on_event(EventLevel.ERROR, f'streaming cycle failed: {e!r}')

    def _until_tick(self, limit: float, slack: float = 0.0) -> float:
        """Seconds to wait for a frame: ``limit``, or less when a streaming cycle is due."""
        if self._tick_period is None:
            return limit
        return min(limit, max(0.0, self._next_tick + slack - time.monotonic()))

    def _tick_defer(self, now: float) -> float:
        """How long a due cycle may wait for the next vehicle state (see TICK_DEFER_S)."""
        flowing = now - self._state_time < 2 * TICK_DEFER_S
        return TICK_DEFER_S if flowing and self.stop_reason == 'none' else 0.0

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
            bus = open_bus(self.settings.bus)
        except TransportError as e:
            self._set_bus_error(str(e))
            self._supervise(time.monotonic())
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
        self._backoff = min(2 * self._backoff, self.settings.reconnect_max_s)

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
        if not self._fresh_open or not self._bus_error:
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
            self.on_event(EventLevel.INFO, f'CAN bus {self.settings.bus.describe()} reconnected')
        self._bus_error = ''

    def _rx_loop(self) -> None:
        """The receive thread: (re)open the bus, handle every frame, supervise, stream."""
        self._backoff = self.settings.reconnect_min_s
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
                    self._backoff = self.settings.reconnect_min_s
                state = self._handle(msg, now)
                self._after_state = state
            # supervision after every vehicle state (the pose check), and otherwise at most
            # every SUPERVISE_S: every timeout and the bus silence are longer by far, and a
            # flood of frames no longer pays for it per frame
            if state or msg is None or now - last_supervised >= SUPERVISE_S:
                last_supervised = now
                self._supervise(now)
            # a flood leaves no gap between frames: then the cycle runs late by TICK_SLACK_S
            # (TICK_DEFER_S while states arrive) at most
            self._tick_if_due(now, max(TICK_SLACK_S, self._tick_defer(now)))

    def _set_bus_error(self, text: str) -> None:
        if text != self._bus_error:
            self._bus_error = text
            self.on_event(EventLevel.ERROR, f'CAN bus {self.settings.bus.describe()}: {text}')

    def _handle(self, msg: can.Message, now: float) -> bool:
        """Decode one received frame and hand its result on; True if it made a state."""
        t0 = time.perf_counter()
        out = self.decoder.feed(msg.arbitration_id, msg.data, msg.timestamp,
                                is_error_frame=msg.is_error_frame, rx_time=now,
                                is_extended=bool(msg.is_extended_id))
        # the state first: it is what the latency target is about; the raw frame after it.
        # It is handed on before the streaming lock is taken: tick() holds that lock while it
        # builds its frames, and a state must not wait for that.
        if isinstance(out, DecodedState):
            self.on_state(out)
            # frame time stamp -> state handed on (published), on the PC's clock; and the
            # bridge's own share of it: decode and hand-on of the frame that completed the state
            self._latency.append(time.time() - msg.timestamp)
            self._processing.append(time.perf_counter() - t0)
            with self._lock:
                self._state = out
                self._state_time = now
        elif isinstance(out, KeypadEvent):
            self.on_keypad(out)
        if self.on_frame is not None:
            self._pending_rx.append(msg)
            if len(self._pending_rx) >= 256:   # a flood: do not let the backlog grow
                self._flush_rx()
        return isinstance(out, DecodedState)

    def _flush_rx(self) -> None:
        """Hand the received raw frames to ``on_frame``, in order."""
        if not self._pending_rx:
            return
        pending, self._pending_rx = self._pending_rx, []
        for msg in pending:
            self.on_frame(msg, True)

    def _supervise(self, now: float) -> None:
        foreign = self.decoder.take_foreign_fault()
        if foreign is not None:
            self.on_event(EventLevel.ERROR, foreign)
        for name in self.decoder.check_timeouts(now):
            self.on_event(EventLevel.ERROR if name == self.mapping.trigger else EventLevel.WARNING,
                          f'{name}: no valid frame for '
                          f'{self.mapping.messages[name].timeout_s:g} s (timeout)')
        silent = now - self.decoder.last_rx_time > self.settings.bus_silence_s
        if silent and not self._silent:
            self.on_event(EventLevel.ERROR,
                          f'CAN bus silent: no frame for {self.settings.bus_silence_s:g} s')
        self._silent = silent
        with self._lock:
            if self._was_engaged and self.stop_reason == 'none' and not self._vehicle_ok():
                self._latch('bus_lost', self._bus_problem())
            st = self._state
            if self._was_engaged and self.stop_reason == 'none' and st is not None and \
                    st.has_pose and now - self._state_time < STATE_FRESH_S:
                lim = self.settings.safety
                tol = self.settings.pose_tolerance_m
                x, y = st.values['x_m'], st.values['y_m']
                if not (lim.x_min_m - tol <= x <= lim.x_max_m + tol
                        and lim.y_min_m - tol <= y <= lim.y_max_m + tol):
                    self.counts['safety_violations'] += 1
                    self._latch('safety_limit', f'vehicle at ({x:.2f}, {y:.2f}) m is more than '
                                                f'{tol:g} m outside the track bounds')

    def _vehicle_ok(self) -> bool:
        return self.connected and self.mapping.trigger not in self.decoder.timed_out() and \
            self.decoder.healthy_trigger()

    def _bus_problem(self) -> str:
        if not self.connected:
            return self._bus_error or 'CAN interface down'
        if self._silent:
            return f'CAN bus silent for more than {self.settings.bus_silence_s:g} s'
        return (f'no valid {self.mapping.trigger} frame for '
                f'{self.mapping.messages[self.mapping.trigger].timeout_s:g} s '
                f'(last error: {self.decoder.last_error or "none"})')

    # -- inputs from the suite ----------------------------------------------------------------
    def reject_plan(self, reason: str) -> tuple[bool, str]:
        """Count a refused plan (also one refused before :meth:`offer_plan`, e.g. malformed).

        :returns: ``(False, reason)``; ``reason`` becomes the plan stream's last rejection.
        """
        self.counts['plans_rejected'] += 1
        self.last_rejection = reason
        self.on_event(EventLevel.ERROR, reason)
        return False, reason

    def offer_plan(self, plan: TrackPlan) -> tuple[bool, str]:
        """Verify a plan and make it the one streamed.

        The plan is accepted if its recomputed content hash (always checked) equals
        its ``sha256`` field (``declared_sha256``) and that equals the expected SHA-256; with no
        expected hash only if ``allow_unverified_plan``.  A plan identical to the current one is
        a no-op.  While the vehicle is engaged a different plan is always rejected.

        :returns: ``(accepted, reason)``.
        """
        s = self.settings
        with self._lock:
            if self.plan is not None and plan.declared_sha256 == self.plan.sha256:
                return True, 'same plan as the one loaded'
            reason = ''
            if plan.declared_sha256 != plan.sha256:  # the content hash is always checked
                reason = (f'plan {plan.plan_id!r}: its sha256 field {plan.declared_sha256[:12]}'
                          f'... does not match its points ({plan.sha256[:12]}...)')
            elif s.expected_sha256 and plan.sha256 != s.expected_sha256:
                reason = (f'plan {plan.plan_id!r} has SHA-256 {plan.sha256[:12]}..., expected '
                          f'{s.expected_sha256[:12]}... (plan.expected_sha256)')
            elif not s.expected_sha256 and not s.allow_unverified_plan:
                reason = (f'plan {plan.plan_id!r} not streamed: no plan.expected_sha256 / '
                          f'plan.expected_file is set (and plan.allow_unverified is false)')
            elif self.engaged:
                reason = f'plan {plan.plan_id!r} rejected: the vehicle is engaged on another plan'
            elif len(plan) > 65535:
                reason = f'plan {plan.plan_id!r} has {len(plan)} points; at most 65535 fit'
            if not reason:
                try:
                    for i in range(len(plan)):
                        self._check_point(plan, i)
                except SafetyError as e:
                    reason = f'plan {plan.plan_id!r} breaks a safety limit: {e}'
            if reason:
                return self.reject_plan(reason)
            self.plan = plan
            self.counts['plans_accepted'] += 1
            self.progress, self.window_end, self._sent_hi, self._refresh_next = 0, -1, -1, 0
            self.on_event(EventLevel.INFO, f'plan {plan.plan_id!r} ({len(plan)} points, SHA-256 '
                              f'{plan.sha256[:12]}...) accepted')
            return True, 'accepted'

    def on_target(self, index: int, now: float | None = None) -> None:
        """The planner's current target index (``plan/target``): arms engagement."""
        with self._lock:
            self._target_index = int(index)
            self._target_time = time.monotonic() if now is None else now

    def on_misc_heartbeat(self, run_id: str = '', run_state: str = '') -> None:
        """A heartbeat of the MISC logger (``misc/heartbeat``): it applies the stop rule.

        Its age is measured on :attr:`misc`'s clock (monotonic), in simulated time too.
        """
        with self._lock:
            if self.misc.beat(run_id, run_state):
                self.on_event(EventLevel.INFO, f'MISC logger alive (run {run_id or "?"})')

    def _misc_interlock(self) -> str:
        """Check the MISC logger; after engaging, its loss latches a stop (an abort)."""
        was = self.misc.problem
        problem = self.misc.check()
        if problem and not was and not self._was_engaged:   # once per loss, not per tick
            self.on_event(EventLevel.WARNING, f'not engaging: {problem}')
        if problem and self._was_engaged and self.stop_reason == 'none':
            self._latch('abort', f'MISC logger lost, nobody applies the stop rule: {problem}')
        return problem

    def on_abort(self, text: str) -> None:
        """An ``abort`` came in: latch a stop request (no abort is echoed)."""
        with self._lock:
            if self.stop_reason in ('none', 'plan_end'):
                self._latch('abort', text or 'abort received', echo=False)

    def request_stop(self, text: str = 'operator request') -> None:
        """Latch an operator stop request."""
        with self._lock:
            self._latch('operator', text)

    def rearm(self) -> str:
        """Clear a latched stop so the vehicle may be engaged again (operator action).

        :returns: what happened, for the operator.
        """
        with self._lock:
            old = self.stop_reason
            self.stop_reason, self.stop_text = 'none', ''
            self.engaged = self._was_engaged = False
            # resume where the vehicle stopped: keep the progress, stream the window afresh
            self.window_end, self._sent_hi = -1, self.progress - 1
            self.on_event(EventLevel.INFO,
                          f'stop ({old}) cleared by the operator; waiting to engage')
            return f'stop {old!r} cleared'

    def _latch(self, reason: str, text: str, echo: bool = True) -> None:
        if self.stop_reason != 'none' and self.stop_reason != 'plan_end':
            return
        self.stop_reason, self.stop_text = reason, text
        self.engaged = False
        self.counts['stops_latched'] += 1
        self.on_event(EventLevel.INFO if reason == 'plan_end' else EventLevel.ERROR,
                      f'stop request latched ({reason}): {text}')
        if echo:
            self.on_stop(reason, text)

    # -- streaming ----------------------------------------------------------------------------
    def _check_point(self, plan: TrackPlan, i: int) -> None:
        lim = self.settings.safety
        what = f'plan point {i}'
        lim.check_position(float(plan.x_m[i]), float(plan.y_m[i]), what)
        lim.check_speed(float(plan.v_mps[i]), what)
        lim.check_accel(float(plan.ax_mps2[i]), float(plan.ay_mps2[i]), what)

    def _check_frame(self, name: str, data: bytes) -> None:
        """Decode what is about to be sent and check the decoded values (quantised)."""
        frame_id = self.tx_codec.message(name).frame_id
        _, v, _ = self.tx_codec.decode(frame_id, data)
        lim = self.settings.safety
        what = f'{name} frame'
        if name == 'R2T_PathPos':
            lim.check_position(v['PosX'], v['PosY'], f'{what} (point {int(v["PointIndex"])})')
        elif name == 'R2T_PathVel':
            lim.check_speed(v['Speed'], f'{what} (point {int(v["PointIndex"])})')
        elif name == 'R2T_Command':
            lim.check_speed(v['SpeedRequest'], f'{what} speed request')
            if v['EngageRequest'] and v['StopRequest']:
                raise SafetyError(f'{what}: engage and stop requested together')

    def _encode(self, name: str, signals: dict[str, float]) -> tuple[int, bytes]:
        c = self._tx_counter.get(name, 0)
        data = self.tx_codec.encode(name, signals, counter=c)
        self._tx_counter[name] = (c + 1) % 16
        return self.tx_codec.message(name).frame_id, data

    def _update_progress(self, now: float) -> None:
        """Advance :attr:`progress` from the vehicle's feedback (see the README's order).

        The planner's target index (plan time since the start) is the source only for a car
        whose mapping reports neither the follower index nor a pose.  A car that reports them
        but whose last state is older than :data:`STATE_FRESH_S` (the bridge or the bus stalled
        for a moment) keeps its progress until the next state: the time index runs ahead of a
        car that is behind the plan, and progress never goes back.
        """
        plan = self.plan
        n = len(plan)
        st = self._state if now - self._state_time < STATE_FRESH_S else None
        idx = None
        if st is None and self._reports_progress():
            self.progress_source = 'held'
            return
        self.progress_source = 'none'
        if st is not None and 'follow_index' in st.extra and st.extra.get('engaged', 0) >= 1:
            idx = int(st.extra['follow_index'])
            self.progress_source = 'follower'
        elif st is not None and st.has_pose:
            self.progress_source = 'pose'
            lo = max(0, self.progress - 10)
            hi = min(n, max(self.window_end, self.progress) + 50)
            d2 = (plan.x_m[lo:hi] - st.values['x_m']) ** 2 + \
                 (plan.y_m[lo:hi] - st.values['y_m']) ** 2
            idx = lo + int(np.argmin(d2))
        elif self._target_index is not None:
            idx = self._target_index
            self.progress_source = 'planner'
        if idx is not None:
            self.progress = max(self.progress, min(max(idx, 0), n - 1))

    def _reports_progress(self) -> bool:
        """True if the mapping reads the follower's index or the vehicle's pose."""
        return 'follow_index' in self.mapping.fields or self.mapping.has_pose

    def tick(self, now: float | None = None) -> list[tuple[int, bytes]]:
        """Build and send this cycle's frames (path window, command, heartbeat).

        :returns: the ``(can id, payload)`` frames sent (or attempted while the bus is down).
        """
        with self._tick_lock:
            return self._tick(time.monotonic() if now is None else now)

    def _tick(self, now: float) -> list[tuple[int, bytes]]:
        s = self.settings
        frames: list[tuple[int, bytes]] = []
        with self._lock:
            plan = self.plan
            armed = (not s.require_planner_target) or (now - self._target_time
                                                       <= s.target_timeout_s)
            if plan is not None:
                self._update_progress(now)
            if self.stop_reason == 'none':
                if self._was_engaged and not self._vehicle_ok():
                    self._latch('bus_lost', self._bus_problem())
                elif (self._was_engaged and not armed and plan is not None
                      and self._target_index is not None
                      and self._target_index >= len(plan) - 1):
                    # the planner streamed the plan to its last point and stopped, as it does;
                    # the car, a little behind, is stopped as at a normal finish
                    self._latch('plan_end', f'end of plan {plan.plan_id!r}: the planner '
                                            'finished streaming', echo=False)
                elif self._was_engaged and not armed:
                    self._latch('plan_lost', f'no plan/target from the planner for '
                                             f'{s.target_timeout_s:g} s')
                elif plan is not None and self._was_engaged and self.progress >= len(plan) - 1:
                    # a normal finish: stop the vehicle, but it is not an abort of the run
                    self._latch('plan_end', f'end of plan {plan.plan_id!r} reached', echo=False)
            misc_problem = self._misc_interlock()
            can_engage = (plan is not None and self.stop_reason == 'none' and armed
                          and self._vehicle_ok() and not misc_problem)
            self.engaged = can_engage
            if can_engage:
                self._was_engaged = True
                try:
                    frames += self._path_frames(plan)
                except SafetyError as e:
                    frames = []
                    self.counts['safety_violations'] += 1
                    self._latch('safety_limit', str(e))
            frames.append(self._command_frame(plan))
            if now - self._last_hb >= 1.0 / s.stream.heartbeat_rate_hz:
                self._last_hb = now
                frames.append(self._heartbeat_frame(plan))
                if plan is not None:
                    frames.append(self._encode('R2T_PlanInfo', {
                        'PlanStep': plan.ts_s, 'PlanLength': len(plan),
                        'PlanHashLow': int(plan.sha256[8:12], 16) if plan.hash32 else 0}))
        self._send(frames)
        return frames

    def _path_frames(self, plan: TrackPlan) -> list[tuple[int, bytes]]:
        st = self.settings.stream
        n = len(plan)
        ahead = int(math.ceil(st.lookahead_s / plan.ts_s)) if plan.ts_s > 0 else 80
        self.window_end = min(n - 1, self.progress + ahead)
        start = max(self._sent_hi + 1, self.progress)
        new = list(range(start, min(self.window_end, start + st.max_new_points_per_tick - 1) + 1))
        refresh: list[int] = []
        lo, hi = self.progress, max(self._sent_hi, self.progress - 1)
        if st.refresh_points_per_tick and hi >= lo:
            k = max(self._refresh_next, lo)
            for _ in range(min(st.refresh_points_per_tick, hi - lo + 1)):
                if k > hi:
                    k = lo
                refresh.append(k)
                k += 1
            self._refresh_next = k
        frames = []
        for i in new + refresh:
            self._check_point(plan, i)
            for name, sig in (
                    ('R2T_PathPos', {'PointIndex': i, 'PosX': float(plan.x_m[i]),
                                     'PosY': float(plan.y_m[i])}),
                    ('R2T_PathVel', {'PointIndex': i, 'Heading': _wrap(float(plan.psi_rad[i])),
                                     'Speed': float(plan.v_mps[i]),
                                     'StopPoint': int(bool(plan.stop[i]))})):
                fid, data = self._encode(name, sig)
                self._check_frame(name, data)
                frames.append((fid, data))
        if new:
            self._sent_hi = new[-1]
        return frames

    def _command_frame(self, plan: TrackPlan | None) -> tuple[int, bytes]:
        stop = self.stop_reason != 'none'
        speed = 0.0
        if plan is not None and self.engaged and not stop:
            speed = float(plan.v_mps[self.progress])
        sig = {'EngageRequest': int(self.engaged and not stop), 'StopRequest': int(stop),
               'StopReason': STOP_REASONS[self.stop_reason], 'SpeedRequest': speed,
               'ProgressIndex': self.progress if plan is not None else 0,
               'WindowEndIndex': max(self.window_end, 0)}
        fid, data = self._encode('R2T_Command', sig)
        try:
            self._check_frame('R2T_Command', data)
        except SafetyError as e:  # never send it; send a plain stop request instead
            self.counts['safety_violations'] += 1
            self._latch('safety_limit', str(e))
            fid, data = self._encode('R2T_Command', {
                'StopRequest': 1, 'StopReason': STOP_REASONS['safety_limit']})
        return fid, data

    def _heartbeat_frame(self, plan: TrackPlan | None) -> tuple[int, bytes]:
        return self._encode('R2T_Heartbeat', {
            'BridgeState': BRIDGE_STATES[self.state],
            'PlanHash': plan.hash32 if plan is not None else 0,
            'PlanLength': len(plan) if plan is not None else 0})

    def _send(self, frames: list[tuple[int, bytes]]) -> None:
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
                if self.on_frame is not None:
                    self.on_frame(msg, False)

    # -- status -------------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """``waiting_plan``, ``ready``, ``streaming``, ``stopping`` or ``fault``."""
        if not self.connected:
            return 'fault'
        if self.stop_reason != 'none':
            return 'stopping'
        if self.plan is None:
            return 'waiting_plan'
        return 'streaming' if self.engaged else 'ready'

    def latency_ms(self) -> dict[str, str]:
        """Latency percentiles over the last 500 vehicle states [ms].

        ``latency_*``: frame time stamp to state published; meaningful where the bus time
        stamps are on this PC's clock (SocketCAN, the remote bus).  ``processing_*``: decoding the
        frame that completes a state and handing the state on (publishing it): the bridge's own
        share of that latency; the rest is the bus, the operating system and the machine.
        """
        out = {}
        for key, samples in (('latency', self._latency), ('processing', self._processing)):
            a = np.array(samples) * 1e3
            for q in (50, 99):
                out[f'{key}_p{q}_ms'] = f'{np.percentile(a, q):.3f}' if a.size else ''
        return out

    def diagnostics(self) -> list[DiagStatus]:
        """Return the bridge's diagnostic statuses (bus, vehicle state, plan stream)."""
        d = self.decoder.counts
        new = Counter({k: d[k] - self._diag_snapshot[k] for k in d})
        self._diag_snapshot = Counter(d)
        return [self._bus_status(new), self._state_status(new), self._plan_status(),
                self.misc.status(self._was_engaged)]

    def _bus_status(self, new: Counter[str]) -> DiagStatus:
        """``can_bridge: bus``; ``new``: the decoder's counts since the last report."""
        d = self.decoder.counts
        s = self.settings
        if not self.connected:
            lvl, text = ERROR, self._bus_error or 'not connected'
        elif self._silent:
            lvl, text = ERROR, f'bus silent (no frame for {s.bus_silence_s:g} s)'
        elif new['bus_off']:
            lvl, text = ERROR, f'bus-off reported ({new["bus_off"]} since last report)'
        elif new['foreign_frames'] or self.decoder.foreign_active(self.decoder.last_rx_time):
            lvl, text = ERROR, f'foreign sender: {self.decoder.foreign_fault}'
        elif new['error_frames']:
            lvl, text = WARN, f'{new["error_frames"]} error frames since last report'
        else:
            lvl, text = OK, f'connected ({s.bus.describe()})'
        bus_vals = {'interface': s.bus.describe(), 'connected': str(self.connected),
                    **{k: str(v) for k, v in self.counts.items()
                       if k in ('tx_frames', 'tx_errors', 'connects', 'reconnects',
                                'interface_down', 'callback_errors')},
                    **{k: str(d[k]) for k in ('frames_rx', 'error_frames', 'bus_off',
                                              'foreign_frames')},
                    'last_error': self._bus_error}
        return DiagStatus('can_bridge: bus', lvl, text, bus_vals)

    def _state_status(self, new: Counter[str]) -> DiagStatus:
        """``can_bridge: vehicle state``; ``new``: the decoder's counts since the last report."""
        d = self.decoder.counts
        timed_out = self.decoder.timed_out()
        bad = {k: new[k] for k in ('dlc_errors', 'crc_errors', 'counter_errors', 'range_errors',
                                   'plausibility_errors', 'decode_errors') if new[k]}
        if not self.connected:
            lvl, text = ERROR, 'no vehicle state: the CAN bus is down'
        elif self.mapping.trigger in timed_out or not self.decoder.healthy_trigger():
            lvl, text = ERROR, f'no valid {self.mapping.trigger} (vehicle state lost)'
        elif timed_out:
            lvl, text = WARN, f'timed out: {", ".join(timed_out)}'
        elif bad:
            lvl, text = WARN, 'rejected frames: ' + ', '.join(f'{v} {k}' for k, v in bad.items())
        else:
            lvl, text = OK, 'vehicle state valid'
        vals = {k: str(v) for k, v in d.items()}
        vals.update(self.latency_ms())
        vals.update(timed_out=','.join(timed_out), last_error=self.decoder.last_error,
                    mapping=self.mapping.source, trigger=self.mapping.trigger)
        return DiagStatus('can_bridge: vehicle state', lvl, text, vals)

    def _plan_status(self) -> DiagStatus:
        """``can_bridge: plan stream``."""
        plan = self.plan
        if self.stop_reason not in ('none', 'plan_end'):
            lvl, text = ERROR, f'stop requested ({self.stop_reason}): {self.stop_text}'
        elif self.stop_reason == 'plan_end':
            lvl, text = OK, 'plan completed; stop requested'
        elif plan is None:
            lvl, text = WARN, self.last_rejection or 'waiting for a verified plan'
        elif self.engaged and self.progress_source == 'none':
            lvl, text = WARN, ('streaming without a progress source: the bus reports neither the '
                               'follower index nor a pose, and no plan/target arrives')
        else:
            lvl, text = OK, f'{self.state}: {plan.plan_id}'
        vals = {'state': self.state, 'plan_id': plan.plan_id if plan else '',
                'plan_sha256': plan.sha256 if plan else '',
                'expected_sha256': self.settings.expected_sha256,
                'progress_index': str(self.progress), 'progress_source': self.progress_source,
                'window_end_index': str(self.window_end), 'engaged': str(self.engaged),
                'stop_reason': self.stop_reason, 'stop_text': self.stop_text,
                'last_rejection': self.last_rejection,
                **{k: str(self.counts[k]) for k in ('plans_accepted', 'plans_rejected',
                                                    'safety_violations', 'stops_latched')}}
        return DiagStatus('can_bridge: plan stream', lvl, text, vals)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
