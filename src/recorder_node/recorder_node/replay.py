"""Replay of suite recordings at recorded timing (no rclpy): raw messages and CAN frames.

* :func:`iter_raw` yields the messages of an MCAP file as they were recorded (CDR bytes with
  topic, type and offered QoS); a file cut short by a crash is read up to the damage.
* :func:`can_frames` turns the ``can/rx`` (CanFrame) messages of a recording into
  :class:`ReplayFrame`; :func:`replay_frames` sends them on any python-can bus at recorded
  timing (scaled by ``rate``). This is the function a bridge test calls: recorded frames in,
  frames on ``vcan0`` (or a virtual / remote bus) out.
* :class:`Pacer` is the clock both use: it waits until ``t0 + (t - t_first) / rate``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
import os
from pathlib import Path
import threading
import time
from typing import Any

from recorder_node.errors import Error
from road2track_core import io as mcap_io
from road2track_core import yamlio
from road2track_core.io import bag

#: Longest single sleep of :class:`Pacer` [s]; longer waits loop.
MAX_SLEEP_S = 60.0


class ReplayError(Error, ValueError):
    """A recording cannot be replayed as asked (bad rate, unknown topic, bad frame)."""


#: Longest pause between two files played as one recording [s]: one run's split files follow
#: each other at once (a stalled disk, a recorder restart: seconds), unrelated recordings not
MAX_SPLIT_GAP_S = 60.0
#: Longest overlap of two consecutive split files [s] (the writer's batches)
MAX_SPLIT_OVERLAP_S = 1.0


def file_span_ns(path: str | os.PathLike) -> tuple[int, int] | None:
    """Return ``(first, last)`` log time [ns] of an MCAP file, None if it holds no message.

    From the summary; for a file cut short (no summary) from its readable messages.
    """
    span = mcap_io.time_span_ns(path) if mcap_io.is_complete(path) else None
    if span is not None:
        return span
    first = last = None
    for m in iter_raw(path, on_damage=lambda _text: None):
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = m.log_time_ns if last is None else max(last, m.log_time_ns)
    return None if first is None else (first, last)


def _run_id(path: str | os.PathLike) -> str:
    """The run id of the recorder's ``road2track.session`` record ('' if none)."""
    try:
        return mcap_io.read_metadata(path).get('road2track.session', {}).get('run_id', '')
    except (OSError, ValueError):
        return ''


def _duration_text(seconds: float) -> str:
    """``3.2 s``, ``12.5 min``, ``4.1 h`` or ``212 days``."""
    s = abs(seconds)
    if s < 120:
        return f'{s:.1f} s'
    if s < 7200:
        return f'{s / 60:.1f} min'
    return f'{s / 3600:.1f} h' if s < 2 * 86400 else f'{s / 86400:.0f} days'


def check_splits(paths: Iterable[str | os.PathLike]) -> None:
    """Refuse MCAP files that are not one run's splits, in order.

    Consecutive files must carry the same run id (where the recorder wrote one) and follow
    each other in time: the next one starts at most :data:`MAX_SPLIT_GAP_S` after the previous
    one ends, and overlaps it by at most :data:`MAX_SPLIT_OVERLAP_S`.  Files without messages
    are skipped.

    :raises ReplayError: naming the two files and how they differ.
    """
    prev: tuple[str, tuple[int, int], str] | None = None
    for p in map(str, paths):
        span = file_span_ns(p)
        if span is None:
            continue
        run = _run_id(p)
        if prev is not None:
            _check_follows(prev, (p, span, run))
        prev = (p, span, run)


def _check_follows(a: tuple[str, tuple[int, int], str], b: tuple[str, tuple[int, int], str]
                   ) -> None:
    """Refuse ``b`` as the split after ``a`` (see :func:`check_splits`)."""
    (pa, (a0, a1), ra), (pb, (b0, b1), rb) = a, b
    hint = 'replay them one at a time'
    if ra and rb and ra != rb:
        raise ReplayError(f'{pb} is not a split of the run of {pa}: run ids {rb!r} and {ra!r}; '
                          f'{hint}')
    if b1 < a0:
        raise ReplayError(f'{pb} was recorded before {pa} (it ends '
                          f'{_duration_text((a0 - b1) * 1e-9)} before it starts); give one run\'s '
                          f'splits in recorded order')
    gap_s = (b0 - a1) * 1e-9
    if gap_s > MAX_SPLIT_GAP_S:
        raise ReplayError(f'{pb} does not continue {pa}: it starts {_duration_text(gap_s)} after '
                          f'{pa} ends (one run\'s splits follow each other within '
                          f'{MAX_SPLIT_GAP_S:g} s); {hint}')
    if -gap_s > MAX_SPLIT_OVERLAP_S:
        raise ReplayError(f'{pb} overlaps {pa} by {_duration_text(-gap_s)}: they are not one '
                          f'run\'s splits (or not in recorded order); {hint}')


@dataclass(frozen=True)
class RawMessage:
    """One recorded message, still serialized.

    :param topic: topic name as recorded (e.g. ``/vehicle/state``).
    :param type_name: ``pkg/msg/Type``.
    :param data: the CDR bytes.
    :param log_time_ns: when the recorder received it [ns].
    :param publish_time_ns: when it was published, if known [ns].
    :param qos: the publishers' offered QoS as recorded (rosbag2 YAML; may be empty).
    :param definition: the embedded ``ros2msg`` definition of the type.
    """

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    qos: str = ''
    definition: str = ''


def iter_raw(path: str | os.PathLike, topics: Iterable[str] | None = None,
             on_damage: Callable[[str], None] | None = mcap_io.warn_damage
             ) -> Iterator[RawMessage]:
    """Yield the messages of ``path`` in log-time order (file order for a damaged file).

    :param topics: only these topics (names with or without the leading ``/``); None = all.
    :param on_damage: called with a description if the file ends early (crash, power loss);
        the messages before the damage are still yielded (default: a ``warning:`` line on
        stderr; None: raise instead).
    :raises FileNotFoundError: ``path`` does not exist.
    """
    path = Path(path)
    if path.is_dir():  # a rosbag2 bag: its MCAP files one after the other

        for f in bag.mcap_files(path):
            yield from iter_raw(f, topics, on_damage)
        return
    if not path.is_file():
        raise FileNotFoundError(f'no such MCAP file: {path}')
    wanted = None if topics is None else {t.lstrip('/') for t in topics}
    for schema, channel, msg in mcap_io.iter_records(path, on_damage=on_damage):
        if wanted is None or channel.topic.lstrip('/') in wanted:
            yield _raw(schema, channel, msg)


def _raw(schema: Any, channel: Any, msg: Any) -> RawMessage:
    return RawMessage(channel.topic, schema.name if schema else '', msg.data, msg.log_time,
                      msg.publish_time, channel.metadata.get('offered_qos_profiles', ''),
                      schema.data.decode(errors='replace') if schema else '')


def topics_of(path: str | os.PathLike) -> dict[str, str]:
    """Return ``{topic: type}`` of a recording (from the summary, else the readable part).

    :raises mcap_io.McapReadError: not an MCAP file.
    """
    if Path(path).is_dir():  # a bag directory: what iter_raw reads of it
        return {m.topic: m.type_name for m in iter_raw(path)}
    return mcap_io.topic_types(path)


def parse_qos(qos_yaml: str) -> dict[str, Any]:
    """Return the first offered QoS profile of a channel as a dict (empty if none).

    Keys: ``reliability``, ``durability``, ``history``, ``depth``.
    """
    if not qos_yaml.strip():
        return {}

    try:
        profiles = yamlio.loads(qos_yaml, 'offered QoS')
    except yamlio.YamlError:
        return {}
    if not isinstance(profiles, list) or not profiles or not isinstance(profiles[0], dict):
        return {}
    out: dict[str, Any] = {}
    first = profiles[0]
    for key in ('reliability', 'durability', 'history'):
        value = first.get(key)
        if isinstance(value, str):
            out[key] = value.lower()
        elif isinstance(value, int):  # rosbag2 before Iron wrote enum numbers
            out[key] = {('reliability', 1): 'reliable', ('reliability', 2): 'best_effort',
                        ('durability', 1): 'transient_local', ('durability', 2): 'volatile',
                        ('history', 1): 'keep_last', ('history', 2): 'keep_all'
                        }.get((key, value), '')
    if isinstance(first.get('depth'), int):
        out['depth'] = first['depth']
    # transient local needs every publisher to be transient local to be honoured
    if any(isinstance(p, dict) and str(p.get('durability', '')).lower() == 'volatile'
           for p in profiles):
        out['durability'] = 'volatile'
    return out


@dataclass(frozen=True)
class ReplayFrame:
    """One CAN frame to put on a bus.

    :param t_ns: its recorded time [ns] (only differences matter).
    """

    t_ns: int
    arbitration_id: int
    data: bytes
    is_extended_id: bool = False
    is_fd: bool = False
    is_remote_frame: bool = False
    is_error_frame: bool = False
    is_rx: bool = True
    channel: str = ''

    def __post_init__(self) -> None:
        limit = 0x1FFFFFFF if self.is_extended_id else 0x7FF
        if not 0 <= self.arbitration_id <= limit:
            raise ReplayError(f'CAN id 0x{self.arbitration_id:X} out of range for a '
                              f'{"29" if self.is_extended_id else "11"}-bit id')
        if len(self.data) > (64 if self.is_fd else 8):
            raise ReplayError(f'CAN frame 0x{self.arbitration_id:X}: {len(self.data)} data '
                              f'bytes, at most {64 if self.is_fd else 8} for '
                              f'{"CAN FD" if self.is_fd else "classic CAN"}')

    def to_can(self) -> Any:
        """Return the frame as a ``can.Message``."""
        import can

        return can.Message(arbitration_id=self.arbitration_id, data=self.data,
                           is_extended_id=self.is_extended_id, is_fd=self.is_fd,
                           is_remote_frame=self.is_remote_frame,
                           is_error_frame=self.is_error_frame,
                           dlc=len(self.data) if not self.is_remote_frame else None,
                           bitrate_switch=self.is_fd)


def frame_from_message(msg: Any, log_time_ns: int, time_source: str = 'log') -> ReplayFrame:
    """Return a :class:`ReplayFrame` of a decoded ``CanFrame`` message.

    :param time_source: ``'log'`` (the recorder's receive time, default: in step with the
        recording's other topics) or ``'stamp'`` (the frame's own bus time stamp).
    """
    if time_source == 'stamp':
        t_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    elif time_source == 'log':
        t_ns = int(log_time_ns)
    else:
        raise ReplayError(f'time_source: expected log or stamp, got {time_source!r}')
    return ReplayFrame(t_ns=t_ns, arbitration_id=int(msg.id), data=bytes(msg.data),
                       is_extended_id=bool(msg.is_extended_id), is_fd=bool(msg.is_fd),
                       is_remote_frame=bool(msg.is_remote_frame),
                       is_error_frame=bool(msg.is_error_frame), is_rx=bool(msg.is_rx),
                       channel=str(msg.header.frame_id))


def can_frames(path: str | os.PathLike, topics: Iterable[str] = ('can/rx',),
               time_source: str = 'log', include_error_frames: bool = False,
               on_damage: Callable[[str], None] | None = mcap_io.warn_damage
               ) -> Iterator[ReplayFrame]:
    """Yield the recorded CAN frames of ``path`` (topic ``can/rx`` by default) in time order.

    Frames are decoded with the definition embedded in the file, so this needs no ROS.

    :raises ReplayError: none of ``topics`` is in the recording.
    """
    want = {t.lstrip('/') for t in topics}
    known = {t.lstrip('/') for t in topics_of(path)}
    if not want & known:
        raise ReplayError(f'{path}: no CAN frames to replay (topics {", ".join(topics)} are '
                          f'not recorded; recorded: {", ".join(sorted(known)) or "none"})')
    decode = FrameDecoder(time_source)
    frames = []
    for m in iter_raw(path, topics=want, on_damage=on_damage):
        frame = decode(m)
        if frame.is_error_frame and not include_error_frames:
            continue
        frames.append(frame)
    frames.sort(key=lambda fr: fr.t_ns)
    yield from frames


class FrameDecoder:
    """Turn recorded ``CanFrame`` messages (:class:`RawMessage`) into :class:`ReplayFrame`.

    :param time_source: see :func:`frame_from_message`.
    """

    def __init__(self, time_source: str = 'log') -> None:
        if time_source not in ('log', 'stamp'):
            raise ReplayError(f'time_source: expected log or stamp, got {time_source!r}')
        self.time_source = time_source
        self._decoders: dict[str, Any] = {}

    def __call__(self, m: RawMessage) -> ReplayFrame:
        """Return the frame of ``m``."""
        dec = self._decoders.get(m.type_name)
        if dec is None:
            if not m.type_name.endswith('/CanFrame'):
                raise ReplayError(f'{m.topic}: expected road2track_interfaces/msg/CanFrame '
                                  f'messages, got {m.type_name}')
            dec = self._decoders[m.type_name] = mcap_io.type_decoder(m.type_name, m.definition)
        return frame_from_message(dec(m.data), m.log_time_ns, self.time_source)


class Pacer:
    """Wait until recorded times, scaled by ``rate``, come round on a monotonic clock.

    The first :meth:`wait` fixes the origin: recorded time ``t_first`` happens at
    the wall time of that call.

    :param rate: 2.0 plays twice as fast; ``0`` or ``inf`` plays as fast as possible.
    :param clock: monotonic seconds.
    :param sleep: sleeps seconds (interruptible by :meth:`stop`).
    """

    def __init__(self, rate: float = 1.0, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], Any] | None = None) -> None:
        if not (rate >= 0):  # also refuses NaN
            raise ReplayError(f'rate: expected >= 0 (0 = as fast as possible), got {rate}')
        self.rate = rate
        self._clock = clock
        self._stop = threading.Event()
        self._sleep = sleep or self._stop.wait
        self._origin: tuple[float, int] | None = None

    def stop(self) -> None:
        """Make the current and every later :meth:`wait` return at once (False)."""
        self._stop.set()

    @property
    def stopped(self) -> bool:
        """True after :meth:`stop`."""
        return self._stop.is_set()

    def wait(self, t_ns: int) -> float:
        """Wait until recorded time ``t_ns`` is due; return the lateness [s] (>= 0).

        :returns: how late the call returned (0 when on time); -1.0 if stopped.
        """
        if self._stop.is_set():
            return -1.0
        now = self._clock()
        if self._origin is None:
            self._origin = (now, t_ns)
            return 0.0
        if self.rate == 0 or self.rate == float('inf'):
            return 0.0
        due = self._origin[0] + (t_ns - self._origin[1]) * 1e-9 / self.rate
        while now < due:
            self._sleep(min(due - now, MAX_SLEEP_S))  # a wild time stamp cannot overflow
            if self._stop.is_set():
                return -1.0
            now = self._clock()
        return now - due


@dataclass
class ReplayStats:
    """What :func:`replay_frames` did."""

    sent: int = 0
    errors: int = 0
    skipped: int = 0
    max_lateness_s: float = 0.0
    wall_s: float = 0.0
    recorded_s: float = 0.0
    last_error: str = ''
    per_id: dict[int, int] = field(default_factory=dict)


def replay_frames(frames: Iterable[ReplayFrame], bus: Any, rate: float = 1.0, *,
                  pacer: Pacer | None = None, only_rx: bool = True,
                  on_frame: Callable[[ReplayFrame], None] | None = None,
                  send_timeout_s: float = 0.2) -> ReplayStats:
    """Send ``frames`` on ``bus`` (a ``can.BusABC``) at their recorded timing.

    :param rate: time scale (2.0 = twice as fast, 0 = as fast as possible).
    :param pacer: share one :class:`Pacer` with a topic player to stay in step with it.
    :param only_rx: send only frames the suite received (``is_rx``), i.e. what the vehicle
        sent; the suite's own frames (``can/tx``) would be sent again by the bridge.
    :param on_frame: called after each frame is sent.
    :returns: counts; a frame the bus refuses is counted in ``errors`` (with ``last_error``),
        not raised, so one bad frame does not end a replay.
    """
    import can

    pacer = pacer or Pacer(rate)
    stats = ReplayStats()
    t_first = t_last = None
    start = time.monotonic()
    for frame in frames:
        if only_rx and not frame.is_rx:
            stats.skipped += 1
            continue
        late = pacer.wait(frame.t_ns)
        if late < 0:
            break
        stats.max_lateness_s = max(stats.max_lateness_s, late)
        try:
            bus.send(frame.to_can(), timeout=send_timeout_s)
        except (can.CanError, OSError, ValueError) as e:
            stats.errors += 1
            stats.last_error = f'0x{frame.arbitration_id:X}: {type(e).__name__}: {e}'
            continue
        stats.sent += 1
        stats.per_id[frame.arbitration_id] = stats.per_id.get(frame.arbitration_id, 0) + 1
        t_first = frame.t_ns if t_first is None else t_first
        t_last = frame.t_ns
        if on_frame is not None:
            on_frame(frame)
    stats.wall_s = time.monotonic() - start
    if t_first is not None:
        stats.recorded_s = (t_last - t_first) * 1e-9
    return stats
