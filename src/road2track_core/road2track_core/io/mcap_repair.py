"""Check and repair MCAP files: is it MCAP, was it closed cleanly, rebuild one cut short.

:func:`stream_reader` is the tolerant record reader every reader here uses on a file cut short;
:func:`recover` rewrites such a file (crash, power loss, full disk) as a complete, indexed one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from road2track_core.errors import ConfigError

MAGIC = b'\x89MCAP0\r\n'
#: Largest record the readers accept [bytes]; a damaged length field cannot allocate more.
RECORD_SIZE_LIMIT = 1 << 28


class McapReadError(ConfigError):
    """A file is not MCAP, or is damaged where reading cannot go on (the message names it)."""


def error_text(e: BaseException) -> str:
    """Return ``e`` as one short line for a message: its type and (up to 160 characters) text."""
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


def is_complete(path: str | os.PathLike) -> bool:
    """Return True if ``path`` ends with an MCAP footer and magic (closed cleanly)."""
    path = Path(path)
    with open(path, 'rb') as f:
        if path.stat().st_size < 8 + 9 + 20 + 8:
            return False
        f.seek(-(9 + 20 + 8), os.SEEK_END)
        tail = f.read()
    return tail[:1] == b'\x02' and tail[-8:] == b'\x89MCAP0\r\n'


def stream_reader(f: Any, validate_crcs: bool = False) -> Any:
    """Return an ``mcap`` StreamReader over ``f`` that stops at zeroed or absurd records.

    A file whose end was never written (a crash on a file system that pre-allocates, a sparse
    file) holds zero bytes, which the plain reader skips as 9-byte unknown records one by one:
    minutes per 100 MB. Opcode 0 is not an MCAP record, so this reader raises at the first one;
    a record longer than :data:`RECORD_SIZE_LIMIT` raises too (no allocation).
    """
    return _ZeroStopReader(f, validate_crcs=validate_crcs, record_size_limit=RECORD_SIZE_LIMIT)


class _ZeroStopReader(StreamReader):
    """A StreamReader that raises at a record of opcode 0 (see :func:`stream_reader`)."""

    def _read_record(self, opcode: int, length: int) -> Any:
        if opcode == 0:
            raise McapError('a record with opcode 0x00 (zero bytes where records should be: '
                            'the file was not fully written)')
        return super()._read_record(opcode, length)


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
