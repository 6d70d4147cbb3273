"""The bridge core (no ROS): a bus link, a plan streamer, a stop latch and the diagnostics.

:class:`BridgeCore` composes parts with one job each, as ros2_socketcan keeps its transport
apart from its node:

* :class:`~can_bridge_node.buslink.BusLink` owns the CAN bus: open, reconnect with backoff,
  the receive thread that decodes every frame with the
  :class:`~can_bridge_node.decoder.BusDecoder`, and the supervision of timeouts and silence;
* :class:`~can_bridge_node.streamer.PlanStreamer` streams the verified plan to the vehicle's
  path follower as a window ahead of the vehicle's progress, with the command frame (engage /
  stop / speed request) and the heartbeat, every frame checked against the safety limits
  (:mod:`can_bridge_node.safety`, the test area: :mod:`can_bridge_node.geofence`) before it is
  sent;
* :class:`~can_bridge_node.stoplatch.StopLatch` holds a stop request until the operator
  re-arms;
* :class:`~can_bridge_node.diagnostics.BridgeDiagnostics` reports them all.

:meth:`BridgeCore.tick` (one streaming cycle) and :meth:`BridgeCore.poll` (the frames waiting
on an attached bus) stay the bridge's face for the node and the simulated-time driver.  After
:meth:`BridgeCore.stream` the receive thread itself ticks at ``stream.rate_hz``, between frames
and right after a vehicle state, so no other thread runs Python at the bus rate and a state
never waits behind a streaming cycle (the bridge-added latency, ``benchmarks/bench_can.py``);
without the thread (:meth:`BridgeCore.attach`, simulated time) the caller ticks.

Stop logic: a stop request is *latched* (sent on every tick, engage withdrawn, streaming
stopped) on an abort, when the bus or the vehicle state is lost, the plan is lost or the MISC
logger falls silent (:mod:`can_bridge_node.misc_watch`) after the vehicle was engaged, when a
frame would break a safety limit (a reported vehicle position outside the test area too), and
at the end of the plan.  Only :meth:`BridgeCore.rearm` clears it.  The node turns the reported
stop into an ``abort`` message.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
import threading
import time
from typing import Any

import can

from can_bridge_node.buslink import BusLink, LinkHooks
from can_bridge_node.decoder import BusDecoder, DecodedState, KeypadEvent
from can_bridge_node.diagnostics import ERROR, OK, WARN, BridgeDiagnostics
from can_bridge_node.errors import SafetyError
from can_bridge_node.mapping import VehicleMapping, check_own_ids, load_mapping
from can_bridge_node.misc_watch import MiscWatch
from can_bridge_node.settings import (
    STREAM_PARAMS,
    SUPERVISION_PARAMS,
    BridgeSettings,
    StreamSettings,
)
from can_bridge_node.stoplatch import STOP_REASONS, StopLatch
from can_bridge_node.streamer import (
    BRIDGE_STATES,
    STATE_FRESH_S,
    FrameEncoder,
    PlanStreamer,
    plan_area_sha256,
)
from road2track_core import EventLevel, Status, TrackPlan

__all__ = ['BRIDGE_STATES', 'ERROR', 'OK', 'STATE_FRESH_S', 'STOP_REASONS', 'STREAM_PARAMS',
           'SUPERVISION_PARAMS', 'WARN', 'BridgeCore', 'BridgeSettings', 'DiagStatus',
           'StreamSettings']

#: One diagnostic status of the core (``road2track_core.status.Status``).
DiagStatus = Status
#: the counters of :attr:`BridgeCore.counts` (shared by its parts)
COUNTS = ('tx_frames', 'tx_errors', 'connects', 'reconnects', 'interface_down',
          'plans_accepted', 'plans_rejected', 'safety_violations', 'stops_latched',
          'callback_errors')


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
        self.on_state = self._guard(on_state)
        self.on_keypad = self._guard(on_keypad)
        self.on_frame = self._guard(on_frame) if on_frame is not None else None
        self.on_event, self.on_stop = self._guard(on_event), self._guard(on_stop)
        self.counts: Counter[str] = Counter(dict.fromkeys(COUNTS, 0))
        self.last_callback_error = ''
        self.last_rejection = ''
        #: the streaming lock: inputs, stop checks and a cycle's frames one at a time
        self._lock = threading.RLock()
        # one tick at a time (the receive thread's and a caller's, e.g. a stop request's): the
        # frames of one tick go on the bus before the next tick's, counters in order
        self._tick_lock = threading.Lock()
        self.link = BusLink(settings.bus, self.decoder, self.counts, self._link_hooks(),
                            settings.bus_silence_s, settings.reconnect_min_s,
                            settings.reconnect_max_s)
        self.streamer = PlanStreamer(settings, FrameEncoder())
        self.latch = StopLatch(self.counts, lambda level, text: self.on_event(level, text),
                               lambda reason, text: self.on_stop(reason, text))
        #: the MISC logger interlock (see :mod:`can_bridge_node.misc_watch`)
        self.misc = MiscWatch(settings.require_misc_logger, settings.misc_timeout_s)
        self.engaged = False
        self._was_engaged = False
        self.diag = BridgeDiagnostics(self)

    def _link_hooks(self) -> LinkHooks:
        # the callbacks are looked up at each call: a caller may replace on_state (simtime)
        return LinkHooks(state=lambda st: self.on_state(st),
                         keypad=lambda ev: self.on_keypad(ev),
                         frame=(lambda m, rx: self.on_frame(m, rx))
                         if self.on_frame is not None else None,
                         event=lambda level, text: self.on_event(level, text),
                         tick=self.tick, tick_failed=self._tick_failed,
                         supervise=self._supervise,
                         may_defer=lambda: self.latch.reason == 'none')

    def _guard(self, fn: Callable[..., None]) -> Callable[..., None]:
        """Wrap a user callback: an exception in it is counted, never kills the bus thread."""
        def call(*args: Any) -> None:
            try:
                fn(*args)
            except Exception as e:  # noqa: BLE001 - the bridge must keep supervising the bus
                self.counts['callback_errors'] += 1
                self.last_callback_error = f'{getattr(fn, "__name__", fn)}: {e!r}'
        return call

    def _tick_failed(self, e: Exception) -> None:
        self.counts['callback_errors'] += 1
        self.last_callback_error = f'tick: {e!r}'
        self.on_event(EventLevel.ERROR, f'streaming cycle failed: {e!r}')

    # -- the parts' state, as the node and the tests read it ---------------------------------
    @property
    def plan(self) -> TrackPlan | None:
        """The verified plan being streamed (None: none accepted yet)."""
        return self.streamer.plan

    @property
    def progress(self) -> int:
        """The plan index the vehicle has reached."""
        return self.streamer.progress

    @property
    def progress_source(self) -> str:
        """Where :attr:`progress` comes from: follower, pose, planner, held or none."""
        return self.streamer.progress_source

    @property
    def window_end(self) -> int:
        """The last plan index of the streamed window (-1: none yet)."""
        return self.streamer.window_end

    @property
    def stop_reason(self) -> str:
        """The latched stop reason (``'none'``: no stop)."""
        return self.latch.reason

    @property
    def stop_text(self) -> str:
        """What the latched stop is about."""
        return self.latch.text

    @property
    def was_engaged(self) -> bool:
        """True once the vehicle was engaged (until :meth:`rearm`)."""
        return self._was_engaged

    @property
    def connected(self) -> bool:
        """True while the bus is open and working."""
        return self.link.connected

    @property
    def sent_log(self) -> list[tuple[int, bytes]] | None:
        """Every frame sent, ``(can id, payload)``, once set to a list (tests, benchmarks)."""
        return self.link.sent_log

    @sent_log.setter
    def sent_log(self, log: list[tuple[int, bytes]] | None) -> None:
        self.link.sent_log = log

    @property
    def _thread(self) -> threading.Thread | None:
        """The receive thread (``benchmarks/bench_can.py`` reads its native id)."""
        return self.link.thread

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

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the receive thread (it opens the bus and keeps it open)."""
        self.link.start()

    def close(self) -> None:
        """Stop the receive thread and close the bus (safe twice)."""
        self.link.close()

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
        self.link.attach(bus)

    def poll(self, now: float | None = None, max_frames: int = 100000) -> int:
        """Handle every frame waiting on an attached bus, then supervise timeouts.

        :param now: the caller's monotonic time [s] (default ``time.monotonic()``).
        :returns: number of frames handled.
        """
        return self.link.poll(time.monotonic() if now is None else now, max_frames)

    def stream(self, on: bool) -> None:
        """Start (``on``) or stop streaming from the receive thread at ``stream.rate_hz``.

        The receive thread then calls :meth:`tick` itself, between frames: no other thread
        runs Python code at the bus rate, so nothing competes with a vehicle state for the
        interpreter (the node's executor only wakes for its topics and diagnostics).  Without a
        receive thread (:meth:`attach`) the caller ticks.
        """
        with self._tick_lock:
            self.link.set_stream(1.0 / self.settings.stream.rate_hz if on else None)

    # -- supervision --------------------------------------------------------------------------
    def _supervise(self, now: float) -> None:
        """After the link's supervision: a lost bus or a vehicle outside the area stops."""
        with self._lock:
            if not self._was_engaged or self.stop_reason != 'none':
                return
            if not self.link.vehicle_ok():
                self._latch('bus_lost', self.link.problem())
                return
            st, st_time = self.link.latest
            if st is not None and st.has_pose and now - st_time < STATE_FRESH_S:
                problem = self.settings.safety.pose_problem(
                    st.values['x_m'], st.values['y_m'], self.settings.pose_tolerance_m)
                if problem:
                    self.counts['safety_violations'] += 1
                    self._latch('safety_limit', problem)

    def _reports_progress(self) -> bool:
        """True if the mapping reads the follower's index or the vehicle's pose."""
        return 'follow_index' in self.mapping.fields or self.mapping.has_pose

    # -- inputs from the suite ----------------------------------------------------------------
    def reject_plan(self, reason: str) -> tuple[bool, str]:
        """Count a refused plan (also one refused before :meth:`offer_plan`, e.g. malformed).

        :returns: ``(False, reason)``; ``reason`` becomes the plan stream's last rejection.
        """
        self.counts['plans_rejected'] += 1
        self.last_rejection = reason
        self.on_event(EventLevel.ERROR, reason)
        return False, reason

    def offer_plan(self, plan: TrackPlan, area_sha256: str | None = None) -> tuple[bool, str]:
        """Verify a plan and make it the one streamed.

        The plan is accepted if its recomputed content hash (always checked) equals
        its ``sha256`` field (``declared_sha256``) and that equals the expected SHA-256; with no
        expected hash only if ``allow_unverified_plan``.  It must have been made for the
        bridge's test area: ``area_sha256`` (the message's; '' = the paper's rectangle; None =
        the plan's own ``area``) equal to ``settings.safety.area_sha256``.  A plan identical
        to the current one is a no-op.  While the vehicle is engaged a different plan is
        always rejected.

        :returns: ``(accepted, reason)``.
        """
        area = plan_area_sha256(plan, area_sha256)
        with self._lock:
            current = self.plan
            if current is not None and plan.declared_sha256 == current.sha256 and \
                    area == self.streamer.plan_area_sha256:
                return True, 'same plan as the one loaded'
            reason = self.streamer.refusal(plan, area, self.engaged)
            if reason:
                return self.reject_plan(reason)
            self.streamer.load(plan, area)
            self.counts['plans_accepted'] += 1
            self.on_event(EventLevel.INFO, f'plan {plan.plan_id!r} ({len(plan)} points, SHA-256 '
                              f'{plan.sha256[:12]}..., area {area[:12]}...) accepted')
            return True, 'accepted'

    def on_target(self, index: int, now: float | None = None) -> None:
        """The planner's current target index (``plan/target``): arms engagement."""
        with self._lock:
            self.streamer.on_target(index, time.monotonic() if now is None else now)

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
            if self.latch.open:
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
            old = self.latch.clear()
            self.engaged = self._was_engaged = False
            # resume where the vehicle stopped: keep the progress, stream the window afresh
            self.streamer.resume()
            self.on_event(EventLevel.INFO,
                          f'stop ({old}) cleared by the operator; waiting to engage')
            return f'stop {old!r} cleared'

    def _latch(self, reason: str, text: str, echo: bool = True) -> None:
        if self.latch.open:
            self.engaged = False
            self.latch.latch(reason, text, echo)

    # -- the streaming cycle ------------------------------------------------------------------
    def tick(self, now: float | None = None) -> list[tuple[int, bytes]]:
        """Build and send this cycle's frames (path window, command, heartbeat).

        :returns: the ``(can id, payload)`` frames sent (or attempted while the bus is down).
        """
        with self._tick_lock:
            return self._tick(time.monotonic() if now is None else now)

    def _tick(self, now: float) -> list[tuple[int, bytes]]:
        streamer = self.streamer
        frames: list[tuple[int, bytes]] = []
        with self._lock:
            plan = streamer.plan
            armed = streamer.armed(now)
            if plan is not None:
                streamer.update_progress(now, self.link.latest, self._reports_progress())
            if self.stop_reason == 'none':
                self._stop_checks(plan, armed)
            misc_problem = self._misc_interlock()
            self.engaged = (plan is not None and self.stop_reason == 'none' and armed
                            and self.link.vehicle_ok() and not misc_problem)
            if self.engaged:
                self._was_engaged = True
                try:
                    frames += streamer.path_frames()
                except SafetyError as e:
                    frames = []
                    self._safety_stop(str(e))
            frame, problem = streamer.command_frame(self.engaged, self.stop_reason)
            if problem:
                self._safety_stop(problem)
            frames.append(frame)
            frames += streamer.heartbeat_frames(now, self.state)
        self.link.send(frames)
        return frames

    def _stop_checks(self, plan: TrackPlan | None, armed: bool) -> None:
        """Latch the stop this cycle calls for, if any (none is latched yet)."""
        if not self._was_engaged:
            return
        if not self.link.vehicle_ok():
            self._latch('bus_lost', self.link.problem())
        elif not armed and self.streamer.planner_finished():
            # the planner streamed the plan to its last point and stopped, as it does;
            # the car, a little behind, is stopped as at a normal finish
            self._latch('plan_end', f'end of plan {plan.plan_id!r}: the planner '
                                    'finished streaming', echo=False)
        elif not armed:
            self._latch('plan_lost', f'no plan/target from the planner for '
                                     f'{self.settings.target_timeout_s:g} s')
        elif self.streamer.at_end():
            # a normal finish: stop the vehicle, but it is not an abort of the run
            self._latch('plan_end', f'end of plan {plan.plan_id!r} reached', echo=False)

    def _safety_stop(self, text: str) -> None:
        self.counts['safety_violations'] += 1
        self._latch('safety_limit', text)

    # -- status -------------------------------------------------------------------------------
    def latency_ms(self) -> dict[str, str]:
        """Latency percentiles over the last 500 vehicle states [ms] (see the diagnostics)."""
        return self.diag.latency_ms()

    def diagnostics(self) -> list[DiagStatus]:
        """Return the bridge's diagnostic statuses (bus, vehicle state, plan stream, MISC)."""
        return self.diag.statuses()
