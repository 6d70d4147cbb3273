"""ROS 2 node of the MISC logger: parameters in, ratings/prompts/NDRT/abort/session out.

The rules live in :mod:`misc_logger_node.session` (no rclpy); this node feeds it the keyboard
(terminal UI), ``misc/keypad`` and the ``misc/submit`` service, ticks it at ``tick.rate_hz``, and
turns its events into messages, beeps, log lines and the run's files.
"""

import os
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from std_srvs.srv import Trigger

from misc_logger_node.beep import Beeper
from misc_logger_node.output import RunRecorder
from misc_logger_node.session import (
    CHANNEL_KEYPAD,
    CHANNEL_SERVICE,
    LOGGER_PARAMS,
    ROLE_PROMPT,
    SESSION_PARAMS,
    ConfigError,
    Event,
    LoggerSettings,
    MiscSession,
    NodeClock,
    SessionMeta,
    SystemClock,
)
from misc_logger_node.tui import TerminalUI, render
from motion_sickness import END_ABORT, END_STOP_KEY, SERIES_PARAMS
from road2track_core import AbortSource, EventLevel, Level, Param
from road2track_interfaces.msg import Abort, MiscPrompt, MiscRating, NdrtCount, SessionInfo
from road2track_interfaces.srv import SubmitMisc
from road2track_ros import check_ranges, declare_all, names, qos
from road2track_ros.clock import node_clock, uses_sim_time
from road2track_ros.diagnostics import Diagnostics
from road2track_ros.node_main import run_node

PARAMS = [
    *SESSION_PARAMS,  # misc_logger_node.session: SessionMeta checks the numbers
    *SERIES_PARAMS,  # prompt.period_s, prompt.window_s, stop.level: SeriesConfig checks them
    *LOGGER_PARAMS,  # misc_logger_node.session: LoggerSettings checks them
    Param('output.dir', '~/road2track/misc', 'Directory for the run files (event log, series '
          'CSV, summary CSV/JSON); created if missing.', read_only=True),
    Param('ui.mode', 'auto', 'Terminal UI: auto (if stdin and stdout are a terminal), terminal '
          '(required), none.', read_only=True),
    Param('beep.mode', 'auto', 'Prompt beep: auto (audio player if present, else terminal '
          'bell), sound, bell, none.', read_only=True),
    Param('beep.command', '', 'Player command with {wav}, e.g. "paplay --device=cabin {wav}"; '
          'empty = first of paplay, pw-play, aplay, afplay.', read_only=True),
    Param('beep.wav', '', 'WAV file for the beep; empty = a generated 880 Hz tone.',
          read_only=True),
    Param('run.autostart', True, 'Start the run when the node starts; false = on Enter in the '
          'terminal UI.', read_only=True),
    Param('run.exit_on_end', False, 'Shut the node down once the run has ended and its files '
          'are written.', read_only=True),
    Param('tick.rate_hz', 20.0, 'Rate of the session update (prompts, key handling) [Hz].',
          read_only=True, min_value=2.0, max_value=200.0),
]

#: Diagnostics: the status is ``'misc_logger: session'`` (road2track_ros.diagnostics).
COMPONENT, DIAG_TASK = 'misc_logger', 'session'

#: The heartbeat on ``misc/heartbeat`` (the session message) this often [s, wall clock]: the
#: CAN bridge drives only while it beats (can_bridge_node.misc_watch, engage.misc_timeout_s).
HEARTBEAT_PERIOD_S = 0.2

#: ``ui.mode`` values ('on'/'off' would be parsed as booleans by ``-p name:=value``).
UI_MODES = ('auto', 'terminal', 'none')

_ROLE_TO_SOURCE = {ROLE_PROMPT: MiscRating.SOURCE_PROMPT}


def settings_from(v: dict) -> tuple[LoggerSettings, SessionMeta]:
    """Return the session rules and the run's metadata from the declared parameters ``v``.

    :raises ConfigError: a required parameter is missing or a value is invalid.
    """
    if not v['session.participant_id']:
        raise ConfigError('session.participant_id is required (e.g. -p '
                          'session.participant_id:=P07)')
    if not v['session.condition']:
        raise ConfigError('session.condition is required, one of '
                          f'{list(v["session.conditions"])}')
    settings = LoggerSettings(
        period_s=v['prompt.period_s'], window_s=v['prompt.window_s'],
        stop_level=v['stop.level'], debounce_s=v['input.debounce_s'],
        chord_s=v['input.chord_s'], stop_confirm_s=v['stop.confirm_s'],
        clock_jump_threshold_s=v['clock.jump_threshold_s'],
        stall_threshold_s=v['clock.stall_threshold_s'])
    meta = SessionMeta(
        participant_id=v['session.participant_id'], condition=v['session.condition'],
        session_number=v['session.session_number'],
        planned_duration_s=v['session.planned_duration_s'], run_id=v['session.run_id'],
        participant_id_pattern=v['session.participant_id_pattern'],
        conditions=tuple(v['session.conditions']))
    return settings, meta


def _check_ui(ui_mode: str) -> tuple[str, bool]:
    """Return ``ui.mode`` and whether stdin and stdout are a terminal.

    :raises ConfigError: an unknown mode, or ``terminal`` without a terminal.
    """
    if ui_mode not in UI_MODES:
        raise ConfigError(f'ui.mode: expected one of {list(UI_MODES)}, got {ui_mode!r}')
    try:
        tty_ok = os.isatty(sys.stdin.fileno()) and os.isatty(sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):   # stdin/stdout closed or replaced
        tty_ok = False
    if ui_mode == 'terminal' and not tty_ok:
        raise ConfigError('ui.mode terminal: stdin and stdout must be a terminal (run it in '
                          'one, or set ui.mode:=none and use misc/keypad or misc/submit)')
    return ui_mode, tty_ok


class MiscLoggerNode(Node):
    """The MISC logger node (see the package README for topics and parameters)."""

    def __init__(self) -> None:
        super().__init__('misc_logger')
        self._params = {p.name: p for p in PARAMS}
        try:
            v = declare_all(self, PARAMS)
        except (InvalidParameterTypeException, InvalidParameterValueException) as e:
            raise ConfigError(str(e)) from e
        self.add_on_set_parameters_callback(lambda ch: check_ranges(self._params, ch))
        self._ui = None
        self._beeper = None
        self._recorder = None
        self._session = None
        self._closed = False
        self._sim_time = uses_sim_time(self)
        if self._sim_time:
            self._wait_for_clock()
        self._alert = ''
        self._own_aborts: set[tuple[int, int, str]] = set()
        settings, meta = settings_from(v)
        meta = meta.with_run_id(self.get_clock().now().nanoseconds * 1e-9)
        self._exit_on_end = v['run.exit_on_end']
        ui_mode, tty_ok = _check_ui(v['ui.mode'])
        self._make_beeper(v)
        try:
            # Files last: a configuration error must not leave a run id behind.
            self._recorder = RunRecorder(v['output.dir'], settings,
                                         on_error=self._file_error)
            self._recorder.bind(meta)
            if ui_mode == 'terminal' or (ui_mode == 'auto' and tty_ok):
                self._ui = TerminalUI(sys.stdin.fileno(), sys.stdout.fileno())
        except BaseException:
            self.close()
            raise

        self._create_interfaces(meta, settings)
        self._tick_count = 0
        self._tick_rate = v['tick.rate_hz']
        self.create_timer(1.0 / self._tick_rate, self._on_tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self._pub_session.publish(self._session_msg)
        self.get_logger().info(
            f'MISC logger for {meta.participant_id} ({meta.condition}, session '
            f'{meta.session_number}), run {meta.run_id}; files in {self._recorder.folder}; '
            f'{self._beep_note}; terminal UI {"on" if self._ui else "off"}')
        if v['run.autostart']:
            self._session.start()
        self._redraw()

    # -- helpers ---------------------------------------------------------------------------
    def _create_interfaces(self, meta: SessionMeta, settings: LoggerSettings) -> None:
        """Create the publishers, the session and its inputs (subscriptions, services)."""
        self._pub_rating = self.create_publisher(MiscRating, names.MISC_RATING, qos.EVENTS)
        self._pub_prompt = self.create_publisher(MiscPrompt, names.MISC_PROMPT, qos.EVENTS)
        self._pub_ndrt = self.create_publisher(NdrtCount, names.NDRT_COUNT, qos.EVENTS)
        self._pub_abort = self.create_publisher(Abort, names.ABORT, qos.EVENTS)
        self._pub_session = self.create_publisher(SessionInfo, names.SESSION, qos.LATCHED)
        self._pub_heartbeat = self.create_publisher(SessionInfo, names.MISC_HEARTBEAT,
                                                    qos.STATUS)
        # the same executor as the session's tick: a hung logger stops beating. A steady timer:
        # liveness is wall-clock time, also while a simulated /clock is paused or fast
        self.create_timer(HEARTBEAT_PERIOD_S, self._heartbeat,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._diag = Diagnostics(self, COMPONENT)
        # the car: the machine's monotonic clock for prompts; simulation: the ROS clock
        clock = NodeClock(node_clock(self)) if self._sim_time else SystemClock()
        self._session = MiscSession(meta, settings, clock=clock,
                                    sinks=[self._recorder, self._on_event])
        self._session_msg = SessionInfo(**meta.to_dict())
        self._node_start_s = time.time()
        self.create_subscription(MiscRating, names.MISC_KEYPAD, self._on_keypad, qos.EVENTS)
        self.create_subscription(Abort, names.ABORT, self._on_abort, qos.EVENTS)
        self.create_service(SubmitMisc, names.MISC_SUBMIT, self._on_submit)
        self.create_service(Trigger, names.MISC_COUNT_NDRT, self._on_count_ndrt)

    def _make_beeper(self, v: dict) -> None:
        """Create the prompt beeper from the ``beep.*`` parameters (BeepError if unusable)."""
        self._beep_note = ''
        self._beeper = Beeper(v['beep.mode'], bell=self._bell, command=v['beep.command'],
                              wav=v['beep.wav'], on_message=self._beep_message)
        self._beep_note = ('beep: ' + ('audio ' + self._beeper.argv[0] if self._beeper.uses_sound
                                       else 'none' if v['beep.mode'] == 'none'
                                       else 'terminal bell'))

    def _wait_for_clock(self, timeout_s: float = 120.0) -> None:
        """Simulated time: wait for the first ``/clock`` (run time and run id start there)."""
        end = time.monotonic() + timeout_s
        while self.get_clock().now().nanoseconds == 0:
            if time.monotonic() > end:
                raise ConfigError(f'use_sim_time: no /clock within {timeout_s:g} s (start the '
                                  'clock source, e.g. ros2 run vehicle_sim_node clock_node)')
            rclpy.spin_once(self, timeout_sec=0.05)

    def _bell(self) -> None:
        if self._ui is not None:
            self._ui.bell()
            return
        try:
            sys.stderr.write('\a')
            sys.stderr.flush()
        except (OSError, ValueError):
            pass

    def _file_error(self, text: str) -> None:
        # Not a session notice: that would be written to the failing file again.
        self.get_logger().error(text)
        self._alert = f'FILE ERROR: {text}'

    def _beep_message(self, text: str) -> None:
        self.get_logger().warning(text)
        if self._session is not None:
            self._session.notice('warning', text)
        self._beep_note = 'beep: ' + text

    def _header(self, msg, frame_id: str = '') -> None:
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = frame_id

    def _publish(self, pub, msg) -> None:
        if not self.context.ok():
            return      # shutting down (Ctrl-C, SIGTERM): the files still get everything
        try:
            pub.publish(msg)
        except Exception as e:  # noqa: BLE001 - context shut down while closing
            self.get_logger().error(f'could not publish on {pub.topic_name}: {e}')

    def _redraw(self) -> None:
        if self._ui is not None and self._session is not None:
            self._ui.draw(render(self._session, beep_note=self._beep_note, alert=self._alert))

    # -- session events -> messages ----------------------------------------------------------
    def _on_event(self, ev: Event) -> None:
        try:
            self._handle_event(ev)
        except Exception as e:  # noqa: BLE001 - never lose the run over a display/publish bug
            self.get_logger().error(f'handling the {ev.kind} event {ev.text!r} failed: '
                                    f'{type(e).__name__}: {e} (the event is in the event log)')

    def _handle_event(self, ev: Event) -> None:
        log = self.get_logger()
        t = ev.run_time_s if ev.run_time_s is not None else 0.0
        if ev.kind == 'start':
            self._session_msg.state = 'running'
            self._publish(self._pub_session, self._session_msg)
            log.info(ev.text)
        elif ev.kind in ('prompt', 'rating', 'ndrt', 'abort'):
            self._publish_event(ev, t)
        elif ev.kind == 'external_abort':
            log.warning(f'run ended by an abort from {ev.source}: {ev.text}')
        elif ev.kind == 'end':
            self._on_end(ev)
        elif ev.kind == 'notice':
            # One call site per severity: rclpy refuses a severity change at one call site.
            if ev.level == EventLevel.ERROR:
                log.error(ev.text)
            elif ev.level == EventLevel.WARNING:
                log.warning(ev.text)
            else:
                log.info(ev.text)
        self._redraw()

    def _publish_event(self, ev: Event, t: float) -> None:
        """Publish a prompt, rating, NDRT or abort event as its message (and log it)."""
        log = self.get_logger()
        if ev.kind == 'prompt':
            msg = MiscPrompt(minute_index=ev.minute, run_time_s=t, window_s=ev.window_s,
                             session=self._session_msg)
            self._header(msg)
            self._publish(self._pub_prompt, msg)
            self._beeper.beep()
            log.info(ev.text)
        elif ev.kind == 'rating':
            msg = MiscRating(value=ev.value,
                             source=_ROLE_TO_SOURCE.get(ev.role, MiscRating.SOURCE_SELF_REPORT),
                             run_time_s=t, minute_index=max(0, ev.minute or 0),
                             channel=ev.channel or '', session=self._session_msg)
            self._header(msg, ev.channel or '')
            self._publish(self._pub_rating, msg)
            log.info(f'{ev.text} at {t:.1f} s')
        elif ev.kind == 'ndrt':
            msg = NdrtCount(count=ev.count, run_time_s=t, session=self._session_msg)
            self._header(msg, ev.channel or '')
            self._publish(self._pub_ndrt, msg)
            log.info(f'{ev.text} at {t:.1f} s')
        else:
            msg = Abort(source=int(AbortSource.from_key(ev.source, AbortSource.OPERATOR)),
                        reason=ev.text, session=self._session_msg)
            self._header(msg)
            self._own_aborts.add((msg.header.stamp.sec, msg.header.stamp.nanosec, msg.reason))
            self._publish(self._pub_abort, msg)
            log.warning(f'ABORT: {ev.text}')

    def _on_end(self, ev: Event) -> None:
        s = ev.summary
        # The latched session now says how the run ended (recorded, relayed, reported).
        self._session_msg.state = s.outcome
        self._session_msg.end_reason = s.end_reason
        self._publish(self._pub_session, self._session_msg)
        self.get_logger().info(
            f'{ev.text}: MISC_max {s.misc_max}, time to MISC_max {s.time_to_misc_max_s} s, '
            f'NDRT {s.ndrt_count}; files '
            f'{", ".join(str(p) for p in self._recorder.paths.values())}')
        self._publish_diagnostics()
        if self._exit_on_end:
            rclpy.try_shutdown()

    # -- inputs ----------------------------------------------------------------------------
    def _key_time(self, t: float) -> float | None:
        """The terminal's key time (machine monotonic) or, in simulated time, now."""
        return None if self._sim_time else t

    def _on_tick(self) -> None:
        if self._ui is not None:
            for key, t in self._ui.drain():
                self._session.key(key, at=self._key_time(t))
        self._session.tick()
        self._beeper.poll()
        self._tick_count += 1
        if self._tick_count % max(1, int(self._tick_rate / 5)) == 0:
            self._redraw()

    def _heartbeat(self) -> None:
        """Tell the bridge this logger is alive and applies the stop rule."""
        self._publish(self._pub_heartbeat, self._session_msg)

    def _stale(self, info, what: str) -> bool:
        """True (with a notice) if a message was published before this node started.

        Keypad ratings and aborts are transient local: a new logger would otherwise be handed
        the last run's messages. The DDS source time stamp (the publisher's clock when it
        published; one clock on the vehicle PC) tells them apart.
        """
        src_ns = info.get('source_timestamp', 0) if isinstance(info, dict) else 0
        t = src_ns * 1e-9
        if 0.0 < t < self._node_start_s - 1.0:
            self._session.notice('warning', f'{what} published {self._node_start_s - t:.1f} s '
                                            'before the logger started: ignored (a stale '
                                            'message replayed by a transient-local publisher)')
            return True
        return False

    def _on_keypad(self, msg: MiscRating, info: dict) -> None:
        what = f'keypad MISC {msg.value}'
        if msg.session.run_id and msg.session.run_id != self._session.meta.run_id:
            self._session.notice('warning', f'{what} for another run ({msg.session.run_id}) '
                                            'ignored')
            return
        if self._stale(info, what):
            return
        self._session.submit(int(msg.value), CHANNEL_KEYPAD)

    def _on_submit(self, request: SubmitMisc.Request, response: SubmitMisc.Response):
        if request.source == MiscRating.SOURCE_CARRIED:
            response.accepted = False
            response.message = ('source SOURCE_CARRIED refused: carried values are made by '
                                'the series rules, never entered')
            self._session.notice(EventLevel.ERROR,
                                 f'service MISC {request.value}: {response.message}')
            return response
        if request.source > MiscRating.SOURCE_CARRIED:
            response.accepted = False
            response.message = (f'source {request.source} refused: expected a '
                                'MiscRating.SOURCE_* value 0-3')
            self._session.notice(EventLevel.ERROR,
                                 f'service MISC {request.value}: {response.message}')
            return response
        channel = CHANNEL_KEYPAD if request.source == MiscRating.SOURCE_KEYPAD \
            else CHANNEL_SERVICE
        response.accepted, response.message = self._session.submit(int(request.value), channel)
        return response

    def _on_count_ndrt(self, _request: Trigger.Request, response: Trigger.Response):
        # the same count as the keyboard's n / space, from a program (video player, keypad)
        s = self._session
        reason = '' if s.running else s.not_running_reason()
        response.success = s.ndrt(CHANNEL_SERVICE)
        response.message = (f'NDRT count {s.ndrt_count}' if response.success
                            else f'NDRT event not counted: {reason}')
        return response

    def _on_abort(self, msg: Abort, info: dict) -> None:
        if (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.reason) in self._own_aborts:
            return      # our own abort, heard back

        sender = AbortSource.label_of(msg.source)
        if msg.session.run_id and msg.session.run_id != self._session.meta.run_id:
            self._session.notice('warning', f'abort from {sender} for another run '
                                             f'({msg.session.run_id}) ignored: {msg.reason}')
            return
        if self._stale(info, f'abort from {sender}'):
            return
        end_reason = END_STOP_KEY if msg.source == Abort.SOURCE_STOP_KEY else END_ABORT
        self._session.external_abort(sender, msg.reason, end_reason)

    def _publish_diagnostics(self) -> None:
        s = self._session
        if s is None:
            return
        recent = [e for e in s.notices[-10:] if e.level in (EventLevel.WARNING, EventLevel.ERROR)
                  and e.run_time_s is not None and s.run_time() is not None
                  and s.run_time() - e.run_time_s < 10.0]
        level = Level.ERROR if self._alert else Level.WARN if recent else Level.OK
        if s.ended:
            state, text = 'ended', f'ended: {s.end_event.summary.outcome} ' \
                                   f'({s.end_event.end_reason})'
        elif s.running:
            state, text = 'running', f'running, minute {s.current_minute()}'
        else:
            state, text = 'waiting', 'waiting for the start'
        last = s.last_rating.value if s.last_rating else None
        message = (f'{text}; last MISC {last if last is not None else "-"}'
                   + (f'; {self._alert}' if self._alert else '')
                   + (f'; {recent[-1].text}' if recent else ''))
        self._diag.publish(self._diag.status(DIAG_TASK, level, message, {
            'run_id': s.meta.run_id, 'state': state,
            'run_time_s': f'{s.run_time() or 0.0:.1f}', 'ratings': len(s.ratings),
            'prompts': len(s.prompt_times), 'ndrt_count': s.ndrt_count, 'last_misc': last,
            'output_dir': self._recorder.folder, 'file_errors': self._recorder.errors},
            hardware_id=s.meta.participant_id))

    def close(self) -> None:
        """End a running run (files written, outcome incomplete) and restore the terminal."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._session is not None:
                if self._ui is not None:
                    for key, t in self._ui.drain():
                        self._session.key(key, at=self._key_time(t))
                self._session.shutdown()
        finally:
            if self._ui is not None:
                self._ui.close()
            if self._beeper is not None:
                self._beeper.close()
            if self._recorder is not None:
                self._recorder.close()

    def destroy_node(self) -> None:
        """Close (if not done) and destroy."""
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the MISC logger node."""
    return run_node(MiscLoggerNode, args, node_name='misc_logger', sole_session=True)


if __name__ == '__main__':
    sys.exit(main())
