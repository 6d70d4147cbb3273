"""ROS 2 recorder node: every (or the chosen) topic to one crash-safe rosbag2 bag (MCAP) per run.

Topics are discovered every ``discovery.interval_s`` and subscribed raw (the CDR bytes are
written as they came) with QoS matched to their publishers: reliable if every publisher is,
transient local if every publisher is (so the latched ``plan`` and ``session`` are recorded even
when they were published before the recorder started). The writing, crash safety, splitting and
back-pressure accounting live in :mod:`recorder_node.recorder` (no rclpy); this node feeds it,
fills the session metadata from its parameters and the ``session`` topic, collects the other
nodes' parameters into ``road2track.parameters``, and reports on ``/diagnostics``.
"""

from __future__ import annotations

from functools import partial
import importlib
import sys
import time
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from recorder_node import recorder as core
from road2track_core import EventLevel, Level, Param, settings_kwargs
from road2track_core import io as mcap_io
from road2track_core.io import bag
from road2track_interfaces.msg import Plan, SessionInfo
from road2track_ros import declare_all, names
from road2track_ros.clock import uses_sim_time
from road2track_ros.diagnostics import Diagnostics
from road2track_ros.node_main import run_node

PARAMS = [
    Param('output.path', '', 'rosbag2 bag directory to write (metadata.yaml and '
          '<bag>_0.mcap, <bag>_1.mcap, ... splits); empty = recordings/road2track_<UTC start> '
          'below the working directory. A path ending in .mcap writes a loose MCAP file '
          '(splits run_000.mcap, ...)', read_only=True),
    Param('topics', [''], 'Topics to record (names or re:<regex>); empty = every topic.',
          read_only=True),
    Param('exclude_topics', [''], 'Topics never recorded (names or re:<regex>).',
          read_only=True),
    Param('include_hidden_topics', False, 'Also record hidden topics (a name part starting '
          'with _).', read_only=True),
    Param('discovery.interval_s', 1.0, 'How often new topics and nodes are looked for [s].',
          read_only=True, min_value=0.05, max_value=60.0),
    Param('qos.depth', 10000, 'Subscription queue depth (at least the publisher\'s) '
          '[messages]; deep, so that a moment without CPU does not overflow it (DDS keeps '
          'the queue in its own threads).', read_only=True, min_value=1, max_value=1_000_000),
    *core.SETTINGS_PARAMS,  # storage.*, queue.*: declared, checked and mapped from one row
    Param('session.participant_id', '', 'Participant id for the session metadata (the '
          'session topic, if published, is used where this is empty).', read_only=True),
    Param('session.condition', '', 'Condition: on-road, test-track or generated.',
          read_only=True),
    Param('session.session_number', 0, 'Session number of the participant (0 = unknown).',
          read_only=True, min_value=0, max_value=100_000),
    Param('session.run_id', '', 'Run id for the session metadata.', read_only=True),
    Param('session.planned_duration_s', 0.0, 'Planned ride length [s] (0 = unknown).',
          read_only=True, min_value=0.0, max_value=1e6),
    Param('parameters.collect', True, 'Ask every other node for its parameters once and '
          'write them into the road2track.parameters metadata.', read_only=True),
    Param('diagnostics.period_s', 1.0, 'Status on /diagnostics this often [s].',
          read_only=True, min_value=0.1, max_value=60.0),
    Param('status.log_period_s', 0.0, 'Log a one-line status this often [s]; 0 = never.',
          read_only=True, min_value=0.0, max_value=3600.0),
]

#: Take at most this many messages of one topic in a row (keeps the other topics served).
DRAIN_MAX = 5000
#: The taker thread sleeps this long when no topic had a message [s] ...
POLL_S = 0.001
#: ... doubling while nothing comes, up to this [s].
POLL_MAX_S = 0.008


def _never_called(msg: Any) -> None:
    """Stand-in callback: the recorder's subscriptions are taken by :class:`_Taker`."""


def _message_class(type_name: str) -> type:
    """Return the Python class of ``pkg/msg/Type`` (ImportError/AttributeError if missing)."""
    pkg, kind, name = mcap_io.normalize_type(type_name).split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _qos_dict(profile: Any) -> dict[str, Any]:
    """Return a rclpy QoSProfile as the dict :func:`mcap_io.qos_profiles_yaml` takes."""
    def dur(d: Any) -> tuple[int, int]:
        ns = int(getattr(d, 'nanoseconds', 0))
        return ns // 1_000_000_000, ns % 1_000_000_000

    return {
        'history': 'keep_all' if profile.history == HistoryPolicy.KEEP_ALL else 'keep_last',
        'depth': profile.depth,
        'reliability': ('reliable' if profile.reliability == ReliabilityPolicy.RELIABLE
                        else 'best_effort'),
        'durability': ('transient_local' if profile.durability
                       == DurabilityPolicy.TRANSIENT_LOCAL else 'volatile'),
        'deadline': dur(profile.deadline), 'lifespan': dur(profile.lifespan),
        'liveliness_lease_duration': dur(profile.liveliness_lease_duration),
    }


def _parameter_value(value: Any) -> Any:
    """Return the Python value of an ``rcl_interfaces/ParameterValue``."""
    t = value.type
    fields = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
              5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
              8: 'double_array_value', 9: 'string_array_value'}
    if t not in fields:
        return ''
    v = getattr(value, fields[t])
    return list(v) if t >= 5 else v


class _Taker:
    """Take raw messages from the recorder's subscriptions in one thread, in batches.

    An rclpy executor costs far more per wake-up than taking a message does, and at 20 kHz it
    wakes up for nearly every message. The subscriptions therefore live on a helper node that
    no executor spins; this thread takes whatever has arrived on every topic, then sleeps
    :data:`POLL_S` when there was nothing (doubling up to :data:`POLL_MAX_S` while the graph
    stays quiet).

    :param put: ``put(topic, cdr_bytes, log_time_ns, publish_time_ns)``.
    :param on_special: topics whose bytes are first handed to a callback (the session, the
        plan); a callback returning False refuses the message: it is not recorded.
    :param now_ns: the receive time [ns] (the system clock; the node clock with simulated
        time, which is 0 until the first ``/clock``: nothing is taken before it, the messages
        wait in the subscriptions' queues).
    """

    def __init__(self, put: Any, on_special: dict[str, Any],
                 on_lost: Any = None, now_ns: Any = time.time_ns) -> None:
        import threading

        self._now_ns = now_ns
        self._put = put
        self._special = on_special
        self._on_lost = on_lost
        self._subs: tuple[tuple[str, Any], ...] = ()
        self._lost_events: tuple[tuple[str, Any], ...] = ()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='recorder-taker', daemon=True)
        self._thread.start()

    def add(self, topic: str, sub: Any) -> None:
        """Start taking from ``sub`` (copy-on-write: the thread never sees a half update)."""
        self._subs = (*self._subs, (topic, sub))
        if self._on_lost is None:
            return
        try:  # the middleware's "message lost" status of this subscription, polled below
            from rclpy.event_handler import QoSSubscriptionEventType
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

            with sub.handle:
                event = _rclpy.EventHandle(
                    sub.handle, QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST)
        except Exception:  # noqa: BLE001 - an RMW without the event: nothing to poll
            return
        self._lost_events = (*self._lost_events, (topic, event))

    def _poll_lost(self) -> None:
        for topic, event in self._lost_events:
            try:
                with event:
                    status = event.take_event()
            except Exception:  # noqa: BLE001 - destroyed at shutdown
                continue
            change = getattr(status, 'total_count_change', 0) if status is not None else 0
            if change > 0:
                self._on_lost(topic, int(change))

    def _run(self) -> None:
        put, now_ns = self._put, self._now_ns
        idle = POLL_S
        next_lost_poll = time.monotonic() + 0.5
        while not self._stop.is_set():
            if self._lost_events and time.monotonic() >= next_lost_poll:
                next_lost_poll = time.monotonic() + 0.5
                self._poll_lost()
            if now_ns() <= 0:  # simulated time before the first /clock: wait for it
                self._stop.wait(POLL_MAX_S)
                continue
            got = 0
            for topic, sub in self._subs:
                special = self._special.get(topic)
                handle, msg_type = sub.handle, sub.msg_type
                n = 0
                try:
                    with handle:
                        take = handle.take_message
                        while n < DRAIN_MAX:
                            msg = take(msg_type, True)
                            if msg is None:
                                break
                            n += 1
                            if special is not None and special(msg[0]) is False:
                                continue  # refused (another run's session or plan)
                            put(topic, msg[0], now_ns(), msg[1].get('source_timestamp'))
                except Exception:  # noqa: BLE001 - a destroyed subscription at shutdown
                    if self._stop.is_set():
                        return
                    raise
                got += n
            if got:
                idle = POLL_S
            else:  # back off while the graph is quiet; the deep queues absorb the wait
                self._stop.wait(idle)
                idle = min(idle * 2, POLL_MAX_S)

    def close(self) -> None:
        """Stop taking; safe twice."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)


class RecorderNode(Node):
    """Subscribe to the graph's topics and hand their CDR bytes to :class:`McapRecorder`."""

    def __init__(self, overrides: dict[str, Any] | None = None,
                 node_name: str = 'recorder') -> None:
        super().__init__(node_name, parameter_overrides=[
            Parameter(k, value=v) for k, v in (overrides or {}).items()])
        # The writer thread must not keep the subscriptions waiting for the GIL for the
        # default 5 ms (a 20 kHz stream with a 200-deep queue has 10 ms of slack).
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))
        v = declare_all(self, PARAMS)
        self._values = v
        self._include = [t for t in v['topics'] if t]
        self._exclude = [t for t in v['exclude_topics'] if t]
        self._hidden = bool(v['include_hidden_topics'])
        self._depth = int(v['qos.depth'])
        output = v['output.path'] or str(core.default_output_path())
        settings = core.RecorderSettings(output=output,
                                         **settings_kwargs(core.SETTINGS_PARAMS, v))
        self._set_session(v)
        metadata = self._metadata(v, settings)
        self._rec = core.McapRecorder(settings, metadata=metadata, on_event=self._on_event)
        self._subs: dict[str, Any] = {}
        self._raw_node = Node(f'{node_name}_subscriptions', context=self.context,
                              namespace=self.get_namespace(), enable_rosout=False,
                              start_parameter_services=False)
        self._skipped: set[str] = set()
        self._session_topic = self.resolve_topic_name(names.SESSION)
        self._identity = core.RunIdentity()  # one session, one plan per run (from the topics)
        self._collect = bool(v['parameters.collect'])
        self._asked: set[str] = {self.get_fully_qualified_name(),
                                 self._raw_node.get_fully_qualified_name()}
        self._ask_rounds: dict[str, int] = {}
        clock = self.get_clock()
        self._taker = _Taker(self._rec.put, {self._session_topic: self._on_session,
                                             self.resolve_topic_name(names.PLAN): self._on_plan},
                             on_lost=self._rec.note_lost_upstream,
                             now_ns=(lambda: clock.now().nanoseconds) if uses_sim_time(self)
                             else time.time_ns)
        self._diag = Diagnostics(self, 'recorder')  # status 'recorder: recording'
        self._last_stats = self._rec.stats()
        self._last_stats_t = time.monotonic()
        self._rate = 0.0
        self._discover()
        self._start_timers(v)
        self.get_logger().info(f'recording to {self._rec.current_file} '
                               f'({"all topics" if not self._include else self._include})')

    def _set_session(self, v: dict[str, Any]) -> None:
        """The session record from the ``session.*`` parameters (a new condition: warned)."""
        self._session_params = {
            'participant_id': v['session.participant_id'], 'condition': v['session.condition'],
            'session_number': int(v['session.session_number']), 'run_id': v['session.run_id'],
            'planned_duration_s': float(v['session.planned_duration_s'])}
        if self._session_params['condition'] and (
                self._session_params['condition'] not in core.CONDITIONS):
            self.get_logger().warn(
                f'session.condition {self._session_params["condition"]!r} is none of '
                f'{", ".join(core.CONDITIONS)}; recorded as given')
        self._start_utc = core.utc_now_iso()
        self._session = core.session_record(**self._session_params,
                                            start_time_utc=self._start_utc)

    def _metadata(self, v: dict[str, Any], settings: Any) -> dict[str, dict[str, str]]:
        """Return the recording's metadata records (session, parameters, recorder)."""
        self._collected: dict[str, str] = core.flatten_parameters(
            {self.get_fully_qualified_name().lstrip('/'): {
                k: [x for x in val if x] if isinstance(val, list) else val
                for k, val in v.items()}})
        return {
            core.SESSION_RECORD: self._session,
            core.PARAMETERS_RECORD: dict(self._collected),
            core.RECORDER_RECORD: {
                'library': 'road2track recorder_node', 'suite_version': core.suite_version(),
                'chunk_interval_s': str(settings.chunk_interval_s),
                'compression': settings.compression, 'topics': ','.join(self._include) or '*',
                'exclude_topics': ','.join(self._exclude),
                'log_time': ('receive time, node clock on /clock (use_sim_time) [ns]'
                             if uses_sim_time(self) else
                             'receive time, system clock [ns since epoch]')},
        }

    def _start_timers(self, v: dict[str, Any]) -> None:
        self._discovery_timer = self.create_timer(float(v['discovery.interval_s']),
                                                  self._discover)
        self._diag_timer = self.create_timer(float(v['diagnostics.period_s']), self._diagnose)
        period = float(v['status.log_period_s'])
        self._status_timer = self.create_timer(period, self._log_status) if period else None

    # --- discovery -----------------------------------------------------------------------

    def _wanted(self, topic: str) -> bool:
        if not self._hidden and any(part.startswith('_') for part in topic.split('/')):
            return False
        return core.topic_matches(topic, self._include, self._exclude)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self._wanted(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f'offered with {len(types)} types {types}')
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # only subscribers so far; the publisher's QoS is not known yet
            self._subscribe(topic, types[0], [p.qos_profile for p in pubs],
                            self._type_hash(topic, types[0], pubs))
        if self._collect:
            self._collect_parameters()

    def _type_hash(self, topic: str, type_name: str, pubs: list[Any]) -> str:
        """The publishers' type hash, as rosbag2 records it (``bag.common_type_hash``)."""
        found, conflict = bag.common_type_hash(str(p.topic_type_hash) for p in pubs)
        if conflict:
            self.get_logger().warn(f'{topic}: the publishers of {type_name} give different type '
                                   'hashes (different versions of the type): no '
                                   'type_description_hash recorded')
        installed = mcap_io.installed_type_hash(type_name)
        if found and installed and found != installed:
            self.get_logger().warn(f'{topic}: the publishers\' {type_name} ({found[:15]}...) is '
                                   f'not this PC\'s ({installed[:15]}...), whose definition the '
                                   'bag embeds: install the same interfaces on both')
        return found

    def _skip(self, topic: str, why: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warn(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, type_name: str, offered: list[Any],
                   type_hash: str = '') -> None:
        try:
            msg_type = _message_class(type_name)
            mcap_io.message_definition(type_name)
        except (ImportError, AttributeError, mcap_io.SchemaError) as e:
            self._skip(topic, f'type {type_name} is not installed here ({e})')
            return
        reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
        latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
        depth = max([self._depth] + [int(p.depth) for p in offered])
        profile = QoSProfile(
            depth=depth, history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))
        self._rec.add_topic(topic, type_name,
                            mcap_io.qos_profiles_yaml(_qos_dict(p) for p in offered), type_hash)
        sub = self._raw_node.create_subscription(msg_type, topic, _never_called, profile,
                                                 raw=True)
        self._subs[topic] = sub
        self._taker.add(topic, sub)
        self.get_logger().info(
            f'recording {topic} [{type_name}] ({"reliable" if reliable else "best effort"}'
            f'{", transient local" if latched else ""})')

    # --- messages ------------------------------------------------------------------------

    def _refused(self, text: str | None) -> bool:
        """Log and count a refusal (another run's message); return True if ``text`` is None."""
        if text is None:
            return True
        self._on_event(EventLevel.ERROR, text)  # /diagnostics: ERROR at its next period
        return False

    def _on_plan(self, data: bytes) -> bool:
        try:
            msg = deserialize_message(data, Plan)
        except Exception as e:  # noqa: BLE001 - a bad message must not stop the recording
            self.get_logger().warn(f'cannot decode a plan message: {e}')
            return True
        return self._refused(self._identity.check_plan(msg.sha256, msg.plan_id))

    def _on_session(self, data: bytes) -> bool:
        try:
            msg = deserialize_message(data, SessionInfo)
        except Exception as e:  # noqa: BLE001 - a bad message must not stop the recording
            self.get_logger().warn(f'cannot decode the session message: {e}')
            return True
        topic_values = {'participant_id': msg.participant_id, 'condition': msg.condition,
                        'session_number': int(msg.session_number), 'run_id': msg.run_id,
                        'planned_duration_s': float(msg.planned_duration_s)}
        if not self._refused(self._identity.check_session(topic_values)):
            return False
        self._merge_session(topic_values)
        return True

    def _merge_session(self, topic_values: dict[str, Any]) -> None:
        merged = dict(self._session_params)
        for key, value in topic_values.items():
            if value in ('', 0, 0.0):
                continue
            given = self._session_params[key]
            if given not in ('', 0, 0.0) and given != value:
                self.get_logger().warn(
                    f'session.{key}: parameter says {given!r}, the session topic {value!r}; '
                    f'recording the topic\'s value')
            merged[key] = value
        record = core.session_record(**merged, start_time_utc=self._start_utc)
        if record != self._session:
            self._session = record
            self._rec.add_metadata(core.SESSION_RECORD, record)
            self.get_logger().info(
                f'session: {record["participant_id"]} {record["condition"]} '
                f'#{record["session_number"]} run {record["run_id"]}')

    # --- other nodes' parameters ---------------------------------------------------------

    def _collect_parameters(self) -> None:
        from rcl_interfaces.srv import GetParameters, ListParameters

        for name, ns in self.get_node_names_and_namespaces():
            fqn = (ns.rstrip('/') + '/' + name) if ns != '/' else '/' + name
            if fqn in self._asked:
                continue
            self._asked.add(fqn)
            list_client = self.create_client(ListParameters, f'{fqn}/list_parameters')
            get_client = self.create_client(GetParameters, f'{fqn}/get_parameters')
            if not list_client.service_is_ready():
                # ask again on a later round, when the node's services are up (10 rounds)
                rounds = self._ask_rounds[fqn] = self._ask_rounds.get(fqn, 0) + 1
                if rounds < 10:
                    self._asked.discard(fqn)
                self.destroy_client(list_client)
                self.destroy_client(get_client)
                continue
            future = list_client.call_async(ListParameters.Request())
            future.add_done_callback(
                partial(self._on_parameter_names, fqn, list_client, get_client))

    def _on_parameter_names(self, fqn: str, list_client: Any, get_client: Any,
                            future: Any) -> None:
        from rcl_interfaces.srv import GetParameters

        self.destroy_client(list_client)
        try:
            result = future.result()
        except Exception as e:  # noqa: BLE001 - a node that went away: nothing to record
            self.get_logger().info(f'parameters of {fqn} not available: {e}')
            result = None
        if result is None:
            self.destroy_client(get_client)
            return
        names_ = list(result.result.names)
        if not names_:
            self.destroy_client(get_client)
            return
        get_future = get_client.call_async(GetParameters.Request(names=names_))
        get_future.add_done_callback(partial(self._on_parameter_values, fqn, names_, get_client))

    def _on_parameter_values(self, fqn: str, names_: list[str], get_client: Any,
                             future: Any) -> None:
        self.destroy_client(get_client)
        try:
            result = future.result()
        except Exception as e:  # noqa: BLE001 - a node that went away: nothing to record
            self.get_logger().info(f'parameter values of {fqn} not available: {e}')
            return
        if result is None:
            return
        values = {n: _parameter_value(v) for n, v in zip(names_, result.values, strict=False)}
        self._collected.update(core.flatten_parameters({fqn.lstrip('/'): values}))
        self._rec.add_metadata(core.PARAMETERS_RECORD, dict(sorted(self._collected.items())))
        self.get_logger().info(f'parameters of {fqn} recorded ({len(values)})')

    # --- status --------------------------------------------------------------------------

    def _on_event(self, level: EventLevel, text: str) -> None:
        if not self.context.ok():  # shutting down: rosout is gone, the console is not
            import sys

            print(f'[{level.upper()}] [{self.get_name()}]: {text}', file=sys.stderr)
            return
        log = self.get_logger()
        # one call site per severity: rclpy refuses a severity change at a call site
        if level == EventLevel.INFO:
            log.info(text)
        elif level == EventLevel.WARNING:
            log.warn(text)
        else:
            log.error(text)

    def stats(self) -> core.RecorderStats:
        """Return the recorder's counters."""
        return self._rec.stats()

    def _diagnose(self) -> None:
        s = self._rec.stats()
        now = time.monotonic()
        dt = now - self._last_stats_t
        if dt > 0:
            self._rate = (s.written - self._last_stats.written) / dt
        self._last_stats, self._last_stats_t = s, now
        level, text = Level.OK, f'recording, {self._rate:.0f} messages/s'
        if s.dropped or s.lost_upstream:
            level = Level.WARN
            text = (f'{s.dropped + s.lost_upstream} messages lost so far ({s.dropped} by the '
                    f'recorder, {s.lost_upstream} before it)')
        if s.queued >= self._rec.settings.queue_warn_messages:
            level, text = Level.WARN, f'back-pressure: {s.queued} messages wait'
        refused = self._identity.refused
        if refused:  # another run on this graph: its session or plan was not recorded
            level, text = Level.ERROR, f'{len(refused)} refused: {refused[-1]}'
        if self._rec.current_file is None:
            level, text = Level.ERROR, s.last_error or 'not writing'
        elif s.last_flush_age_s > 3 * self._rec.settings.chunk_interval_s + 1.0:
            level = Level.ERROR
            text = f'no chunk written for {s.last_flush_age_s:.1f} s (disk stalled?)'
        values = {'file': str(self._rec.current_file or ''), 'topics': len(self._subs),
                  'received': s.received, 'written': s.written, 'queued': s.queued,
                  'queue_high_water': s.queue_high_water,
                  'dropped_queue_full': s.dropped_queue_full,
                  'dropped_write_error': s.dropped_write_error,
                  'lost_before_recorder': s.lost_upstream, 'files': len(s.files),
                  'disk_full': s.disk_full, 'messages_per_s': round(self._rate, 1),
                  # subscribed topics with nothing written yet (a publisher not matched yet)
                  'silent_topics': ','.join(sorted(t for t in self._subs
                                                   if not s.per_topic.get(t))),
                  'last_error': s.last_error, 'refused': len(refused),
                  'last_refused': refused[-1] if refused else ''}
        self._diag.publish(self._diag.status('recording', level, text, values,
                                             hardware_id=str(self._rec.current_file or '')))

    def _log_status(self) -> None:
        s = self._rec.stats()
        self._on_event(EventLevel.INFO,
            f'{len(self._subs)} topics, {s.written} messages written, {s.queued} queued, '
            f'{s.dropped} lost, {self._rate:.0f}/s -> {self._rec.current_file}')

    def close(self) -> core.RecorderStats:
        """Write what is queued, finish the file(s) with their index; safe twice."""
        for timer in (self._discovery_timer, self._diag_timer, self._status_timer):
            if timer is not None:
                timer.cancel()
        self._taker.close()
        if self._raw_node is not None:
            self._raw_node.destroy_node()
            self._raw_node = None
        s = self._rec.close()
        if s.dropped:
            self._on_event(EventLevel.ERROR, f'{s.dropped} of {s.received} messages were not '
                           f'written ({s.dropped_queue_full} queue full, '
                           f'{s.dropped_write_error} write errors)')
        self._on_event(EventLevel.INFO, f'{s.written} messages in {", ".join(s.files)}')
        return s


def main(args: list[str] | None = None) -> int:
    """Run the recorder node (``ros2 run road2track recorder_node``)."""
    return run_node(RecorderNode, args, node_name='recorder')


if __name__ == '__main__':
    raise SystemExit(main())
