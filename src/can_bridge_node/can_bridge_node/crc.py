"""CRC-8 checksums for the alive-counter + CRC protection of CAN frames.

Two standard CRC-8 polynomials, each with init 0xFF and final XOR 0xFF:

* ``crc8_h2f`` — AUTOSAR CRC8H2F, polynomial 0x2F (check value of ``b"123456789"``: 0xDF).
* ``crc8_j1850`` — SAE J1850, polynomial 0x1D (check value 0x4B).

A frame's CRC is computed over every payload byte except the CRC byte itself, in order, followed
by one *data id* byte (AUTOSAR E2E profile 2): the data id is taken from a list of 16 indexed by
the frame's alive counter (a list of one means a constant).  This is exactly the VW MQB/MEB
scheme (CRC8H2F with a per-message, per-counter "magic" byte) and is the scheme of the suite's
own DBC (``data_id`` = low byte of the CAN id).  ``algorithm: none`` disables the CRC check.
"""

from __future__ import annotations

from collections.abc import Sequence


def _table(poly: int) -> tuple[int, ...]:
    out = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = ((c << 1) ^ poly) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        out.append(c)
    return tuple(out)


#: algorithm name -> (table, init, xor_out)
ALGORITHMS: dict[str, tuple[tuple[int, ...], int, int]] = {
    'crc8_h2f': (_table(0x2F), 0xFF, 0xFF),
    'crc8_j1850': (_table(0x1D), 0xFF, 0xFF),
}


def crc8(data: bytes | bytearray | Sequence[int], algorithm: str = 'crc8_h2f') -> int:
    """Return the CRC-8 of ``data`` with ``algorithm`` (see :data:`ALGORITHMS`).

    :raises KeyError: unknown algorithm.
    """
    table, crc, xor_out = ALGORITHMS[algorithm]
    for b in data:
        crc = table[crc ^ b]
    return crc ^ xor_out


def frame_crc(payload: bytes | bytearray, crc_byte: int, counter: int,
              data_ids: Sequence[int], algorithm: str = 'crc8_h2f') -> int:
    """Return the E2E-P02-style CRC of a frame.

    :param payload: the frame's data bytes (the CRC byte's current content is ignored).
    :param crc_byte: index of the CRC byte in ``payload``.
    :param counter: the frame's alive counter (selects the data id).
    :param data_ids: 1 constant or 16 per-counter data id bytes; empty for none.
    :param algorithm: ``crc8_h2f`` or ``crc8_j1850``.
    """
    table, crc, xor_out = ALGORITHMS[algorithm]
    for i, b in enumerate(payload):
        if i != crc_byte:
            crc = table[crc ^ b]
    if data_ids:
        crc = table[crc ^ data_ids[counter % len(data_ids)]]
    return crc ^ xor_out
