"""The suite's MCAP writer: profile ``ros2``, ``cdr`` messages, embedded ``ros2msg`` definitions.

Any reader (rosbags, the mcap CLI, Foxglove) can decode the files. :class:`Writer` takes either
plain Python values (dicts or objects with the message's field names) or already-serialized CDR
bytes (the recorder's fast path).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import os
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from road2track_core.io._ros2_dynamic import cdr_encoder
from road2track_core.io.mcap_schema import installed_type_hash, message_definition, normalize_type


class Writer:
    """An MCAP file with the ``ros2`` profile, zstd-compressed chunks, embedded definitions.

    Use as a context manager; :meth:`close` is safe to call twice.

    :param path: file to create (parent folders are created).
    :param chunk_size: bytes per chunk; smaller chunks lose less on a crash.
    :param compression: ``'zstd'``, ``'lz4'`` or ``'none'``.
    :param metadata: ``{name: {key: value}}`` records written at the start.
    :param exclusive: refuse a ``path`` that exists (``FileExistsError``) instead of
        overwriting it (the recorder: a recording never replaces a file).
    """

    def __init__(self, path: str | os.PathLike, chunk_size: int = 1024 * 1024,
                 compression: str = 'zstd',
                 metadata: dict[str, dict[str, str]] | None = None,
                 exclusive: bool = False) -> None:
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}.get(compression)
        if comp is None:
            raise ValueError(f'compression: expected zstd, lz4 or none, got {compression!r}')
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, 'xb' if exclusive else 'wb')  # noqa: SIM115 - close()
        self._writer = _McapWriter(self._file, chunk_size=chunk_size, compression=comp)
        self._writer.start(profile='ros2', library='road2track')
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, Any] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence: dict[int, int] = {}
        self._closed = False
        for name, data in (metadata or {}).items():
            self.add_metadata(name, data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write one metadata record (values are converted to strings)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def _schema(self, type_name: str) -> int:
        full = normalize_type(type_name)
        if full not in self._schemas:
            text = message_definition(full)
            self._schemas[full] = self._writer.register_schema(
                name=full, encoding='ros2msg', data=text.encode())
            self._encoders[full] = type_encoder(full, text)
        return self._schemas[full]

    def channel(self, topic: str, type_name: str, qos_yaml: str = '',
                type_hash: str | None = None) -> int:
        """Register ``topic`` with ``type_name`` (once) and return its channel id.

        The channel metadata is rosbag2's (Jazzy): ``offered_qos_profiles`` and
        ``topic_type_hash``.

        :param type_hash: ``RIHS01_...`` of the publishers' type ('' unknown); None: the
            installed type's (:func:`installed_type_hash`), whose definition is embedded.
        :raises ValueError: the topic was registered with another type.
        """
        full = normalize_type(type_name)
        if topic in self._channels:
            cid, known = self._channels[topic]
            if known != full:
                raise ValueError(f'topic {topic}: registered as {known}, now given {full}')
            return cid
        meta = {'offered_qos_profiles': qos_yaml} if qos_yaml else {}
        meta['topic_type_hash'] = installed_type_hash(full) if type_hash is None else type_hash
        cid = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schema(full), metadata=meta)
        self._channels[topic] = (cid, full)
        self._sequence[cid] = 0
        return cid

    def write(self, topic: str, type_name: str, message: Any, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Write ``message`` (dict/object, or CDR ``bytes``) on ``topic`` at ``log_time_ns``."""
        cid = self.channel(topic, type_name)
        if isinstance(message, (bytes, bytearray, memoryview)):
            data = bytes(message)
        else:
            data = self._encoders[normalize_type(type_name)](message)
        seq = self._sequence[cid]
        self._sequence[cid] = seq + 1
        self._writer.add_message(
            channel_id=cid, log_time=int(log_time_ns),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            data=data, sequence=seq)

    def write_channel(self, channel_id: int, data: bytes, log_time_ns: int,
                      publish_time_ns: int | None = None) -> None:
        """Write CDR ``data`` on a channel from :meth:`channel` (the recorder's fast path)."""
        seq = self._sequence[channel_id]
        self._sequence[channel_id] = seq + 1
        self._writer.add_message(
            channel_id=channel_id, log_time=log_time_ns,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            data=data, sequence=seq)

    def flush(self, fsync: bool = True) -> None:
        """Close the open chunk, write it out and (by default) ``fsync`` the file.

        Everything written before this call survives a crash or power loss afterwards: the
        file then reads with a streaming reader, and :func:`recover` rebuilds its index.
        """
        self._writer.flush()
        if fsync:
            os.fsync(self._file.fileno())

    @property
    def bytes_written(self) -> int:
        """Bytes of the file written so far (the open chunk not included)."""
        return self._file.tell()

    def abandon(self) -> None:
        """Close the file without finishing it (after a write error such as a full disk).

        The file keeps what reached the disk; :func:`recover` makes it indexed again.
        """
        if self._closed:
            return
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass

    def close(self) -> None:
        """Finish the file (summary, index) and close it."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def qos_profiles_yaml(profiles: Iterable[dict[str, Any]]) -> str:
    """Return rosbag2's ``offered_qos_profiles`` channel metadata for ``profiles``.

    Each profile is a dict with ``history`` (``keep_last``/``keep_all``), ``depth``,
    ``reliability`` (``reliable``/``best_effort``) and ``durability``
    (``volatile``/``transient_local``); the time fields are written as rosbag2 writes
    "unspecified" (0 s, 0 ns) unless given as ``(sec, nsec)``.
    """
    lines = []
    for p in profiles:
        lines.append(f"- history: {p.get('history', 'keep_last')}")
        lines.append(f"  depth: {int(p.get('depth', 10))}")
        lines.append(f"  reliability: {p.get('reliability', 'reliable')}")
        lines.append(f"  durability: {p.get('durability', 'volatile')}")
        for key in ('deadline', 'lifespan'):
            sec, nsec = p.get(key, (0, 0))
            lines += [f'  {key}:', f'    sec: {int(sec)}', f'    nsec: {int(nsec)}']
        lines.append(f"  liveliness: {p.get('liveliness', 'automatic')}")
        sec, nsec = p.get('liveliness_lease_duration', (0, 0))
        lines += ['  liveliness_lease_duration:', f'    sec: {int(sec)}', f'    nsec: {int(nsec)}']
        lines.append('  avoid_ros_namespace_conventions: false')
    return '\n'.join(lines) + ('\n' if lines else '')


def type_encoder(type_name: str, definition: str = '') -> Callable[[Any], bytes]:
    """Return the CDR encoder (dict or object with the field names -> bytes) of ``type_name``.

    :param definition: its ``ros2msg`` text; default: the installed one.
    :raises SchemaError: no definition given and none installed.
    """
    full = normalize_type(type_name)
    return cdr_encoder(full, definition or message_definition(full))
