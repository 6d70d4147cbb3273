"""MCAP files of the suite, written and read without rclpy (profile ``ros2``, ``cdr`` messages).

Message definitions are embedded as ``ros2msg`` schemas exactly as rosbag2 writes them: the
type's own ``.msg`` text, then one block per nested type, each headed by a line of 80 ``=`` and
``MSG: pkg/Type``.  Any reader (rosbags, the mcap CLI, Foxglove) can decode the files.

``Writer`` takes either plain Python values (dicts or objects with the message's field names,
encoded by mcap-ros2-support) or already-serialized CDR bytes (the recorder's fast path).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
from typing import Any

from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter
from mcap_ros2._dynamic import serialize_dynamic

from road2track_core.errors import ConfigError, Error

PRIMITIVES = {
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring',
}
SEPARATOR = '=' * 80


class SchemaError(Error, LookupError):
    """A message type or its definition cannot be found."""


def normalize_type(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``."""
    parts = type_name.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3:
        return type_name
    raise SchemaError(f'expected a message type like "pkg/msg/Type", got {type_name!r}')


def _share_dirs() -> list[Path]:
    dirs = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share')
    return dirs


def _msg_text(full_type: str) -> str:
    pkg, kind, name = full_type.split('/')
    for share in _share_dirs():
        path = share / pkg / kind / f'{name}.msg'
        if path.is_file():
            return path.read_text()
    raise SchemaError(
        f'no definition of {full_type} on AMENT_PREFIX_PATH '
        f'(looked for share/{pkg}/{kind}/{name}.msg); run scripts/setup.sh')


_TYPE_HASHES: dict[str, str] = {}


def installed_type_hash(type_name: str) -> str:
    """Return the type hash (``RIHS01_<64 hex>``) of an installed message type, '' if unknown.

    Read from the type description rosidl installs beside the definition
    (``share/<pkg>/msg/<Type>.json``, its ``type_hashes``): the hash rclpy reports for an
    endpoint of that type (``TopicEndpointInfo.topic_type_hash``) and rosbag2 records.
    """
    import json

    full = normalize_type(type_name)
    if full not in _TYPE_HASHES:
        pkg, kind, name = full.split('/')
        found = ''
        for share in _share_dirs():
            path = share / pkg / kind / f'{name}.json'
            try:
                hashes = json.loads(path.read_text()).get('type_hashes', [])
            except (OSError, ValueError, AttributeError):
                continue
            found = next((h.get('hash_string', '') for h in hashes
                          if isinstance(h, dict) and h.get('type_name') == full), '')
            break
        _TYPE_HASHES[full] = found
    return _TYPE_HASHES[full]


def _field_types(text: str, own_pkg: str) -> list[str]:
    out = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or '=' in tokens[1] or '=' in tokens[0]:
            continue  # constant
        base = re.sub(r'\[.*\]$', '', tokens[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES or base.startswith(('string<', 'wstring<')):
            continue
        if base == 'Header':
            out.append('std_msgs/msg/Header')
        elif '/' in base:
            out.append(normalize_type(base))
        else:
            out.append(f'{own_pkg}/msg/{base}')
    return out


def message_definition(type_name: str) -> str:
    """Return the ``ros2msg`` schema text of ``type_name`` with every nested definition."""
    root = normalize_type(type_name)
    root_text = _msg_text(root)
    seen: list[str] = []
    texts: dict[str, str] = {}

    def visit(full: str, text: str) -> None:
        for dep in _field_types(text, full.split('/')[0]):
            if dep not in texts:
                texts[dep] = _msg_text(dep)
                seen.append(dep)
                visit(dep, texts[dep])

    visit(root, root_text)
    blocks = [root_text.rstrip('\n')]
    for dep in seen:
        pkg, _, name = dep.split('/')
        blocks.append(f'{SEPARATOR}\nMSG: {pkg}/{name}\n{texts[dep].rstrip(chr(10))}')
    return '\n'.join(blocks) + '\n'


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
            self._encoders[full] = serialize_dynamic(full, text)[full]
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


MAGIC = b'\x89MCAP0\r\n'
#: Largest record the readers accept [bytes]; a damaged length field cannot allocate more.
RECORD_SIZE_LIMIT = 1 << 28


class McapReadError(ConfigError):
    """A file is not MCAP, or is damaged where reading cannot go on (the message names it)."""


def _what(e: BaseException) -> str:
    text = str(e).strip()
    text = text if len(text) <= 160 else text[:160] + '...'
    return f'{type(e).__name__}: {text}' if text else type(e).__name__


def check_mcap(path: str | os.PathLike) -> Path:
    """Return ``path`` if it is a file that starts with the MCAP magic.

    :raises FileNotFoundError: no such file.
    :raises McapReadError: a folder, an empty file, or a file that is not MCAP.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f'no such MCAP file: {path}')
    if not path.is_file():
        raise McapReadError(f'{path}: not a file, expected an MCAP recording')
    with open(path, 'rb') as f:
        magic = f.read(len(MAGIC))
    if not magic:
        raise McapReadError(f'{path}: empty file, expected an MCAP recording')
    if magic != MAGIC:
        raise McapReadError(f'{path} is not an MCAP file (it starts with {magic[:8]!r}; an MCAP '
                            f'file starts with {MAGIC!r})')
    return path


def stream_reader(f: Any, validate_crcs: bool = False) -> Any:
    """Return an ``mcap`` StreamReader over ``f`` that stops at zeroed or absurd records.

    A file whose end was never written (a crash on a file system that pre-allocates, a sparse
    file) holds zero bytes, which the plain reader skips as 9-byte unknown records one by one:
    minutes per 100 MB. Opcode 0 is not an MCAP record, so this reader raises at the first one;
    a record longer than :data:`RECORD_SIZE_LIMIT` raises too (no allocation).
    """
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    class _Reader(StreamReader):
        def _read_record(self, opcode: int, length: int) -> Any:
            if opcode == 0:
                raise McapError('a record with opcode 0x00 (zero bytes where records should be: '
                                'the file was not fully written)')
            return super()._read_record(opcode, length)

    return _Reader(f, validate_crcs=validate_crcs, record_size_limit=RECORD_SIZE_LIMIT)


def _damage_text(path: Path, e: BaseException, read_on: bool = True) -> str:
    if read_on:
        return (f'{path} ends early or is damaged ({_what(e)}); read up to there; '
                f'road2track record --recover {path} writes a complete copy')
    return (f'{path}: ends early or is damaged ({_what(e)}); road2track record --recover '
            f'{path} writes a complete copy of what is readable')


def warn_damage(text: str) -> None:
    """The readers' default ``on_damage``: one ``warning:`` line on stderr, and read on.

    A recording whose recorder was killed (its last split has no end) is read up to where it
    ends, as a crash leaves it; the line names the file and ``record --recover``.
    """
    import sys

    print(f'warning: {text}', file=sys.stderr, flush=True)


def iter_records(path: str | os.PathLike, topics: Iterable[str] | None = None,
                 on_damage: Callable[[str], None] | None = warn_damage,
                 log_time_order: bool = True) -> Iterator[tuple[Any, Any, Any]]:
    """Yield ``(schema, channel, message)`` records of an MCAP file, tolerating damage.

    A file closed cleanly is read through its index in log-time order (file order with
    ``log_time_order=False``: cheaper, for callers that sort); a file cut short (a crash, a
    power cut) is read record by record in file order up to the damage.

    :param topics: only these topics (exact names as recorded); None = every topic.
    :param on_damage: called with a one-line description when the file ends early or is
        damaged (what came before is yielded); default :func:`warn_damage`; None raises
        :class:`McapReadError` instead (a reader that must have the whole file).
    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP, or damaged and no ``on_damage``.
    """
    from mcap.reader import make_reader

    path = check_mcap(path)
    wanted = None if topics is None else set(topics)

    def damaged(e: BaseException) -> None:
        if on_damage is None:
            raise McapReadError(_damage_text(path, e, read_on=False)) from e
        on_damage(_damage_text(path, e))

    with open(path, 'rb') as f:
        if is_complete(path):
            reader = make_reader(f)
            try:
                summary = reader.get_summary()
            except Exception:  # noqa: BLE001 - a damaged summary: read the data section
                summary = None
            if summary is not None and summary.chunk_indexes:
                try:
                    yield from reader.iter_messages(
                        topics=None if wanted is None else sorted(wanted),
                        log_time_order=log_time_order)
                except Exception as e:  # noqa: BLE001 - any parser error names the file
                    damaged(e)
                return
            f.seek(0)
        yield from _stream_messages(f, wanted, damaged)


def _stream_messages(f: Any, wanted: set[str] | None,
                     damaged: Callable[[BaseException], None]) -> Iterator[tuple[Any, Any, Any]]:
    """Yield ``(schema, channel, message)`` of the ``wanted`` topics record by record.

    In file order, up to the first damaged record (then ``damaged`` is called with the error).
    """
    from mcap.records import Channel, Message, Schema

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    try:
        for record in stream_reader(f).records:
            if isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is not None and (wanted is None or channel.topic in wanted):
                    yield schemas.get(channel.schema_id), channel, record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
    except Exception as e:  # noqa: BLE001 - the damaged end of a crashed recording
        damaged(e)


def _summary_or_records(path: str | os.PathLike, from_reader: Callable[[Any], Any],
                        on_record: Callable[[Any], None]) -> Any:
    """Return ``from_reader(reader)`` of a file closed cleanly, else stream its records.

    A file cut short, or one whose summary is damaged (``from_reader`` raises or returns
    None), is read record by record into ``on_record`` up to the damage; None is returned.

    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP.
    """
    from mcap.reader import make_reader

    path = check_mcap(path)
    with open(path, 'rb') as f:
        if is_complete(path):
            try:
                got = from_reader(make_reader(f))
            except Exception:  # noqa: BLE001 - a damaged summary: read the data section
                got = None
            if got is not None:
                return got
            f.seek(0)
        try:
            for record in stream_reader(f).records:
                on_record(record)
        except Exception:  # noqa: BLE001 - what was readable before the damage
            pass
    return None


def topic_types(path: str | os.PathLike) -> dict[str, str]:
    """Return ``{topic: type}`` of an MCAP file (from the summary, else the readable part).

    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP.
    """
    from mcap.records import Channel, Schema

    def from_summary(reader: Any) -> dict[str, str] | None:
        summary = reader.get_summary()
        if summary is None:
            return None
        return {c.topic: summary.schemas[c.schema_id].name if c.schema_id in summary.schemas
                else '' for c in summary.channels.values()}

    schemas: dict[int, str] = {}
    out: dict[str, str] = {}

    def on_record(record: Any) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            out.setdefault(record.topic, schemas.get(record.schema_id, ''))

    got = _summary_or_records(path, from_summary, on_record)
    return got if got is not None else out


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None,
                  on_damage: Callable[[str], None] | None = warn_damage
                  ) -> Iterator[tuple[str, Any, int]]:
    """Yield ``(topic, message, log_time_ns)`` from a suite MCAP file in log-time order.

    Messages are decoded with the definitions embedded in the file (no rclpy needed). A file
    cut short is read in file order up to the damage (see :func:`iter_records`).

    :param on_damage: see :func:`iter_records`.
    :raises FileNotFoundError: ``path`` does not exist.
    :raises McapReadError: not MCAP, damaged (without ``on_damage``), or a message that its
        embedded definition does not decode.
    """
    decoders: dict[int, Any] = {}
    for schema, channel, message in iter_records(path, topics, on_damage):
        decoder = decoders.get(channel.id)
        if decoder is None:
            decoder = decoders[channel.id] = channel_decoder(path, schema, channel)
        yield channel.topic, decode_one(path, channel, message, decoder), message.log_time


def channel_decoder(path: str | os.PathLike, schema: Any, channel: Any) -> Callable[[bytes], Any]:
    """Return the decoder (CDR bytes -> message object) of a recorded channel.

    :raises McapReadError: the embedded definition does not parse, or the channel is not
        cdr/ros2msg (the message names the file and topic).
    """
    from mcap_ros2.decoder import DecoderFactory

    try:
        decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
    except Exception as e:  # noqa: BLE001 - a broken embedded definition
        raise McapReadError(f'{path}: topic {channel.topic}: the embedded message '
                            f'definition does not parse ({_what(e)})') from e
    if decoder is None:
        raise McapReadError(f'{path}: topic {channel.topic}: no decoder for '
                            f'{channel.message_encoding!r} messages (schema '
                            f'{getattr(schema, "encoding", "none")!r}); expected cdr/ros2msg')
    return decoder


def type_decoder(type_name: str, definition: str = '') -> Callable[[bytes], Any]:
    """Return a decoder of ``type_name`` CDR bytes from its ``ros2msg`` definition.

    :param definition: the definition embedded in a recording; default: the installed one.
    :raises SchemaError: no definition given and none installed.
    """
    from mcap_ros2._dynamic import generate_dynamic

    key = (type_name, definition)
    if key not in _TYPE_DECODERS:
        _TYPE_DECODERS[key] = generate_dynamic(
            type_name, definition or message_definition(type_name))[type_name]
    return _TYPE_DECODERS[key]


_TYPE_DECODERS: dict[tuple[str, str], Callable[[bytes], Any]] = {}


#: Messages at least this long are decoded once per process for equal bytes [bytes].
BIG_MESSAGE_BYTES = 64 * 1024
_BIG_DECODED: dict[tuple[str, bytes, bytes], Any] = {}


def decode_one(path: str | os.PathLike, channel: Any, message: Any,
               decoder: Callable[[bytes], Any], schema: Any = None) -> Any:
    """Decode one message; bad CDR bytes raise :class:`McapReadError` naming file and topic.

    A large message (:data:`BIG_MESSAGE_BYTES`, e.g. the latched plan every test-track run
    records) whose exact bytes were decoded before in this process with the same ``schema``
    is returned from a small cache: treat decoded messages as read-only.
    """
    data = message.data
    key = None
    if schema is not None and len(data) >= BIG_MESSAGE_BYTES:
        import hashlib

        key = (schema.name, hashlib.blake2b(schema.data, digest_size=20).digest(),
               hashlib.blake2b(data, digest_size=20).digest())
        if key in _BIG_DECODED:
            return _BIG_DECODED[key]
    try:
        decoded = decoder(data)
        if key is not None:
            if len(_BIG_DECODED) >= 8:
                _BIG_DECODED.pop(next(iter(_BIG_DECODED)))
            _BIG_DECODED[key] = decoded
        return decoded
    except Exception as e:  # noqa: BLE001 - bad CDR bytes
        raise McapReadError(f'{path}: topic {channel.topic}: a message at log time '
                            f'{message.log_time * 1e-9:.3f} s does not decode '
                            f'({_what(e)})') from e


def read_metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """Return every metadata record of an MCAP file as ``{name: {key: value}}``.

    A file cut short gives the records before the damage.

    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP.
    """
    from mcap.records import Metadata

    out: dict[str, dict[str, str]] = {}

    def on_record(record: Any) -> None:
        if isinstance(record, Metadata):
            out[record.name] = dict(record.metadata)

    got = _summary_or_records(
        path, lambda reader: {m.name: dict(m.metadata) for m in reader.iter_metadata()},
        on_record)
    return got if got is not None else out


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


def is_complete(path: str | os.PathLike) -> bool:
    """Return True if ``path`` ends with an MCAP footer and magic (closed cleanly)."""
    path = Path(path)
    with open(path, 'rb') as f:
        if path.stat().st_size < 8 + 9 + 20 + 8:
            return False
        f.seek(-(9 + 20 + 8), os.SEEK_END)
        tail = f.read()
    return tail[:1] == b'\x02' and tail[-8:] == b'\x89MCAP0\r\n'


def recover(src: str | os.PathLike, dst: str | os.PathLike) -> dict[str, Any]:
    """Rewrite a truncated MCAP file (crash, power loss, full disk) as a complete one.

    Reads ``src`` record by record (schemas, channels, metadata, attachments, the messages of
    every complete chunk) up to the first damaged or missing record, and writes them to ``dst``
    with a fresh summary and index. ``src`` is never modified.

    :returns: ``{"messages", "channels", "metadata", "first_time_ns", "last_time_ns",
        "complete", "stopped_at"}``: ``complete`` is True if ``src`` needed no repair;
        ``stopped_at`` says why reading stopped (``"footer"`` or the error met).
    :raises FileNotFoundError: ``src`` does not exist.
    :raises ValueError: ``src`` and ``dst`` are the same file, or ``src`` is not MCAP.
    """
    from mcap.exceptions import InvalidMagic

    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f'no such MCAP file: {src}')
    if dst.exists() and dst.resolve() == src.resolve():
        raise ValueError(f'recover: output {dst} must differ from the input')
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + '.partial')
    with open(src, 'rb') as fin, open(tmp, 'wb') as fout:
        copier = _RecordCopier(_McapWriter(fout, compression=CompressionType.ZSTD))
        try:
            copier.copy_readable(fin)
        except InvalidMagic as e:  # before the header: not MCAP at all
            fout.close()
            tmp.unlink(missing_ok=True)
            raise ValueError(f'recover: {src} is not an MCAP file ({e})') from e
        if not copier.started:
            fout.close()
            tmp.unlink(missing_ok=True)
            raise ValueError(f'recover: {src} holds no MCAP header')
        copier.writer.finish()
        fout.flush()
        os.fsync(fout.fileno())
    os.replace(tmp, dst)
    return copier.result


class _RecordCopier:
    """Copies the records of an MCAP stream into a fresh writer, for :func:`recover`."""

    def __init__(self, writer: _McapWriter) -> None:
        self.writer = writer
        self.started = False
        self.schema_ids: dict[int, int] = {}
        self.channel_ids: dict[int, int] = {}
        self.result: dict[str, Any] = {
            'messages': 0, 'channels': 0, 'metadata': 0, 'first_time_ns': None,
            'last_time_ns': None, 'complete': False, 'stopped_at': ''}

    def copy_readable(self, fin: Any) -> None:
        """Copy up to the first damaged record; ``result['stopped_at']`` says where it stopped.

        :raises mcap.exceptions.InvalidMagic: the stream does not start as MCAP.
        """
        from mcap.exceptions import InvalidMagic

        try:
            for record in stream_reader(fin, validate_crcs=True).records:
                self.copy(record)
        except InvalidMagic as e:
            if not self.started:
                raise
            self.result['stopped_at'] = f'damaged end: {type(e).__name__}: {e}'
        except Exception as e:  # noqa: BLE001 - any damage ends the readable part
            self.result['stopped_at'] = f'truncated: {type(e).__name__}: {e}'.rstrip(': ')

    def copy(self, record: Any) -> None:
        """Copy one record (the first starts the output with the input's profile)."""
        from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema

        w, result = self.writer, self.result
        if not self.started:
            w.start(profile=getattr(record, 'profile', 'ros2'), library='road2track recover')
            self.started = True
        if isinstance(record, Schema):
            if record.id not in self.schema_ids:
                self.schema_ids[record.id] = w.register_schema(
                    record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            if record.id not in self.channel_ids:
                self.channel_ids[record.id] = w.register_channel(
                    record.topic, record.message_encoding,
                    self.schema_ids.get(record.schema_id, 0), dict(record.metadata))
                result['channels'] += 1
        elif isinstance(record, Message):
            self._message(record)
        elif isinstance(record, Metadata):
            w.add_metadata(record.name, dict(record.metadata))
            result['metadata'] += 1
        elif isinstance(record, Attachment):
            w.add_attachment(record.create_time, record.log_time, record.name,
                             record.media_type, record.data)
        elif isinstance(record, Footer):
            result['complete'] = True
            result['stopped_at'] = 'footer'

    def _message(self, record: Any) -> None:
        cid = self.channel_ids.get(record.channel_id)
        if cid is None:
            return
        self.writer.add_message(cid, record.log_time, record.data, record.publish_time,
                                record.sequence)
        result = self.result
        result['messages'] += 1
        t = record.log_time
        if result['first_time_ns'] is None or t < result['first_time_ns']:
            result['first_time_ns'] = t
        if result['last_time_ns'] is None or t > result['last_time_ns']:
            result['last_time_ns'] = t


# --- summary, and the fast reader of whole files ---------------------------------------------

def read_summary(path: str | os.PathLike) -> Any | None:
    """Return the ``mcap`` summary of a file closed cleanly; None if cut short or damaged.

    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP.
    """
    from mcap.reader import make_reader

    path = check_mcap(path)
    if not is_complete(path):
        return None
    with open(path, 'rb') as f:
        try:
            return make_reader(f).get_summary()
        except Exception:  # noqa: BLE001 - a damaged summary is no summary
            return None


def recorded_qos(path: str | os.PathLike) -> dict[str, str]:
    """Return ``{topic: offered QoS YAML}`` from the summary (empty for a file cut short)."""
    summary = read_summary(path)
    out: dict[str, str] = {}
    for c in (summary.channels.values() if summary is not None else ()):
        out.setdefault(c.topic, c.metadata.get('offered_qos_profiles', ''))
    return out


def time_span_ns(path: str | os.PathLike) -> tuple[int, int] | None:
    """Return ``(first, last)`` message log time [ns] from the statistics, or None."""
    summary = read_summary(path)
    st = summary.statistics if summary is not None else None
    if st is None or not st.message_count:
        return None
    return st.message_start_time, st.message_end_time


#: VehicleState float64 fields, in message order (the vectorised decoder's layout).
STATE_FLOAT_FIELDS = ('ax_mps2', 'ay_mps2', 'az_mps2', 'roll_rate_radps', 'pitch_rate_radps',
                      'yaw_rate_radps', 'speed_mps', 'steering_angle_rad')
_CDR_LE = b'\x00\x01\x00\x00'


def _state_layout(first: bytes) -> int | None:
    """Offset of the first float64 after the encapsulation header, or None (unknown layout).

    Layout (XCDR1 little-endian, as every ROS 2 middleware and mcap-ros2 write it; offsets
    after the 4-byte header, aligned to the field's size): int32 stamp.sec, uint32
    stamp.nanosec, uint32 length of frame_id with its NUL and the characters, then 8 float64
    at ``p`` = 12 + length rounded up to 8, bool has_pose at p+64, 3 float64 at p+72, uint32
    sequence at p+96.
    """
    if len(first) < 16 or first[:4] != _CDR_LE:
        return None
    p = (12 + int.from_bytes(first[12:16], 'little') + 7) // 8 * 8
    return p if 4 + p + 100 == len(first) else None


def _column(block: Any, offset: int, dtype: str) -> Any:
    import numpy as np

    size = np.dtype(dtype).itemsize
    return np.ascontiguousarray(block[:, offset:offset + size]).view(dtype)[:, 0]


def decode_states(messages: list[bytes], check: Callable[[bytes], Any]
                  ) -> tuple[Any, dict[str, Any]] | None:
    """Decode VehicleState CDR messages at once; return (stamp [s], {field: values}).

    Messages of equal length (all of a run while ``frame_id`` stays the same) are decoded as
    one numpy block from their fixed offsets. Each group is checked against the generic
    decoder ``check`` (first and last message, every field); anything unexpected (big-endian
    data, another message version) returns None: decode message by message instead.
    """
    import math

    import numpy as np

    if not messages:
        return np.zeros(0), {f: np.zeros(0) for f in STATE_FLOAT_FIELDS}
    lengths = np.array(list(map(len, messages)), dtype=np.int64)
    n = len(messages)
    stamp = np.empty(n)
    out = {f: np.empty(n) for f in STATE_FLOAT_FIELDS}
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        p = _state_layout(messages[idx[0]])
        if p is None:
            return None
        group = messages if idx.size == n else [messages[i] for i in idx]
        block = np.frombuffer(b''.join(group), dtype=np.uint8).reshape(idx.size, length)[:, 4:]
        sec = _column(block, 0, '<i4').astype(float)
        nsec = _column(block, 4, '<u4').astype(float)
        cols = {f: _column(block, p + 8 * k, '<f8') for k, f in enumerate(STATE_FLOAT_FIELDS)}
        for j in {0, idx.size - 1}:
            ref = check(messages[idx[j]])
            if ref.header.stamp.sec != sec[j] or ref.header.stamp.nanosec != nsec[j]:
                return None
            for f in STATE_FLOAT_FIELDS:
                a, b = float(getattr(ref, f)), float(cols[f][j])
                if not (a == b or (math.isnan(a) and math.isnan(b))):
                    return None
        stamp[idx] = sec + nsec * 1e-9
        for f in STATE_FLOAT_FIELDS:
            out[f][idx] = cols[f]
    return stamp, out


def _gather(buf: Any, offsets: Any, size: int, dtype: str) -> Any:
    import numpy as np

    return np.ascontiguousarray(buf[offsets[:, None] + np.arange(size)]).view(dtype)[:, 0]


def _indexed_payloads(f: Any, summary: Any, channel_ids: Iterable[int]
                      ) -> dict[int, tuple[Any, list[bytes]]] | None:
    """``{channel id: (log times [ns], CDR bytes)}`` of some channels, through the index.

    No per-record parsing: each chunk is decompressed once, its message index gives the
    offsets of the channels' messages, and their headers are read as numpy columns. None if
    anything is unexpected (the caller reads record by record instead).
    """
    import numpy as np

    ids = set(channel_ids)
    logs: dict[int, list[Any]] = {c: [] for c in ids}
    datas: dict[int, list[bytes]] = {c: [] for c in ids}
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        wanted = [(c, where) for c, where in ci.message_index_offsets.items() if c in ids]
        if not wanted:
            continue
        buf = _chunk_data(f, ci)
        if buf is None:
            return None
        arr = np.frombuffer(buf, dtype=np.uint8)
        for channel_id, where in wanted:
            got = _chunk_channel_messages(f, buf, arr, channel_id, where)
            if got is None:
                return None
            if got[1]:
                logs[channel_id].append(got[0])
                datas[channel_id] += got[1]
    return {c: (np.concatenate(logs[c]) if logs[c] else np.zeros(0, dtype=np.int64),
                datas[c]) for c in ids}


def _chunk_data(f: Any, ci: Any) -> bytes | None:
    """The decompressed records of the chunk that ``ci`` (a ChunkIndex) points to, or None."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    from mcap.stream_reader import get_chunk_data_stream

    f.seek(ci.chunk_start_offset)
    raw = f.read(ci.chunk_length)
    if raw[:1] != b'\x06':
        return None
    stream, size = get_chunk_data_stream(Chunk.read(ReadDataStream(io.BytesIO(raw[9:]))))
    return stream.read(size)


def _chunk_channel_messages(f: Any, buf: bytes, arr: Any, channel_id: int,
                            where: int) -> tuple[Any, list[bytes]] | None:
    """(log times [ns], CDR bytes) of one channel's messages in a decompressed chunk.

    ``where`` is the file offset of the chunk's message index of the channel; ``arr`` is
    ``buf`` as uint8. None if the index or a message record is not what it should be.
    """
    import numpy as np

    f.seek(where)
    head = f.read(15)
    n_bytes = int.from_bytes(head[11:15], 'little')
    if (len(head) < 15 or head[0] != 0x07 or n_bytes % 16
            or int.from_bytes(head[9:11], 'little') != channel_id):
        return None
    pairs = np.frombuffer(f.read(n_bytes), dtype='<u8').reshape(-1, 2)
    if not pairs.size:
        return np.zeros(0, dtype=np.int64), []
    off = pairs[:, 1].astype(np.int64)
    if off.min() < 0 or off.max() + 31 > arr.size or np.any(arr[off] != 0x05):
        return None
    if np.any(_gather(arr, off + 9, 2, '<u2') != channel_id):
        return None
    data_len = _gather(arr, off + 1, 8, '<u8').astype(np.int64) - 22
    starts = off + 31
    if np.any(data_len < 0) or np.any(starts + data_len > arr.size):
        return None
    logs = _gather(arr, off + 15, 8, '<u8').astype(np.int64)
    return logs, [buf[a:a + n] for a, n in zip(starts.tolist(), data_len.tolist(), strict=True)]


@dataclass(frozen=True)
class _Payload:
    """The part of a message record :func:`decode_one` needs."""

    data: bytes
    log_time: int


@dataclass
class StateColumns:
    """The VehicleState messages of one topic as columns, in log-time order.

    :param stamp_s: ``header.stamp`` [s] (0 where the publisher left it unset).
    :param log_time_ns: when the recorder received each message [ns].
    :param fields: ``{field: values}`` for :data:`STATE_FLOAT_FIELDS`.
    """

    topic: str
    stamp_s: Any
    log_time_ns: Any
    fields: dict[str, Any]


@dataclass
class Contents:
    """What :func:`read_file` read of one recording.

    :param messages: ``{key: [(message, log_time_ns), ...]}`` decoded, in log-time order.
    :param states: ``{key: StateColumns}`` for the keys read as VehicleState columns.
    :param damage: '' if the file was read whole, else a one-line description of the damage
        (what came before it is here).
    :param topics: ``{topic: type}`` of every topic seen.
    """

    path: Path
    metadata: dict[str, dict[str, str]]
    messages: dict[str, list[tuple[Any, int]]]
    states: dict[str, StateColumns]
    damage: str
    topics: dict[str, str]


def _state_columns(path: Path, topic: str, datas: list[bytes], logs: Any,
                   decoder: Callable[[bytes], Any], vectorised: bool) -> StateColumns:
    import numpy as np

    logs = np.asarray(logs, dtype=np.int64)
    order = np.argsort(logs, kind='stable')
    if np.any(order != np.arange(order.size)):
        logs = logs[order]
        datas = [datas[i] for i in order]
    fast = decode_states(datas, decoder) if vectorised else None
    if fast is None:
        stamp = np.empty(len(datas))
        cols = {f: np.empty(len(datas)) for f in STATE_FLOAT_FIELDS}
        for i, d in enumerate(datas):
            try:
                m = decoder(d)
                stamp[i] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                for f in STATE_FLOAT_FIELDS:
                    cols[f][i] = float(getattr(m, f))
            except Exception as e:  # noqa: BLE001 - bad bytes, or not a VehicleState
                raise McapReadError(f'{path}: topic {topic}: a message at log time '
                                    f'{logs[i] * 1e-9:.3f} s is not a VehicleState '
                                    f'({_what(e)})') from e
        fast = stamp, cols
    return StateColumns(topic, fast[0], logs, fast[1])


def read_file(path: str | os.PathLike, select: Callable[[str], str | None] | None = None,
              states: Iterable[str] = (), on_damage: Callable[[str], None] | None = None,
              vectorised: bool = True) -> Contents:
    """Read a suite recording at once: metadata, chosen topics decoded, VehicleState columns.

    The one reader behind ``report`` and ``msdv``. Fast: a file closed cleanly is read
    through its index, the VehicleState topics without decoding or even parsing each
    message (:func:`decode_states` on the bytes the message index points to). Tolerant: a
    file cut short is read record by record up to the damage.

    :param select: maps a recorded topic to a key (e.g. ``'/car/vehicle/state'`` ->
        ``'vehicle/state'``) or None to skip it; None: every topic under its own name.
    :param states: the keys read as :class:`StateColumns` (VehicleState messages).
    :param on_damage: called with a one-line description if the file is damaged (what came
        before is returned); without it damage raises :class:`McapReadError`.
    :param vectorised: False decodes every message one by one (the plain path, for tests).
    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP; damaged (without ``on_damage``); a message or embedded
        definition that does not decode. Every message names the file.
    """
    path = check_mcap(path)
    select = select or (lambda topic: topic)
    topics = topic_types(path)
    keys = {t: select(t) for t in topics}
    out = _Read(path, {t: k for t, k in keys.items() if k is not None}, set(states))
    damage: list[str] = []

    def damaged(text: str) -> None:
        damage.append(text)
        if on_damage is not None:
            on_damage(text)

    summary = read_summary(path) if vectorised else None
    rest = set(out.keys)
    if summary is not None:
        rest -= _read_indexed(out, summary)
    if rest:
        _read_records(out, sorted(rest), damaged if on_damage is not None else None,
                      vectorised)
    for items in out.messages.values():
        items.sort(key=lambda item: item[1])
    return Contents(path, read_metadata(path), out.messages, out.cols,
                    damage[0] if damage else '', topics)


@dataclass
class _Read:
    """What :func:`read_file` gathers: the topics' keys, and the messages and columns read."""

    path: Path
    keys: dict[str, str]  # topic -> key
    state_keys: set[str]
    messages: dict[str, list[tuple[Any, int]]] = field(default_factory=dict)
    cols: dict[str, StateColumns] = field(default_factory=dict)


def _read_indexed(out: _Read, summary: Any) -> set[str]:
    """Read the chosen topics of a file closed cleanly through its index (no record parsing).

    :returns: the topics read (none when the index is not as expected: those topics are then
        read record by record).
    """
    path, keys = out.path, out.keys
    chosen = {c.id: c for c in summary.channels.values() if c.topic in keys}
    with open(path, 'rb') as f:
        try:
            got = _indexed_payloads(f, summary, chosen)
        except Exception:  # noqa: BLE001 - read record by record instead
            got = None
    done = set()
    for cid, (logs, datas) in (got or {}).items():
        channel = chosen[cid]
        key = keys[channel.topic]
        schema = summary.schemas.get(channel.schema_id)
        decoder = channel_decoder(path, schema, channel)
        if key in out.state_keys:
            out.cols[key] = _state_columns(path, channel.topic, datas, logs, decoder, True)
        else:
            items = out.messages.setdefault(key, [])
            for data, log in zip(datas, logs.tolist(), strict=True):
                items.append((decode_one(path, channel, _Payload(data, log), decoder,
                                         schema), log))
        done.add(channel.topic)
    return done


def _read_records(out: _Read, topics: list[str], on_damage: Callable[[str], None] | None,
                  vectorised: bool) -> None:
    """Read ``topics`` record by record (a file cut short, or no usable index)."""
    path = out.path
    raw: dict[str, tuple[str, list[bytes], list[int], Callable[[bytes], Any]]] = {}
    decoders: dict[int, Any] = {}
    for schema, channel, message in iter_records(path, topics, on_damage=on_damage,
                                                 log_time_order=False):
        decoder = decoders.get(channel.id)
        if decoder is None:
            decoder = decoders[channel.id] = channel_decoder(path, schema, channel)
        key = out.keys[channel.topic]
        if key in out.state_keys:
            entry = raw.setdefault(key, (channel.topic, [], [], decoder))
            entry[1].append(message.data)
            entry[2].append(message.log_time)
        else:
            out.messages.setdefault(key, []).append(
                (decode_one(path, channel, message, decoder, schema), message.log_time))
    for key, (topic, datas, logs, decoder) in raw.items():
        out.cols[key] = _state_columns(path, topic, datas, logs, decoder, vectorised)
