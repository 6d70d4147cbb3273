"""Crash-safe rosbag2 recording of serialized messages (the recorder node's core; no rclpy).

:class:`McapRecorder` takes CDR messages from any thread (:meth:`McapRecorder.put` only appends
to a queue), and one writer thread writes them to MCAP through
:class:`road2track_core.io.Writer`: profile ``ros2``, definitions embedded, zstd chunks.

The output is a **rosbag2 bag** (an output path without ``.mcap``): a directory with
``metadata.yaml`` (storage ``mcap``, every topic with its type, message count and offered QoS)
and the MCAP files ``<bag>_0.mcap``, ``<bag>_1.mcap``, ... (splits). ``metadata.yaml`` is
rewritten (atomically) whenever a file starts, after a flush at most every
``metadata_interval_s``, and at the end, so a ``kill -9`` leaves a bag whose ``metadata.yaml``
names every file and counts what had reached the disk up to a second before. An output path
ending in ``.mcap`` writes loose MCAP files as the suite did before (``run_000.mcap`` splits).

Crash safety: the open chunk is closed, written and ``fsync``-ed at least every
``chunk_interval_s`` (default 0.5 s), so a ``kill -9`` or a power loss loses at most that much
plus what was still queued. Such a file has no summary; it reads with a streaming reader, and
:func:`recover` (``road2track record --recover FILE``) rewrites it with an index.

Nothing is dropped silently: queue growth (back-pressure) and write errors (a full disk) are
counted in :class:`RecorderStats` and reported through the ``on_event`` callback (the node logs
them and publishes them on ``/diagnostics``). After a full disk the recorder keeps the file it
was writing (recoverable), counts what it cannot write, and retries in a new split file every
few seconds, so recording resumes by itself once space is freed.

The parts, one job each: the settings and topic choice (:mod:`recorder_node.settings`), the
metadata records and the run's identity (:mod:`recorder_node.records`), the split policy
(:mod:`recorder_node.rotation`), the bag's ``metadata.yaml`` (:mod:`recorder_node.bag_index`),
creating and ending files durably (:mod:`recorder_node.durable`), back-pressure reports
(:mod:`recorder_node.backpressure`) and repair after a crash (:mod:`recorder_node.repair`).
This module, the recording core's face, composes them in :class:`McapRecorder` and names the
core's API in ``__all__``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
import errno
from pathlib import Path
import threading
import time
from typing import Any

from recorder_node.backpressure import QueueWatch
from recorder_node.bag_index import BagIndex
from recorder_node.durable import Unflushed, finish_file, open_file
from recorder_node.errors import ConfigError, Error
from recorder_node.records import (
    CONDITIONS,
    PARAMETERS_RECORD,
    RECORDER_RECORD,
    SESSION_IDENTITY,
    SESSION_KEYS,
    SESSION_RECORD,
    RunIdentity,
    flatten_parameters,
    session_record,
    suite_version,
    utc_now_iso,
)
from recorder_node.repair import recording_files, recover, repair
from recorder_node.rotation import SPLIT_CHECK, SplitPolicy
from recorder_node.settings import (
    SETTINGS_PARAMS,
    RecorderSettings,
    default_output_path,
    is_bag_output,
    split_path,
    topic_matches,
)
from recorder_node.topics import TopicTable
from road2track_core import EventLevel
from road2track_core.io import SchemaError, Writer

__all__ = [
    'CONDITIONS', 'PARAMETERS_RECORD', 'RECORDER_RECORD', 'SESSION_IDENTITY', 'SESSION_KEYS',
    'SESSION_RECORD', 'SETTINGS_PARAMS', 'SPLIT_CHECK', 'ConfigError', 'DiskFullError',
    'Error', 'EventCallback', 'McapRecorder', 'RecorderSettings', 'RecorderStats',
    'RunIdentity', 'default_output_path', 'flatten_parameters', 'is_bag_output',
    'recording_files', 'recover', 'repair', 'session_record', 'split_path', 'suite_version',
    'topic_matches', 'utc_now_iso',
]


class DiskFullError(Error, OSError):
    """The disk holding the recording is full (ENOSPC)."""


@dataclass
class RecorderStats:
    """Counters of a recording (a snapshot; see :meth:`McapRecorder.stats`).

    ``received = written + dropped_queue_full + dropped_write_error + queued`` at any time.
    """

    received: int = 0
    written: int = 0
    queued: int = 0
    queue_high_water: int = 0
    dropped_queue_full: int = 0
    dropped_write_error: int = 0
    #: messages DDS reports lost before they reached the recorder (per topic in the node)
    lost_upstream: int = 0
    chunks: int = 0
    files: list[str] = field(default_factory=list)
    bytes_written: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    disk_full: bool = False
    last_error: str = ''
    last_flush_age_s: float = 0.0

    @property
    def dropped(self) -> int:
        """Messages received but never written."""
        return self.dropped_queue_full + self.dropped_write_error

    def to_dict(self) -> dict[str, Any]:
        """Return the counters as plain values."""
        return {
            'received': self.received, 'written': self.written, 'queued': self.queued,
            'queue_high_water': self.queue_high_water,
            'dropped_queue_full': self.dropped_queue_full,
            'dropped_write_error': self.dropped_write_error,
            'lost_upstream': self.lost_upstream, 'chunks': self.chunks,
            'files': list(self.files), 'bytes_written': self.bytes_written,
            'disk_full': self.disk_full, 'last_error': self.last_error,
        }


#: ``on_event(level, text)``: level is an :class:`~road2track_core.vocabulary.EventLevel`.
EventCallback = Callable[[str, str], None]


class McapRecorder:
    """Write queued CDR messages to MCAP in a background thread, crash-safe.

    :param settings: where and how to write.
    :param metadata: ``{name: {key: value}}`` records written at the start of every file.
    :param on_event: called (from the writer thread) for back-pressure, splits and errors.
    :param clock_ns: wall clock for file timing (tests may pass a fake).
    """

    def __init__(self, settings: RecorderSettings,
                 metadata: Mapping[str, Mapping[str, str]] | None = None,
                 on_event: EventCallback | None = None,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        self.settings = settings
        self._metadata: dict[str, dict[str, str]] = {
            k: {str(a): str(b) for a, b in v.items()} for k, v in (metadata or {}).items()}
        self._on_event = on_event or (lambda level, text: None)
        self._clock_ns = clock_ns
        self._queue: deque[tuple[str, bytes, int, int]] = deque()
        self._lock = threading.Lock()
        self._topics = TopicTable(self._lock)
        self._wake = threading.Event()
        self._stop = False
        self._stats = RecorderStats()
        self._received = 0
        self._dropped_full = 0
        self._pending_metadata: list[tuple[str, dict[str, str]]] = []
        self._writer: Writer | None = None
        self._split = SplitPolicy(settings, clock_ns)
        self._bag = BagIndex(settings)
        self._queue_watch = QueueWatch(settings.queue_warn_messages,
                                       settings.queue_max_messages, self._on_event)
        self._file_index = 0
        self._file_started_ns = 0
        self._last_flush = time.monotonic()
        self._next_retry = 0.0
        self._unflushed = Unflushed()
        self._thread = threading.Thread(target=self._run, name='mcap-recorder', daemon=True)
        if not self._open_next_file():
            raise DiskFullError(self._stats.last_error) if self._stats.disk_full else OSError(
                self._stats.last_error)
        self._thread.start()

    # --- producer side (any thread) -------------------------------------------------------

    def add_topic(self, topic: str, type_name: str, qos_yaml: str = '',
                  type_hash: str | None = None) -> None:
        """Declare ``topic`` with its message type and offered QoS (before its messages).

        ``type_hash`` (``RIHS01_...``, '' unknown) goes to the channel metadata
        (``topic_type_hash``) and metadata.yaml (``type_description_hash``) as rosbag2 records
        them; None: the installed type's (``installed_type_hash``).

        :raises ConfigError: the topic was declared with another type.
        """
        self._topics.declare(topic, type_name, qos_yaml, type_hash)
        self._wake.set()

    def put(self, topic: str, data: bytes, log_time_ns: int,
            publish_time_ns: int | None = None) -> bool:
        """Queue one serialized message; return False if it was dropped (queue full).

        Cheap and thread-safe: the writing happens in the writer thread.
        """
        self._received += 1
        q = self._queue
        if len(q) >= self.settings.queue_max_messages:
            self._dropped_full += 1
            return False
        q.append((topic, data, log_time_ns,
                  log_time_ns if publish_time_ns is None else publish_time_ns))
        return True

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """Write a metadata record now, and at the start of every later split file.

        A record with a name already written supersedes it: readers take the last record of
        a name (:func:`road2track_core.io.read_metadata` does).
        """
        record = {str(k): str(v) for k, v in data.items()}
        with self._lock:
            self._metadata[name] = record
            self._pending_metadata.append((name, record))
        self._wake.set()

    def metadata(self, name: str) -> dict[str, str] | None:
        """Return the latest metadata record ``name`` given to the recorder, or None."""
        with self._lock:
            record = self._metadata.get(name)
            return dict(record) if record is not None else None

    def note_lost_upstream(self, topic: str, count: int) -> None:
        """Count ``count`` messages of ``topic`` that the middleware lost before the recorder.

        They are in :attr:`RecorderStats.lost_upstream` and the file's end record
        (``lost_before_recorder``), and reported through ``on_event``.
        """
        with self._lock:
            self._stats.lost_upstream += int(count)
            total = self._stats.lost_upstream
        self._on_event(EventLevel.ERROR, f'{topic}: {count} messages lost before the recorder '
                       f'got them (the middleware reports it; {total} so far)')

    def stats(self) -> RecorderStats:
        """Return a snapshot of the counters."""
        with self._lock:
            s = RecorderStats(**{**self._stats.__dict__, 'files': list(self._stats.files),
                                 'per_topic': dict(self._stats.per_topic)})
        s.received = self._received
        s.dropped_queue_full = self._dropped_full
        s.queued = len(self._queue)
        s.last_flush_age_s = time.monotonic() - self._last_flush
        return s

    def close(self, timeout_s: float = 60.0) -> RecorderStats:
        """Write everything queued, finish the file with its index and stop; safe twice."""
        self._stop = True
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                self._on_event(EventLevel.ERROR, f'writer did not finish within {timeout_s:.0f} '
                               f's; {len(self._queue)} messages were not written')
        return self.stats()

    @property
    def current_file(self) -> Path | None:
        """The file being written (None after a full disk until a retry succeeds)."""
        return self._writer.path if self._writer is not None else None

    # --- writer thread --------------------------------------------------------------------

    def _open_next_file(self) -> bool:
        path = self._split.path_for(self._file_index)
        self._file_index += 1
        try:
            writer = open_file(path, self.settings, self._take_metadata)
        except OSError as e:
            self._write_failed(e, f'cannot create {path}')
            return False
        self._writer = writer
        self._topics.new_file()
        self._file_started_ns = self._clock_ns()
        self._last_flush = time.monotonic()
        with self._lock:
            self._stats.files.append(str(path))
            self._stats.disk_full = False
            written = self._stats.written
        self._bag.file_opened(path.name, written)
        if self.settings.is_bag:
            self._write_bag_metadata()
        if self._file_index > 1:
            self._on_event(EventLevel.INFO, f'recording continues in {path}')
        return True

    def _take_metadata(self) -> dict[str, dict[str, str]]:
        """The records every file starts with (those pending are in them)."""
        with self._lock:
            records = dict(self._metadata)
            self._pending_metadata.clear()
        return records

    def _write_failed(self, e: OSError, what: str) -> None:
        full = e.errno in (errno.ENOSPC, errno.EDQUOT)
        text = (f'{"disk full" if full else "write error"}: {what}: {e.strerror or e}; '
                f'the file so far is kept (recover it with road2track record --recover)')
        with self._lock:
            self._stats.last_error = text
            self._stats.disk_full = self._stats.disk_full or full
        if self._writer is not None:
            self._writer.abandon()
            self._writer = None
        lost = self._unflushed
        with self._lock:  # the open chunk never reached the disk
            self._stats.written -= lost.count
            self._stats.dropped_write_error += lost.count
            for topic, n in lost.per_topic.items():
                self._stats.per_topic[topic] -= n
        lost.clear()
        self._next_retry = time.monotonic() + self.settings.disk_retry_s
        self._on_event(EventLevel.ERROR, text)

    def _finish_file(self, final: bool) -> None:
        writer = self._writer
        if writer is None:
            return
        try:
            with self._lock:
                stats = {'written': str(self._stats.written),
                         'dropped': str(self._stats.dropped_write_error + self._dropped_full),
                         'lost_before_recorder': str(self._stats.lost_upstream),
                         'final': str(final).lower()}
            finish_file(writer, RECORDER_RECORD + '.end', stats, self.settings.fsync)
        except OSError as e:
            self._write_failed(e, f'cannot finish {writer.path}')
            return
        with self._lock:
            self._stats.bytes_written += writer.path.stat().st_size
        self._writer = None
        self._unflushed.clear()
        self._write_bag_metadata()

    def _write_pending_metadata(self) -> None:
        with self._lock:
            pending, self._pending_metadata = self._pending_metadata, []
        for name, data in pending:
            self._writer.add_metadata(name, data)

    def _maybe_split(self) -> None:
        w = self._writer
        if w is not None and self._split.due(w.bytes_written, self._file_started_ns):
            self._flush()
            self._finish_file(final=False)
            self._open_next_file()

    def _check_queue(self) -> None:
        n = len(self._queue)
        with self._lock:
            self._stats.queue_high_water = max(self._stats.queue_high_water, n)
        self._queue_watch.check(n, self._dropped_full)

    def _register_topics(self) -> None:
        """Register every declared topic as a channel of the open file.

        Done before a topic's first message, so the file lists every subscribed topic.
        """
        for topic, e in self._topics.register_all(self._writer):
            with self._lock:
                self._stats.last_error = str(e)
            self._on_event(EventLevel.ERROR, f'topic {topic}: {e}')

    def _drain(self, budget: int = 5000) -> int:
        """Write up to ``budget`` queued messages; return how many were taken."""
        if self._topics.changed:
            self._register_topics()
        w = self._writer
        if w is None:  # not writing (full disk): count what cannot be written
            return self._discard(budget)
        per_topic: dict[str, int] = {}  # written in this batch (each also taken off the queue)
        taken = 0
        try:
            self._write_queued(w, budget, per_topic)
        except OSError as e:
            taken = sum(per_topic.values())
            with self._lock:  # this batch was in the chunk that could not be written
                self._stats.dropped_write_error += taken
            per_topic = {}
            self._write_failed(e, f'cannot write {w.path}')
        except (ConfigError, SchemaError) as e:
            self._queue.popleft()
            taken = 1
            with self._lock:
                self._stats.dropped_write_error += 1
                self._stats.last_error = str(e)
            self._on_event(EventLevel.ERROR, str(e))
        taken += sum(per_topic.values())
        with self._lock:
            self._stats.written += sum(per_topic.values())
            for topic, n in per_topic.items():
                self._stats.per_topic[topic] = self._stats.per_topic.get(topic, 0) + n
            self._unflushed.add(per_topic)
        return taken

    def _discard(self, budget: int) -> int:
        """Take up to ``budget`` queued messages without writing them; return how many."""
        q = self._queue
        taken = 0
        while taken < budget and q:
            q.popleft()
            taken += 1
        with self._lock:
            self._stats.dropped_write_error += taken
        return taken

    def _write_queued(self, w: Any, budget: int, per_topic: dict[str, int]) -> None:
        """Write up to ``budget`` queued messages with ``w``, counting them in ``per_topic``.

        A message leaves the queue once written, so ``per_topic`` counts the messages taken
        also when a write raises.
        """
        q, cids = self._queue, self._topics.channel_ids
        write, popleft, get = w.write_channel, q.popleft, per_topic.get
        # a size split is due mid-batch: stop then (looked at every SPLIT_CHECK messages), so a
        # file outgrows max_file_bytes by at most that many messages, however full the queue
        limit = self._split.batch_limit_bytes
        taken = 0
        lo = hi = q[0][2] if q else None
        while taken < budget and q:
            if limit and taken % SPLIT_CHECK == SPLIT_CHECK - 1 and w.bytes_written >= limit:
                break
            topic, data, log_ns, pub_ns = q[0]
            if log_ns < lo:
                lo = log_ns
            elif log_ns > hi:
                hi = log_ns
            cid = cids.get(topic)
            if cid is None:
                cid = self._topics.register(w, topic)
            write(cid, data, log_ns, pub_ns)
            popleft()
            taken += 1
            per_topic[topic] = get(topic, 0) + 1
        if taken:
            self._bag.note_batch(lo, hi)

    def _flush(self) -> None:
        w = self._writer
        if w is None:
            return
        try:
            self._write_pending_metadata()
            w.flush(fsync=self.settings.fsync)
        except OSError as e:
            self._write_failed(e, f'cannot write {w.path}')
            return
        self._last_flush = time.monotonic()
        self._unflushed.clear()
        with self._lock:
            self._stats.chunks += 1
        if self._bag.due(self._last_flush):
            self._write_bag_metadata()

    def _write_bag_metadata(self) -> None:
        """Rewrite the bag's metadata.yaml with what is on the disk now (bags only)."""
        if not self._bag.active:
            return
        with self._lock:
            written = self._stats.written - self._unflushed.count
            counts = self._unflushed.on_disk(self._stats.per_topic)
        error = self._bag.write(written, counts, self._topics.snapshot(), self._topics.type_hashes)
        if error:
            with self._lock:
                self._stats.last_error = error

    def _run(self) -> None:
        interval = self.settings.chunk_interval_s
        while True:
            stopping = self._stop
            self._check_queue()
            self._maybe_split()
            self._drain()
            now = time.monotonic()
            if self._writer is None and now >= self._next_retry and not stopping:
                self._open_next_file()
            if now - self._last_flush >= interval or self._pending_metadata:
                self._flush()
            if stopping and not self._queue:
                break
            if not self._queue:
                self._wake.wait(min(0.05, interval / 4))
                self._wake.clear()
        self._write_pending_metadata_safely()
        self._finish_file(final=True)

    def _write_pending_metadata_safely(self) -> None:
        if self._writer is None:
            return
        try:
            self._write_pending_metadata()
        except OSError as e:
            self._write_failed(e, f'cannot write {self._writer.path}')
