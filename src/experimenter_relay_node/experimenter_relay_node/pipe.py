"""The pipe between the relay's two processes (plain Python, no rclpy).

The relay runs its vehicle side and its experimenter side in two processes, because Fast DDS
loads one default participant profile per process and the vehicle side must use the vehicle
graph's loopback-only profile (:mod:`road2track_ros.domains`) while the experimenter side is on
the network. The vehicle side writes frames ``(row index, serialized message)`` to the child's
stdin; the only frame the child ever writes back (stdout) is :data:`MISC_INPUT`, one byte holding
a MISC level, which the vehicle side checks again before it hands it to ``misc/submit``.

A frame is a 5-byte header (kind: unsigned byte, payload length: unsigned 32-bit big-endian)
followed by the payload.
"""

from __future__ import annotations

import struct
from typing import BinaryIO

from experimenter_relay_node.errors import PipeError

HEADER = struct.Struct('>BI')
#: Kind of the one frame the experimenter side sends to the vehicle side.
MISC_INPUT = 255
#: Largest payload accepted (a relayed status message is a few kB at most).
MAX_PAYLOAD = 4 << 20


def encode(kind: int, payload: bytes) -> bytes:
    """Return the frame carrying ``payload``.

    :raises PipeError: ``kind`` outside 0..255 or ``payload`` larger than :data:`MAX_PAYLOAD`.
    """
    if not 0 <= kind <= 255:
        raise PipeError(f'frame kind: expected 0..255, got {kind}')
    if len(payload) > MAX_PAYLOAD:
        raise PipeError(f'frame payload: at most {MAX_PAYLOAD} bytes, got {len(payload)}')
    return HEADER.pack(kind, len(payload)) + bytes(payload)


def _read_exact(stream: BinaryIO, n: int) -> bytes:
    out = b''
    while len(out) < n:
        chunk = stream.read(n - len(out))
        if not chunk:
            break
        out += chunk
    return out


def read_frame(stream: BinaryIO) -> tuple[int, bytes] | None:
    """Read one frame from ``stream``; None at a clean end of the stream.

    :raises PipeError: a truncated frame or a payload larger than :data:`MAX_PAYLOAD`.
    """
    head = _read_exact(stream, HEADER.size)
    if not head:
        return None
    if len(head) < HEADER.size:
        raise PipeError(f'truncated frame header ({len(head)} of {HEADER.size} bytes)')
    kind, size = HEADER.unpack(head)
    if size > MAX_PAYLOAD:
        raise PipeError(f'frame payload: at most {MAX_PAYLOAD} bytes, got a header for {size}')
    payload = _read_exact(stream, size)
    if len(payload) < size:
        raise PipeError(f'truncated frame payload ({len(payload)} of {size} bytes)')
    return kind, payload


def encode_misc(value: int) -> bytes:
    """Return the :data:`MISC_INPUT` frame for a MISC level 0..10."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 10:
        raise PipeError(f'MISC input: expected an integer 0..10, got {value!r}')
    return encode(MISC_INPUT, bytes([value]))


def decode_misc(kind: int, payload: bytes) -> int:
    """Return the MISC level of a frame from the experimenter side.

    :raises PipeError: any frame other than a one-byte :data:`MISC_INPUT` with a value 0..10.
    """
    if kind != MISC_INPUT or len(payload) != 1:
        raise PipeError(f'from the experimenter side only a 1-byte MISC input frame is '
                        f'accepted, got kind {kind} with {len(payload)} bytes')
    if payload[0] > 10:
        raise PipeError(f'MISC input: expected an integer 0..10, got {payload[0]}')
    return payload[0]
