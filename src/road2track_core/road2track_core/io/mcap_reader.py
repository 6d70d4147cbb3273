"""The suite's tolerant MCAP readers: messages, topics, metadata and summary of one file.

Messages are decoded with the definitions embedded in the file (no rclpy). A file cut short is
read record by record up to the damage; what happens then is the caller's ``on_damage``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
import hashlib
import os
from pathlib import Path
import sys
from typing import Any

from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory

from road2track_core.io._ros2_dynamic import cdr_decoder
from road2track_core.io.mcap_repair import (
    McapReadError,
    check_mcap,
    error_text,
    is_complete,
    stream_reader,
)
from road2track_core.io.mcap_schema import message_definition


def _damage_text(path: Path, e: BaseException, read_on: bool = True) -> str:
    if read_on:
        return (f'{path} ends early or is damaged ({error_text(e)}); read up to there; '
                f'road2track record --recover {path} writes a complete copy')
    return (f'{path}: ends early or is damaged ({error_text(e)}); road2track record --recover '
            f'{path} writes a complete copy of what is readable')


def warn_damage(text: str) -> None:
    """The readers' default ``on_damage``: one ``warning:`` line on stderr, and read on.

    A recording whose recorder was killed (its last split has no end) is read up to where it
    ends, as a crash leaves it; the line names the file and ``record --recover``.
    """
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
    try:
        decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
    except Exception as e:  # noqa: BLE001 - a broken embedded definition
        raise McapReadError(f'{path}: topic {channel.topic}: the embedded message '
                            f'definition does not parse ({error_text(e)})') from e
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
    key = (type_name, definition)
    if key not in _TYPE_DECODERS:
        _TYPE_DECODERS[key] = cdr_decoder(
            type_name, definition or message_definition(type_name))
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
                            f'({error_text(e)})') from e


def read_metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """Return every metadata record of an MCAP file as ``{name: {key: value}}``.

    A file cut short gives the records before the damage.

    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP.
    """
    out: dict[str, dict[str, str]] = {}

    def on_record(record: Any) -> None:
        if isinstance(record, Metadata):
            out[record.name] = dict(record.metadata)

    got = _summary_or_records(
        path, lambda reader: {m.name: dict(m.metadata) for m in reader.iter_metadata()},
        on_record)
    return got if got is not None else out


def read_summary(path: str | os.PathLike) -> Any | None:
    """Return the ``mcap`` summary of a file closed cleanly; None if cut short or damaged.

    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP.
    """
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
