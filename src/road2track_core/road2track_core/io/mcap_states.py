"""The VehicleState column fast path: CDR bytes to numpy columns, through the chunk index.

:func:`decode_states` decodes many VehicleState messages at once from their fixed offsets;
:func:`indexed_payloads` gets the messages' bytes of a file closed cleanly without parsing each
record. Both check themselves and return None on anything unexpected: the caller then decodes
message by message (:func:`state_columns` does).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
import io
import math
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.records import Chunk
from mcap.stream_reader import get_chunk_data_stream
import numpy as np

from road2track_core.io.mcap_repair import McapReadError, error_text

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
    return np.ascontiguousarray(buf[offsets[:, None] + np.arange(size)]).view(dtype)[:, 0]


def indexed_payloads(f: Any, summary: Any, channel_ids: Iterable[int]
                      ) -> dict[int, tuple[Any, list[bytes]]] | None:
    """``{channel id: (log times [ns], CDR bytes)}`` of some channels, through the index.

    No per-record parsing: each chunk is decompressed once, its message index gives the
    offsets of the channels' messages, and their headers are read as numpy columns. None if
    anything is unexpected (the caller reads record by record instead).
    """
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


def state_columns(path: Path, topic: str, datas: list[bytes], logs: Any,
                   decoder: Callable[[bytes], Any], vectorised: bool) -> StateColumns:
    """Return VehicleState messages (CDR ``datas`` at log times ``logs``) as columns.

    Sorted by log time; decoded with :func:`decode_states` if ``vectorised`` and it applies,
    else message by message with ``decoder``.

    :raises McapReadError: a message is not a VehicleState (names ``path``, ``topic``, time).
    """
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
                                    f'({error_text(e)})') from e
        fast = stamp, cols
    return StateColumns(topic, fast[0], logs, fast[1])
