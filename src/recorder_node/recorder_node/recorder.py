"""Crash-safe rosbag2 recording of serialized messages (the recorder node's core; no rclpy).

:class:`McapRecorder` takes CDR messages from any thread (:meth:`McapRecorder.put` only appends
to a queue), and one writer thread writes them to MCAP through
:class:`road2track_core.io.mcap_io.Writer`: profile ``ros2``, definitions embedded, zstd chunks.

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
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
import datetime as _dt
import errno
import os
from pathlib import Path
import threading
import time
from typing import Any

from recorder_node.errors import ConfigError, Error
from road2track_core.io import bag, mcap_io
from road2track_core.io.files import fsync_dir
from road2track_core.params import Param, check_fields
from road2track_core.vocabulary import SESSION_CONDITIONS, EventLevel

#: Messages between two looks at the file size while writing a batch (a size split is due)
SPLIT_CHECK = 128

#: Metadata record with the session of the run (see the cross-package contract).
SESSION_RECORD = 'road2track.session'
#: Metadata record with the flattened node parameters of the run.
PARAMETERS_RECORD = 'road2track.parameters'
#: Metadata record with the recorder's own settings and end-of-file statistics.
RECORDER_RECORD = 'road2track.recorder'
#: Keys of the session record, in order.
SESSION_KEYS = ('participant_id', 'condition', 'session_number', 'run_id', 'planned_duration_s',
                'suite_version', 'start_time_utc')
#: Conditions the suite knows (others are accepted but reported as unusual by the report).
CONDITIONS = tuple(str(c) for c in SESSION_CONDITIONS)


class DiskFullError(Error, OSError):
    """The disk holding the recording is full (ENOSPC)."""


def suite_version() -> str:
    """Return the installed road2track version (``0+unknown`` if not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version('road2track')
    except PackageNotFoundError:
        return '0+unknown'


def utc_now_iso() -> str:
    """Return the current UTC time as ISO 8601 with a ``Z`` (second resolution)."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace('+00:00', 'Z')


def default_output_path(folder: str | os.PathLike = 'recordings') -> Path:
    """Return the bag directory ``folder/road2track_YYYYmmdd_HHMMSS`` for the UTC time now."""
    stamp = _dt.datetime.now(_dt.UTC).strftime('%Y%m%d_%H%M%S')
    return Path(folder) / f'road2track_{stamp}'


def is_bag_output(path: str | os.PathLike) -> bool:
    """Return True if ``path`` names a rosbag2 bag directory (not a loose ``.mcap`` file)."""
    return Path(path).suffix.lower() != '.mcap'


def split_path(path: str | os.PathLike, index: int) -> Path:
    """Return the name of split file ``index`` of ``path``: ``run.mcap`` -> ``run_003.mcap``."""
    p = Path(path)
    suffix = p.suffix or '.mcap'
    return p.with_name(f'{p.stem if p.suffix else p.name}_{index:03d}{suffix}')


def session_record(participant_id: str = '', condition: str = '', session_number: int = 0,
                   run_id: str = '', planned_duration_s: float = 0.0,
                   start_time_utc: str | None = None) -> dict[str, str]:
    """Return the ``road2track.session`` metadata record (all values strings).

    :raises ConfigError: ``session_number`` or ``planned_duration_s`` is negative.
    """
    if int(session_number) < 0:
        raise ConfigError(f'session_number: expected >= 0, got {session_number}')
    if float(planned_duration_s) < 0:
        raise ConfigError(f'planned_duration_s: expected >= 0 s, got {planned_duration_s}')
    return {
        'participant_id': str(participant_id),
        'condition': str(condition),
        'session_number': str(int(session_number)),
        'run_id': str(run_id),
        'planned_duration_s': repr(float(planned_duration_s)),
        'suite_version': suite_version(),
        'start_time_utc': start_time_utc or utc_now_iso(),
    }


def flatten_parameters(params: Mapping[str, Any], prefix: str = '') -> dict[str, str]:
    """Return ``{prefix.name: str(value)}`` for nested dicts of parameters (lists as JSON)."""
    import json

    out: dict[str, str] = {}
    for key, value in params.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten_parameters(value, name))
        elif isinstance(value, (list, tuple)):
            out[name] = json.dumps(list(value))
        else:
            out[name] = str(value)
    return out


#: The recorder's parameters that set :class:`RecorderSettings` fields: the one place of their
#: names, defaults, ranges and descriptions (the node declares them, the settings check them).
SETTINGS_PARAMS = (
    Param('storage.compression', 'zstd', 'Chunk compression: zstd, lz4 or none.',
          read_only=True, field='compression'),
    Param('storage.chunk_interval_s', 0.5, 'The open chunk is written and fsync-ed at least '
          'this often; the most a crash or power loss can lose [s].', read_only=True,
          min_value=0.05, max_value=1.0, field='chunk_interval_s'),
    Param('storage.chunk_size_bytes', 4 * 1024 * 1024, 'A chunk is also written when it grows '
          'beyond this [bytes].', read_only=True, min_value=4096, max_value=1 << 30,
          field='chunk_size_bytes'),
    Param('storage.fsync', True, 'fsync every chunk (only a throw-away disk may turn it off).',
          read_only=True, field='fsync'),
    Param('storage.max_bag_size_bytes', 0, 'Split to a new file beyond this size [bytes] '
          '(0 = never, else at least 65536).', read_only=True, min_value=0, max_value=1 << 50,
          field='max_file_bytes'),
    Param('storage.max_bag_duration_s', 0.0, 'Split to a new file after this long [s] '
          '(0 = never, else at least 1).', read_only=True, min_value=0.0, max_value=1e7,
          field='max_file_duration_s'),
    Param('queue.warn_messages', 20_000, 'Report back-pressure when this many messages wait '
          'to be written [messages].', read_only=True, min_value=1, max_value=100_000_000,
          field='queue_warn_messages'),
    Param('queue.max_messages', 2_000_000, 'Beyond this many waiting messages new ones are '
          'dropped (counted and reported) rather than exhausting the memory [messages] (at '
          'least queue.warn_messages).', read_only=True, min_value=1, max_value=100_000_000,
          field='queue_max_messages'),
)


@dataclass(frozen=True)
class RecorderSettings:
    """How and where the recorder writes.

    :param output: bag directory to write (``run`` -> ``run/metadata.yaml``,
        ``run/run_0.mcap``, ``run/run_1.mcap``, ...), or, ending in ``.mcap``, a loose MCAP
        file (with splitting ``run.mcap`` becomes ``run_000.mcap``, ``run_001.mcap``, ...).
    :param compression: chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
    :param chunk_interval_s: the open chunk is closed and ``fsync``-ed at least this often [s];
        the most a crash can lose (0.05-1.0).
    :param chunk_size_bytes: a chunk is also closed when it grows beyond this [bytes].
    :param fsync: ``fsync`` after every chunk (turn off only on a throw-away disk).
    :param max_file_bytes: split to a new file beyond this size [bytes]; 0 = never.
    :param max_file_duration_s: split to a new file after this much recording time [s];
        0 = never.
    :param queue_warn_messages: report back-pressure when this many messages wait.
    :param queue_max_messages: beyond this many waiting messages new ones are dropped (and
        counted, and reported) instead of exhausting the memory.
    :param disk_retry_s: after a full disk, try a new file this often [s].
    :param metadata_interval_s: a bag's ``metadata.yaml`` is rewritten after a flush at most
        this often [s] (and whenever a file starts or ends).
    """

    output: str
    compression: str = 'zstd'
    chunk_interval_s: float = 0.5
    chunk_size_bytes: int = 4 * 1024 * 1024
    fsync: bool = True
    max_file_bytes: int = 0
    max_file_duration_s: float = 0.0
    queue_warn_messages: int = 20_000
    queue_max_messages: int = 2_000_000
    disk_retry_s: float = 5.0
    metadata_interval_s: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, SETTINGS_PARAMS, ConfigError)  # the ranges; relations follow
        if not str(self.output):
            raise ConfigError('output: expected a bag directory or an MCAP file path, got an '
                              'empty string')
        if is_bag_output(self.output) and Path(self.output).exists() and any(
                Path(self.output).iterdir()):
            raise ConfigError(f'output: the bag directory {self.output} exists and is not '
                              'empty; pick a new one')
        if not is_bag_output(self.output):
            for p in (Path(self.output), split_path(self.output, 0)):
                if p.exists() or p.is_symlink():
                    raise ConfigError(f'output: {p} exists; pick a new file name (a recording '
                                      'never overwrites a file)')
        if self.metadata_interval_s <= 0:
            raise ConfigError(
                f'metadata_interval_s: expected > 0 s, got {self.metadata_interval_s}')
        if self.compression not in ('zstd', 'lz4', 'none'):
            raise ConfigError(
                f'compression: expected zstd, lz4 or none, got {self.compression!r}')
        if 0 < self.max_file_bytes < 64 * 1024:
            raise ConfigError('max_file_bytes: expected 0 (no split) or >= 65536 bytes, got '
                              f'{self.max_file_bytes}')
        if 0 < self.max_file_duration_s < 1.0:
            raise ConfigError('max_file_duration_s: expected 0 (no split) or >= 1 s, got '
                              f'{self.max_file_duration_s}')
        if self.queue_max_messages < self.queue_warn_messages:
            raise ConfigError(
                f'queue_max_messages: expected >= queue_warn_messages '
                f'({self.queue_warn_messages}), got {self.queue_max_messages}')
        if self.disk_retry_s <= 0:
            raise ConfigError(f'disk_retry_s: expected > 0 s, got {self.disk_retry_s}')

    @property
    def splitting(self) -> bool:
        """True if the recording is split into numbered files."""
        return self.max_file_bytes > 0 or self.max_file_duration_s > 0

    @property
    def is_bag(self) -> bool:
        """True if the output is a rosbag2 bag directory."""
        return is_bag_output(self.output)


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
        self._channels: dict[str, tuple[str, str]] = {}
        #: topic -> type_description_hash (RIHS01_...; the publishers', see add_topic)
        self._type_hashes: dict[str, str] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = False
        self._stats = RecorderStats()
        self._received = 0
        self._dropped_full = 0
        self._pending_metadata: list[tuple[str, dict[str, str]]] = []
        self._writer: mcap_io.Writer | None = None
        self._writer_cids: dict[str, int] = {}
        self._file_index = 0
        self._file_started_ns = 0
        self._last_flush = time.monotonic()
        self._next_retry = 0.0
        self._warned_queue = False
        self._reported_full = 0
        self._reported_full_at = 0.0
        self._unflushed = 0
        self._unflushed_topics: dict[str, int] = {}
        self._new_topics = False
        #: per file of a bag: name, first / last log time, messages (for metadata.yaml)
        self._bag_files: list[dict[str, Any]] = []
        self._file_written_at_open = 0
        self._batch_times: tuple[int, int] | None = None
        self._last_metadata = 0.0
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
        them; None: the installed type's (``mcap_io.installed_type_hash``).

        :raises ValueError: the topic was declared with another type.
        """
        full = mcap_io.normalize_type(type_name)
        with self._lock:
            known = self._channels.get(topic)
            if known is not None and known[0] != full:
                raise ConfigError(f'topic {topic}: recorded as {known[0]}, now offered as {full}')
            self._channels[topic] = (full, qos_yaml)
            self._type_hashes[topic] = (mcap_io.installed_type_hash(full) if type_hash is None
                                        else type_hash)
            self._new_topics = True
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
        a name (:func:`road2track_core.io.mcap_io.read_metadata` does).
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

    def _path_for(self, index: int) -> Path:
        if self.settings.is_bag:
            return Path(self.settings.output) / bag.file_name(self.settings.output, index)
        if self.settings.splitting:
            return split_path(self.settings.output, index)
        if index == 0:
            return Path(self.settings.output)
        # a retry after a full disk without splitting: a numbered continuation file
        return split_path(self.settings.output, index)

    def _open_next_file(self) -> bool:
        path = self._path_for(self._file_index)
        self._file_index += 1
        try:
            writer = mcap_io.Writer(path, chunk_size=self.settings.chunk_size_bytes,
                                    compression=self.settings.compression, exclusive=True)
            with self._lock:
                records = dict(self._metadata)
                self._pending_metadata.clear()
            for name, data in records.items():
                writer.add_metadata(name, data)
            writer.flush(fsync=self.settings.fsync)
            fsync_dir(path.parent)
        except OSError as e:
            self._write_failed(e, f'cannot create {path}')
            return False
        self._writer = writer
        self._writer_cids = {}
        self._new_topics = True
        self._file_started_ns = self._clock_ns()
        self._last_flush = time.monotonic()
        with self._lock:
            self._stats.files.append(str(path))
            self._stats.disk_full = False
            self._file_written_at_open = self._stats.written
        if self.settings.is_bag:
            self._bag_files.append({'path': path.name, 'start_ns': None, 'end_ns': None,
                                    'message_count': 0})
            self._write_bag_metadata()
        if self._file_index > 1:
            self._on_event(EventLevel.INFO, f'recording continues in {path}')
        return True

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
        with self._lock:  # the open chunk never reached the disk
            self._stats.written -= self._unflushed
            self._stats.dropped_write_error += self._unflushed
            for topic, n in self._unflushed_topics.items():
                self._stats.per_topic[topic] -= n
        self._unflushed = 0
        self._unflushed_topics = {}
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
            writer.add_metadata(RECORDER_RECORD + '.end', stats)
            writer.close()
            if self.settings.fsync:
                with open(writer.path, 'rb') as f:
                    os.fsync(f.fileno())
        except OSError as e:
            self._write_failed(e, f'cannot finish {writer.path}')
            return
        with self._lock:
            self._stats.bytes_written += writer.path.stat().st_size
        self._writer = None
        self._unflushed = 0
        self._unflushed_topics = {}
        self._write_bag_metadata()

    def _write_pending_metadata(self) -> None:
        with self._lock:
            pending, self._pending_metadata = self._pending_metadata, []
        for name, data in pending:
            self._writer.add_metadata(name, data)

    def _maybe_split(self) -> None:
        s = self.settings
        w = self._writer
        if w is None or not s.splitting:
            return
        too_big = s.max_file_bytes and w.bytes_written >= s.max_file_bytes
        too_long = (s.max_file_duration_s
                    and self._clock_ns() - self._file_started_ns >= s.max_file_duration_s * 1e9)
        if too_big or too_long:
            self._flush()
            self._finish_file(final=False)
            self._open_next_file()

    def _check_queue(self) -> None:
        n = len(self._queue)
        with self._lock:
            self._stats.queue_high_water = max(self._stats.queue_high_water, n)
        if n >= self.settings.queue_warn_messages and not self._warned_queue:
            self._warned_queue = True
            self._on_event(EventLevel.WARNING, f'back-pressure: {n} messages wait to be written '
                           f'(limit {self.settings.queue_max_messages}; beyond it '
                           f'messages are dropped)')
        elif self._warned_queue and n < self.settings.queue_warn_messages // 2:
            self._warned_queue = False
            self._on_event(EventLevel.INFO, f'back-pressure over: {n} messages wait')
        now = time.monotonic()
        if self._dropped_full != self._reported_full and now - self._reported_full_at >= 1.0:
            self._reported_full = self._dropped_full
            self._reported_full_at = now
            self._on_event(EventLevel.ERROR, f'{self._dropped_full} messages dropped so far: the '
                           f'write queue was full ({self.settings.queue_max_messages})')

    def _register_topics(self) -> None:
        """Register every declared topic as a channel of the open file.

        Done before a topic's first message, so the file lists every subscribed topic.
        """
        w = self._writer
        with self._lock:
            self._new_topics = False
            channels = dict(self._channels)
        if w is None:
            return
        for topic, (type_name, qos_yaml) in channels.items():
            if topic not in self._writer_cids:
                try:
                    self._writer_cids[topic] = w.channel(topic, type_name, qos_yaml,
                                                         self._type_hashes.get(topic, ''))
                except mcap_io.SchemaError as e:
                    with self._lock:
                        self._stats.last_error = str(e)
                    self._on_event(EventLevel.ERROR, f'topic {topic}: {e}')

    def _drain(self, budget: int = 5000) -> int:
        """Write up to ``budget`` queued messages; return how many were taken."""
        if self._new_topics:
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
        except (ConfigError, mcap_io.SchemaError) as e:
            self._queue.popleft()
            taken = 1
            with self._lock:
                self._stats.dropped_write_error += 1
                self._stats.last_error = str(e)
            self._on_event(EventLevel.ERROR, str(e))
        taken += sum(per_topic.values())
        with self._lock:
            written = sum(per_topic.values())
            self._stats.written += written
            for topic, n in per_topic.items():
                self._stats.per_topic[topic] = self._stats.per_topic.get(topic, 0) + n
                self._unflushed_topics[topic] = self._unflushed_topics.get(topic, 0) + n
        self._unflushed += written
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
        q, cids = self._queue, self._writer_cids
        write, popleft, get = w.write_channel, q.popleft, per_topic.get
        # a size split is due mid-batch: stop then (looked at every SPLIT_CHECK messages), so a
        # file outgrows max_file_bytes by at most that many messages, however full the queue
        limit = self.settings.max_file_bytes if self.settings.splitting else 0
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
                with self._lock:
                    type_name, qos = self._channels.get(topic, ('', ''))
                if not type_name:
                    raise ConfigError(f'topic {topic}: message queued before add_topic()')
                cid = cids[topic] = w.channel(topic, type_name, qos,
                                              self._type_hashes.get(topic, ''))
            write(cid, data, log_ns, pub_ns)
            popleft()
            taken += 1
            per_topic[topic] = get(topic, 0) + 1
        if taken:
            bt = self._batch_times
            self._batch_times = (lo, hi) if bt is None else (min(bt[0], lo), max(bt[1], hi))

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
        self._unflushed = 0
        self._unflushed_topics = {}
        with self._lock:
            self._stats.chunks += 1
        if self._last_flush - self._last_metadata >= self.settings.metadata_interval_s:
            self._write_bag_metadata()

    def _write_bag_metadata(self) -> None:
        """Rewrite the bag's metadata.yaml with what is on the disk now (bags only)."""
        if not self.settings.is_bag or not self._bag_files:
            return
        with self._lock:
            written = self._stats.written - self._unflushed
            counts = dict(self._stats.per_topic)
            for topic, n in self._unflushed_topics.items():
                counts[topic] = counts.get(topic, 0) - n
            channels = dict(self._channels)
        current = self._bag_files[-1]  # the file being written (or just finished)
        current['message_count'] = written - self._file_written_at_open
        if self._batch_times is not None:
            lo, hi = self._batch_times
            current['start_ns'] = lo if current['start_ns'] is None else min(
                current['start_ns'], lo)
            current['end_ns'] = hi if current['end_ns'] is None else max(current['end_ns'], hi)
            self._batch_times = None
        topics = [bag.topic_entry(t, ty, q, counts.get(t, 0), self._type_hashes.get(t, ''))
                  for t, (ty, q) in channels.items()]
        try:
            bag.write_metadata(self.settings.output,
                               bag.bag_information(self._bag_files, topics),
                               fsync=self.settings.fsync)
        except OSError as e:
            with self._lock:
                self._stats.last_error = f'cannot write {self.settings.output}/metadata.yaml: {e}'
        self._last_metadata = time.monotonic()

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


def recover(src: str | os.PathLike, dst: str | os.PathLike | None = None) -> dict[str, Any]:
    """Rewrite a truncated recording as a complete, indexed MCAP file, or a bag as a bag.

    :param src: the damaged file, or a bag directory (never modified).
    :param dst: output; default ``<src stem>.recovered.mcap`` beside a file, and the bag
        directory ``<src>_recovered`` beside a bag: every MCAP file of the bag rewritten
        complete, and a ``metadata.yaml`` rebuilt from them (like ``ros2 bag reindex``).
    :returns: the summary of :func:`road2track_core.io.mcap_io.recover` plus ``"output"`` (for a
        bag: the sums over its files, and ``"files"``).
    """
    src = Path(src)
    if src.is_dir():
        return _recover_bag(src, Path(dst) if dst is not None else
                            src.with_name(f'{src.name}_recovered'))
    out = Path(dst) if dst is not None else src.with_name(f'{src.stem}.recovered.mcap')
    result = mcap_io.recover(src, out)
    result['output'] = str(out)
    return result


def recording_files(path: str | os.PathLike) -> list[Path]:
    """Return the MCAP files of a recording: a bag's, a loose file, or its numbered splits."""
    p = Path(path)
    if p.is_dir() or p.is_file():
        return bag.mcap_files(p)
    return sorted(p.parent.glob(f'{p.stem}_[0-9][0-9][0-9]{p.suffix or ".mcap"}'),
                  key=bag.split_key)


def repair(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Make a crashed recording readable by every tool, in place; return what was repaired.

    Each file without its end (a recorder killed, a power cut) is rewritten complete, with
    every message that had reached the disk (:func:`road2track_core.io.mcap_io.recover`, checked
    by counting the new file's messages), and put in the old one's place; a bag's
    ``metadata.yaml`` is then rebuilt from its files. Complete files are not touched. The
    launcher (:mod:`road2track.bringup.launch`) calls this when a recorder dies.

    :returns: per repaired file ``{"file", "messages", "stopped_at"}``.
    :raises OSError: a file cannot be rewritten (a full disk): the crashed file stays as it
        was (the suite's readers still read it, ``record --recover`` later).
    """
    files = recording_files(path)
    repaired = []
    for f in files:
        if mcap_io.is_complete(f):
            continue
        tmp = f.with_name(f'.{f.name}.repairing')
        try:
            r = mcap_io.recover(f, tmp)
            kept = sum(1 for _ in mcap_io.iter_records(tmp, on_damage=None,
                                                       log_time_order=False))
            if kept != r['messages']:
                raise OSError(f'{f}: the repaired copy holds {kept} of {r["messages"]} '
                              'messages; left as it was')
            os.replace(tmp, f)
        finally:
            tmp.unlink(missing_ok=True)
            Path(f'{tmp}.partial').unlink(missing_ok=True)
        fsync_dir(f.parent)
        repaired.append({'file': str(f), 'messages': r['messages'],
                         'stopped_at': r['stopped_at']})
    p = Path(path)
    if p.is_dir() and files and (repaired or not bag.is_bag(p)):
        bag.write_metadata(p, bag.metadata_from_files(p, files))
    return repaired


def _recover_bag(src: Path, out: Path) -> dict[str, Any]:
    files = bag.mcap_files(src)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f'{out}: exists and is not empty')
    out.mkdir(parents=True, exist_ok=True)
    total: dict[str, Any] = {'messages': 0, 'channels': 0, 'metadata': 0, 'complete': True,
                             'stopped_at': '', 'first_time_ns': None, 'last_time_ns': None}
    written = []
    for i, f in enumerate(files):
        dst = out / bag.file_name(out, i)
        r = mcap_io.recover(f, dst)
        written.append(dst)
        for k in ('messages', 'channels', 'metadata'):
            total[k] += r[k]
        total['complete'] = total['complete'] and r['complete']
        total['stopped_at'] = total['stopped_at'] or (r['stopped_at'] and f'{f.name}: '
                                                      f'{r["stopped_at"]}')
        for k, pick in (('first_time_ns', min), ('last_time_ns', max)):
            if r[k] is not None:
                total[k] = r[k] if total[k] is None else pick(total[k], r[k])
    bag.write_metadata(out, bag.metadata_from_files(out, written))
    total['output'] = str(out)
    total['files'] = [str(f) for f in written]
    return total


#: The fields that name a session; a ``session`` message that changes one is another session.
SESSION_IDENTITY = ('participant_id', 'condition', 'session_number', 'run_id')


class RunIdentity:
    """The one session and the one plan of a run; a second of either is refused.

    The first ``session`` message names the run's session (its identity fields, filled in as
    they come: an empty field may get a value later; its ``state`` changes freely), the first
    ``plan`` message its plan (by SHA-256). A message naming another session or another plan
    (a second run on the same graph) is refused: the recorder does not write it, and says why,
    so a bag never mixes two runs' sessions or plans.
    """

    def __init__(self) -> None:
        self.session: dict[str, Any] = {}
        self.plan: tuple[str, str] | None = None  # (sha256, plan_id)
        self.refused: list[str] = []

    def check_session(self, values: Mapping[str, Any]) -> str | None:
        """Return why a session message is refused (None: it is this run's session)."""
        for key in SESSION_IDENTITY:
            given, known = values.get(key), self.session.get(key)
            if given in ('', 0, None) or known in ('', 0, None) or given == known:
                continue
            ours = ' '.join(str(self.session.get(k, '')) for k in SESSION_IDENTITY)
            theirs = ' '.join(str(values.get(k, '')) for k in SESSION_IDENTITY)
            return self._refuse(f'a second session on the session topic ({theirs}; this run '
                                f'records {ours}): not recorded; is another run on this '
                                'ROS domain?')
        for key in SESSION_IDENTITY:
            if values.get(key) not in ('', 0, None):
                self.session[key] = values[key]
        return None

    def check_plan(self, sha256: str, plan_id: str) -> str | None:
        """Return why a plan message is refused (None: it is this run's plan)."""
        key = (sha256 or plan_id, plan_id)
        if self.plan is None:
            self.plan = key
            return None
        if key[0] == self.plan[0]:
            return None
        return self._refuse(f'a second plan on the plan topic ({plan_id}, sha256 '
                            f'{sha256[:12]}; this run records {self.plan[1]}, sha256 '
                            f'{self.plan[0][:12]}): not recorded; is another run on this ROS '
                            'domain?')

    def _refuse(self, text: str) -> str:
        self.refused.append(text)
        return text


def topic_matches(topic: str, include: Iterable[str], exclude: Iterable[str]) -> bool:
    """Return True if ``topic`` is to be recorded.

    ``include`` (empty = every topic) and ``exclude`` hold topic names, compared with and
    without the leading ``/``, or regular expressions in ``re:<pattern>`` form.
    """
    import re

    def match(pattern: str) -> bool:
        if pattern.startswith('re:'):
            return re.fullmatch(pattern[3:], topic) is not None
        return pattern.lstrip('/') == topic.lstrip('/')

    include = list(include)
    if include and not any(match(p) for p in include):
        return False
    return not any(match(p) for p in exclude)
