"""Vectorised decoding of ``road2track_interfaces/msg/VehicleState`` CDR messages.

The report reads every run's 50 Hz vehicle state: 75,000 messages for a 25-minute run, 7 million
for the paper's 47 participants.  Decoding them one by one through the generic ROS 2 decoder
costs tens of microseconds each; here messages of equal length (all of a run, as long as the
``frame_id`` does not change) are decoded at once with numpy from their fixed offsets.

Layout (XCDR1, little-endian, the encoding every ROS 2 middleware and mcap-ros2 writes; offsets
after the 4-byte encapsulation header, aligned to the field's size)::

    0   int32   header.stamp.sec
    4   uint32  header.stamp.nanosec
    8   uint32  length of header.frame_id including its NUL, then the characters
    p   float64 x 8: ax, ay, az, roll_rate, pitch_rate, yaw_rate, speed, steering_angle
        (p = 12 + length rounded up to 8)
    p+64 bool   has_pose
    p+72 float64 x 3: x, y, heading
    p+96 uint32 sequence

Every group is checked against the generic decoder (first and last message, every field);
anything unexpected (big-endian data, another message version) makes :func:`decode` return
None, and the caller decodes message by message instead.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
import math
from typing import Any

import numpy as np

FLOAT_FIELDS = ('ax_mps2', 'ay_mps2', 'az_mps2', 'roll_rate_radps', 'pitch_rate_radps',
                'yaw_rate_radps', 'speed_mps', 'steering_angle_rad')
CDR_LE = b'\x00\x01\x00\x00'


def _layout(first: bytes) -> int | None:
    """Offset ``p`` of the first float64 (after the encapsulation header), or None."""
    if len(first) < 16 or first[:4] != CDR_LE:
        return None
    n = int.from_bytes(first[12:16], 'little')
    p = 12 + n
    p = (p + 7) // 8 * 8
    if 4 + p + 100 != len(first):
        return None
    return p


def _column(block: np.ndarray, offset: int, dtype: str) -> np.ndarray:
    size = np.dtype(dtype).itemsize
    return np.ascontiguousarray(block[:, offset:offset + size]).view(dtype)[:, 0]


def decode(messages: Sequence[bytes], check: Callable[[bytes], Any]
           ) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """Decode VehicleState CDR messages; return (stamp [s], {field: values}) in input order.

    :param messages: the serialized messages.
    :param check: the generic decoder (bytes -> message object), used to verify each group.
    :returns: None if any group does not have the expected layout.
    """
    if not messages:
        return np.zeros(0), {f: np.zeros(0) for f in FLOAT_FIELDS}
    groups: dict[int, list[int]] = defaultdict(list)
    for i, m in enumerate(messages):
        groups[len(m)].append(i)
    n = len(messages)
    stamp = np.empty(n)
    out = {f: np.empty(n) for f in FLOAT_FIELDS}
    for length, idx in groups.items():
        p = _layout(messages[idx[0]])
        if p is None:
            return None
        block = np.frombuffer(b''.join(messages[i] for i in idx), dtype=np.uint8)
        block = block.reshape(len(idx), length)[:, 4:]
        sec = _column(block, 0, '<i4').astype(float)
        nsec = _column(block, 4, '<u4').astype(float)
        cols = {f: _column(block, p + 8 * k, '<f8') for k, f in enumerate(FLOAT_FIELDS)}
        for j in {0, len(idx) - 1}:
            ref = check(messages[idx[j]])
            st = ref.header.stamp
            if st.sec != sec[j] or st.nanosec != nsec[j]:
                return None
            for f in FLOAT_FIELDS:
                a, b = float(getattr(ref, f)), float(cols[f][j])
                if not (a == b or (math.isnan(a) and math.isnan(b))):
                    return None
        ii = np.asarray(idx)
        stamp[ii] = sec + nsec * 1e-9
        for f in FLOAT_FIELDS:
            out[f][ii] = cols[f]
    return stamp, out
