"""ROS 2 player node: a recording's topics back onto the graph, its CAN frames onto a bus.

Messages are published as recorded (the CDR bytes, with the recorded type and QoS: latched
topics stay latched) at recorded timing scaled by ``rate``. With ``can.interface`` set, the
recorded ``can/rx`` frames go onto that bus at the same timing, and the topics a CAN bridge
derives from the bus (``vehicle/state``, ``can/rx``, ``can/tx``, ``misc/keypad``) are not
published, so a bridge on that bus produces them afresh and can be compared with the recording.
The timing and frame handling live in :mod:`recorder_node.replay` (no rclpy).

With ``clock.publish`` the player is the graph's clock source: before each message it publishes
``/clock`` (rosgraph_msgs/Clock) at the message's recorded time (at most every
``clock.period_s`` of recorded time, and at the end), so nodes with ``use_sim_time:=true`` (the
MSDV monitor, the recorder) run on the recording's time at any ``rate``. The player then paces
itself on the wall clock (it must not have ``use_sim_time``). Without ``clock.publish`` and with
``use_sim_time``, it paces on its node clock (another node's ``/clock``).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from recorder_node import replay as core
from recorder_node.node import _message_class
from recorder_node.recorder import topic_matches
from road2track_core import Param
from road2track_core import io as mcap_io
from road2track_core.can import BusSettings, close_bus, open_bus
from road2track_core.io import bag
from road2track_ros import declare_all, names, qos
from road2track_ros.clock import CLOCK, node_clock, uses_sim_time
from road2track_ros.node_main import run_node

#: Topics a CAN bridge derives from the bus: not published while frames are replayed.
BUS_DERIVED_TOPICS = (names.VEHICLE_STATE, names.CAN_RX, names.CAN_TX, names.MISC_KEYPAD)
#: Topics that describe the recorded processes rather than the run; replayed only if asked.
DEFAULT_EXCLUDE = ('/rosout', '/parameter_events')

PARAMS = [
    Param('bag.path', '', 'Recording to play: a rosbag2 bag directory or an MCAP file (this '
          'or bag.paths is required).',
          read_only=True),
    Param('bag.paths', [''], 'Several files played one after the other as one recording, '
          'e.g. the split files run_000.mcap, run_001.mcap, ... of one run.', read_only=True),
    Param('rate', 1.0, 'Time scale: 2.0 plays twice as fast; 0 = as fast as possible.',
          read_only=True, min_value=0.0, max_value=1000.0),
    Param('topics', [''], 'Topics to publish (names or re:<regex>); empty = every recorded '
          'topic except /rosout and /parameter_events.', read_only=True),
    Param('exclude_topics', [''], 'Topics never published (names or re:<regex>).',
          read_only=True),
    Param('start_delay_s', 2.0, 'Wait this long after creating the publishers, so that '
          'subscribers are discovered before the first message [s].', read_only=True,
          min_value=0.0, max_value=60.0),
    Param('can.interface', '', 'Replay the recorded CAN frames onto this bus: socketcan, '
          'virtual or remote; empty = no CAN replay.', read_only=True),
    Param('can.channel', 'vcan0', 'Bus channel (socketcan: vcan0, can0; virtual: any name).',
          read_only=True),
    Param('can.remote_url', 'ws://127.0.0.1:54701/', 'python-can-remote server (remote bus).',
          read_only=True),
    Param('can.topics', ['can/rx'], 'Recorded CanFrame topics whose frames go onto the bus.',
          read_only=True),
    Param('can.only_rx', True, 'Send only frames the suite had received (what the vehicle '
          'sent), not the suite\'s own.', read_only=True),
    Param('can.time_source', 'log', 'Frame timing from the recorder\'s receive time (log, in '
          'step with the topics) or the frame\'s own stamp (stamp).', read_only=True),
    Param('clock.publish', False, 'Publish /clock (rosgraph_msgs/Clock) at the recorded '
          'time, so nodes with use_sim_time run on the recording\'s time (road2track replay '
          'sets it unless --no-clock).', read_only=True),
    Param('clock.period_s', 0.01, 'Recorded time between two /clock messages at most [s].',
          read_only=True, min_value=0.001, max_value=1.0),
    Param('can.publish_bus_topics', False, 'Also publish the recorded bus-derived topics '
          '(vehicle/state, can/rx, can/tx, misc/keypad) while replaying onto a bus.',
          read_only=True),
]


def qos_from_recorded(qos_yaml: str) -> QoSProfile:
    """Return the publisher QoS for a channel's recorded ``offered_qos_profiles``."""
    q = core.parse_qos(qos_yaml)
    latched = q.get('durability') == 'transient_local'
    return QoSProfile(
        depth=max(1, int(q.get('depth', 10))) if latched else max(1000, int(q.get('depth', 0))),
        history=HistoryPolicy.KEEP_LAST,
        reliability=(ReliabilityPolicy.BEST_EFFORT if q.get('reliability') == 'best_effort'
                     else ReliabilityPolicy.RELIABLE),
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class PlayerNode(Node):
    """Publish a recording at recorded timing (and put its CAN frames on a bus)."""

    def __init__(self, overrides: dict[str, Any] | None = None,
                 node_name: str = 'player', bus: Any = None, autostart: bool = False,
                 shutdown_when_done: bool = False) -> None:
        super().__init__(node_name, parameter_overrides=[
            Parameter(k, value=v) for k, v in (overrides or {}).items()])
        v = declare_all(self, PARAMS)
        recorded, include = self._read_bags(v)
        self._can_topics = {t.lstrip('/') for t in v['can.topics'] if t}
        self._only_rx = bool(v['can.only_rx'])
        self._decode = core.FrameDecoder(v['can.time_source'])
        self._bus = bus
        self._owns_bus = False
        iface = v['can.interface']
        if bus is None and iface:
            self._bus = self._open_bus(iface, v['can.channel'], v['can.remote_url'])
            self._owns_bus = True
        replay_can = self._bus is not None
        if replay_can and not self._can_topics & {t.lstrip('/') for t in recorded}:
            raise core.ReplayError(f'can.topics: none of {sorted(self._can_topics)} is in '
                                   f'{self.path}; nothing to put on the bus')
        self._pubs: dict[str, Any] = {}
        self._selected: set[str] = set()
        self._select_topics(recorded, include, [t for t in v['exclude_topics'] if t],
                            replay_can, replay_can and not v['can.publish_bus_topics'])
        self._qos: dict[str, str] = {}
        self._start_delay = float(v['start_delay_s'])
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._setup_clock(v)
        self.published = 0
        self.frames_sent = 0
        self.frame_errors = 0
        self.max_lateness_s = 0.0
        self.damage = ''
        self.progress: tuple[float, float] = (0.0, 0.0)  # (played, total) recorded seconds
        self._shutdown_when_done = shutdown_when_done
        self._create_publishers()
        if autostart:
            self.start()

    def _read_bags(self, v: dict[str, Any]) -> tuple[dict[str, str], list[str]]:
        """Set the files to play; return their {topic: type} and the topics asked for.

        :raises ReplayError: no file, a topic of two types, or an asked-for topic not in it.
        """
        # a rosbag2 bag directory stands for its MCAP files (splits in order)
        self.paths = [str(f) for f in bag.expand(p for p in [v['bag.path'], *v['bag.paths']]
                                                 if p)]
        if not self.paths:
            raise core.ReplayError('bag.path: expected the MCAP file to play, got ""')
        if len(self.paths) > 1:
            core.check_splits(self.paths)  # unrelated recordings are not joined
        self.path = ', '.join(self.paths)
        self.rate = float(v['rate'])
        recorded: dict[str, str] = {}
        for p in self.paths:
            for topic, type_name in core.topics_of(p).items():  # FileNotFoundError names it
                if recorded.setdefault(topic, type_name) != type_name:
                    raise core.ReplayError(f'{topic} is {recorded[topic]} in one file and '
                                           f'{type_name} in {p}')
        include = [t for t in v['topics'] if t]
        for t in include:
            if not t.startswith('re:') and t.lstrip('/') not in {
                    r.lstrip('/') for r in recorded}:
                raise core.ReplayError(f'topics: {t} is not in {self.path} (recorded: '
                                       f'{", ".join(sorted(recorded))})')
        return recorded, include

    def _select_topics(self, recorded: dict[str, str], include: list[str],
                       exclude: list[str], replay_can: bool, skip_bus: bool) -> None:
        """Choose the topics to play (``_selected``) and to publish (``_pubs``)."""
        for topic, type_name in sorted(recorded.items()):
            bare = topic.lstrip('/')
            if replay_can and bare in self._can_topics:
                self._selected.add(topic)
            if not include and topic in DEFAULT_EXCLUDE:
                continue
            if not topic_matches(topic, include, exclude):
                continue
            if skip_bus and bare in BUS_DERIVED_TOPICS:
                continue
            try:
                msg_type = _message_class(type_name)
            except (ImportError, AttributeError) as e:
                self.get_logger().warn(f'not publishing {topic}: type {type_name} is not '
                                       f'installed here ({e})')
                continue
            self._selected.add(topic)
            self._pubs[topic] = (msg_type, None)

    def _setup_clock(self, v: dict[str, Any]) -> None:
        """The /clock publisher (``clock.publish``) and the pacer on the node's clock."""
        self._clock_pub = None
        self._clock_period_ns = int(round(float(v['clock.period_s']) * 1e9))
        self._clock_ns: int | None = None
        self._last_ns = 0
        if v['clock.publish']:
            if uses_sim_time(self):
                raise core.ReplayError('clock.publish: the player publishes /clock and runs '
                                       'on the wall clock; do not set use_sim_time for it')
            from rosgraph_msgs.msg import Clock

            self._clock_msg = Clock
            self._clock_pub = self.create_publisher(Clock, CLOCK, qos.STATUS)
        self.pacer = (core.Pacer(self.rate, clock=node_clock(self)) if uses_sim_time(self)
                      else core.Pacer(self.rate))

    def _open_bus(self, interface: str, channel: str, url: str) -> Any:
        return open_bus(BusSettings(interface=interface, channel=channel, remote_url=url))

    def _create_publishers(self) -> None:
        qos_yaml: dict[str, str] = {}
        for p in self.paths:
            for topic, qos_text in mcap_io.recorded_qos(p).items():
                qos_yaml.setdefault(topic, qos_text)
        for topic, (msg_type, _) in list(self._pubs.items()):
            profile = qos_from_recorded(qos_yaml.get(topic, ''))
            self._pubs[topic] = (msg_type, self.create_publisher(msg_type, topic,
                                                                       profile))
        self.get_logger().info(
            f'playing {self.path} at rate {self.rate:g}: {len(self._pubs)} topics'
            + (f', CAN frames of {", ".join(sorted(self._can_topics))} onto the bus'
               if self._bus is not None else ''))

    def start(self) -> None:
        """Start playing in a background thread."""
        self._thread = threading.Thread(target=self._play, name='player', daemon=True)
        self._thread.start()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the end of the recording; return True if it has been played."""
        return self._done.wait(timeout)

    def stop(self) -> None:
        """Stop playing (the current wait returns at once)."""
        self.pacer.stop()

    def _play(self) -> None:
        try:
            time.sleep(self._start_delay)
            total = self._recorded_span()
            first = None
            for m in (m for p in self.paths
                      for m in core.iter_raw(p, topics=self._selected, on_damage=self._damaged)):
                late = self.pacer.wait(m.log_time_ns)
                if late < 0:
                    break
                self.max_lateness_s = max(self.max_lateness_s, late)
                first = m.log_time_ns if first is None else first
                self._last_ns = m.log_time_ns
                self.progress = ((m.log_time_ns - first) * 1e-9, total)
                if self._clock_pub is not None and (
                        self._clock_ns is None
                        or m.log_time_ns - self._clock_ns >= self._clock_period_ns):
                    self._publish_clock(m.log_time_ns)
                bare = m.topic.lstrip('/')
                if self._bus is not None and bare in self._can_topics:
                    self._send_frame(m)
                pub = self._pubs.get(m.topic)
                if pub is not None:
                    pub[1].publish(m.data)
                    self.published += 1
        except Exception as e:  # noqa: BLE001 - reported, then the player ends
            self.get_logger().error(f'replay stopped: {type(e).__name__}: {e}')
            self.damage = self.damage or f'{type(e).__name__}: {e}'
        finally:
            if self._clock_pub is not None and self._clock_ns is not None:
                try:
                    self._publish_clock(self._last_ns)  # the recording's end
                except Exception:  # noqa: BLE001 - only while the context is shutting down
                    if self.context.ok():
                        raise
            self._done.set()
            self.get_logger().info(
                f'played {self.published} messages and {self.frames_sent} CAN frames '
                f'(max lateness {self.max_lateness_s * 1e3:.1f} ms)')
            if self._shutdown_when_done:
                self.context.try_shutdown()

    def _publish_clock(self, t_ns: int) -> None:
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self._clock_pub.publish(msg)
        self._clock_ns = t_ns

    def _send_frame(self, m: core.RawMessage) -> None:
        import can

        frame = self._decode(m)
        if frame.is_error_frame or (self._only_rx and not frame.is_rx):
            return
        try:
            self._bus.send(frame.to_can(), timeout=0.2)
            self.frames_sent += 1
        except (can.CanError, OSError, ValueError) as e:
            self.frame_errors += 1
            if self.frame_errors in (1, 10, 100, 1000):
                self.get_logger().warn(f'CAN frame 0x{frame.arbitration_id:X} not sent '
                                       f'({self.frame_errors} so far): {e}')

    def _recorded_span(self) -> float:
        start = end = None
        for p in self.paths:
            if not mcap_io.is_complete(p):
                return 0.0
            span = mcap_io.time_span_ns(p)
            if span is None:
                continue
            start = span[0] if start is None else min(start, span[0])
            end = span[1] if end is None else max(end, span[1])
        return (end - start) * 1e-9 if start is not None else 0.0

    def _damaged(self, text: str) -> None:
        self.damage = text
        self.get_logger().warn(text)

    def close(self) -> None:
        """Stop playing and close the bus; safe twice."""
        self.stop()
        if self._thread is not None:
            self._thread.join(2.0)
        if self._owns_bus and self._bus is not None:
            close_bus(self._bus)
            self._bus = None


def main(args: list[str] | None = None) -> int:
    """Run the player node (``ros2 run road2track player_node``); it ends with the recording."""
    # a recording that cannot be played as asked (no bag.path, not MCAP): one line, exit 2
    return run_node(lambda: PlayerNode(autostart=True, shutdown_when_done=True), args,
                    config_errors=(core.ReplayError,))


if __name__ == '__main__':
    raise SystemExit(main())
