"""CRC-8 checksums for the alive-counter + CRC protection of CAN frames.

Two standard CRC-8 polynomials, each with init 0xFF and final XOR 0xFF:

* ``crc8_h2f`` — AUTOSAR CRC8H2F, polynomial 0x2F (check value of ``b"123456789"``: 0xDF).
* ``crc8_j1850`` — SAE J1850, polynomial 0x1D (check value 0x4B).

A frame's CRC is computed over every payload byte except the CRC byte itself, in order, followed
by one *data id* byte (AUTOSAR E2E profile 2): the data id is taken from a list of 16 indexed by
the frame's alive counter (a list of one means a constant).  This is exactly the VW MQB/MEB
scheme (CRC8H2F with a per-message, per-counter "magic" byte) and is the scheme of the suite's
own DBC (``data_id`` = low byte of the CAN id).  ``algorithm: none`` disables the CRC check.

Beside them, the checksums of production cars exactly as opendbc defines them
(``opendbc/car/<make>/*can.py`` and ``opendbc/safety/modes/hyundai.h``), see :data:`CHECKSUMS`:

* ``toyota`` — the frame length plus every byte of the CAN id plus every data byte but the last,
  mod 256; in the last byte.
* ``honda`` — a 4-bit nibble sum over the id and the data (the checksum nibble, the low nibble
  of the last byte, left out): ``(8 - sum) & 0xF``, plus 3 for extended ids.
* ``vw_mqb`` — CRC8H2F over bytes 1..n-1 and the per-id, per-counter data id of opendbc's
  ``VOLKSWAGEN_MQB_MEB_CONSTANTS`` (:data:`VW_MQB_DATA_IDS`), in byte 0.
* ``hkg_nibble`` — Hyundai/Kia/Genesis classic CAN: ``(16 - sum of all data nibbles) % 16`` with
  the checksum field zeroed (TCS13, 0x394, leaves out byte 7, as in opendbc).
* ``hkg_can_fd`` — Hyundai/Kia/Genesis CAN FD: CRC-16/XMODEM over bytes 2..n-1 and the two
  low bytes of the id, XORed with a length constant; in bytes 0..1.
* ``ford`` — Ford: ``0xFF - (sum of the protected signals' raw bytes) mod 256`` in a whole
  byte, for the three messages opendbc defines it for (``opendbc/safety/modes/ford.h``
  ``ford_compute_checksum`` and ``opendbc/safety/tests/test_ford.py``): BrakeSysFeatures
  (0x415: speed, quality flag, counter; in byte 3), Yaw_Data_FD1 (0x91: roll and yaw rate,
  counter, quality flags; byte 4) and EngVehicleSpThrottle2 (0x202: counter, quality flag,
  speed; byte 1), see :data:`FORD_CHECKSUMS`.  Another id is a configuration error.
"""

from __future__ import annotations

import binascii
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


# -- production checksums (opendbc) -------------------------------------------------------------

#: VW MQB/MEB data id bytes per CAN id, one per counter value (opendbc
#: ``opendbc/car/volkswagen/mqbcan.py`` VOLKSWAGEN_MQB_MEB_CONSTANTS, opendbc 0.3.1)
VW_MQB_DATA_IDS: dict[int, tuple[int, ...]] = {
    0x40: (0x40,) * 16,  # Airbag_01
    0x86: (0x86,) * 16,  # LWI_01
    0x9F: (0xF5,) * 16,  # LH_EPS_03
    0xAD: (0x3F, 0x69, 0x39, 0xDC, 0x94, 0xF9, 0x14, 0x64,
           0xD8, 0x6A, 0x34, 0xCE, 0xA2, 0x55, 0xB5, 0x2C),  # Getriebe_11
    0x0DB: (0x09, 0xFA, 0xCA, 0x8E, 0x62, 0xD5, 0xD1, 0xF0,
           0x31, 0xA0, 0xAF, 0xDA, 0x4D, 0x1A, 0x0A, 0x97),  # AWV_03
    0xFC: (0x77, 0x5C, 0xA0, 0x89, 0x4B, 0x7C, 0xBB, 0xD6,
           0x1F, 0x6C, 0x4F, 0xF6, 0x20, 0x2B, 0x43, 0xDD),  # ESC_51
    0xFD: (0xB4, 0xEF, 0xF8, 0x49, 0x1E, 0xE5, 0xC2, 0xC0,
           0x97, 0x19, 0x3C, 0xC9, 0xF1, 0x98, 0xD6, 0x61),  # ESP_21
    0x101: (0xAA,) * 16,  # ESP_02
    0x102: (0xD7, 0x12, 0x85, 0x7E, 0x0B, 0x34, 0xFA, 0x16,
           0x7A, 0x25, 0x2D, 0x8F, 0x04, 0x8E, 0x5D, 0x35),  # ESC_50
    0x106: (0x07,) * 16,  # ESP_05
    0x10B: (0x77, 0x5C, 0xA0, 0x89, 0x4B, 0x7C, 0xBB, 0xD6,
           0x1F, 0x6C, 0x4F, 0xF6, 0x20, 0x2B, 0x43, 0xDD),  # Motor_51
    0x116: (0xAC,) * 16,  # ESP_10
    0x117: (0x16,) * 16,  # ACC_10
    0x120: (0xC4, 0xE2, 0x4F, 0xE4, 0xF8, 0x2F, 0x56, 0x81,
           0x9F, 0xE5, 0x83, 0x44, 0x05, 0x3F, 0x97, 0xDF),  # TSK_06
    0x121: (0xE9, 0x65, 0xAE, 0x6B, 0x7B, 0x35, 0xE5, 0x5F,
           0x4E, 0xC7, 0x86, 0xA2, 0xBB, 0xDD, 0xEB, 0xB4),  # Motor_20
    0x122: (0x37, 0x7D, 0xF3, 0xA9, 0x18, 0x46, 0x6D, 0x4D,
           0x3D, 0x71, 0x92, 0x9C, 0xE5, 0x32, 0x10, 0xB9),  # ACC_06
    0x126: (0xDA,) * 16,  # HCA_01
    0x12B: (0x6A, 0x38, 0xB4, 0x27, 0x22, 0xEF, 0xE1, 0xBB,
           0xF8, 0x80, 0x84, 0x49, 0xC7, 0x9E, 0x1E, 0x2B),  # GRA_ACC_01
    0x12E: (0xF8, 0xE5, 0x97, 0xC9, 0xD6, 0x07, 0x47, 0x21,
           0x66, 0xDD, 0xCF, 0x6F, 0xA1, 0x94, 0x74, 0x63),  # ACC_07
    0x139: (0xED, 0x03, 0x1C, 0x13, 0xC6, 0x23, 0x78, 0x7A,
           0x8B, 0x40, 0x14, 0x51, 0xBF, 0x68, 0x32, 0xBA),  # VMM_02
    0x13D: (0x20, 0xCA, 0x68, 0xD5, 0x1B, 0x31, 0xE2, 0xDA,
           0x08, 0x0A, 0xD4, 0xDE, 0x9C, 0xE4, 0x35, 0x5B),  # QFK_01
    0x14C: (0x16, 0x35, 0x59, 0x15, 0x9A, 0x2A, 0x97, 0xB8,
           0x0E, 0x4E, 0x30, 0xCC, 0xB3, 0x07, 0x01, 0xAD),  # Motor_54
    0x14D: (0x1A, 0x65, 0x81, 0x96, 0xC0, 0xDF, 0x11, 0x92,
           0xD3, 0x61, 0xC6, 0x95, 0x8C, 0x29, 0x21, 0xB5),  # ACC_18
    0x187: (0x7F, 0xED, 0x17, 0xC2, 0x7C, 0xEB, 0x44, 0x21,
           0x01, 0xFA, 0xDB, 0x15, 0x4A, 0x6B, 0x23, 0x05),  # Motor_EV_01
    0x1A4: (0x69, 0xBB, 0x54, 0xE6, 0x4E, 0x46, 0x8D, 0x7B,
           0xEA, 0x87, 0xE9, 0xB3, 0x63, 0xCE, 0xF8, 0xBF),  # EA_01
    0x1AB: (0x13, 0x21, 0x9B, 0x6A, 0x9A, 0x62, 0xD4, 0x65,
           0x18, 0xF1, 0xAB, 0x16, 0x32, 0x89, 0xE7, 0x26),  # ESP_33
    0x1F0: (0x2F, 0x3C, 0x22, 0x60, 0x18, 0xEB, 0x63, 0x76,
           0xC5, 0x91, 0x0F, 0x27, 0x34, 0x04, 0x7F, 0x02),  # EA_02
    0x20A: (0x9D, 0xE8, 0x36, 0xA1, 0xCA, 0x3B, 0x1D, 0x33,
           0xE0, 0xD5, 0xBB, 0x5F, 0xAE, 0x3C, 0x31, 0x9F),  # EML_06
    0x26B: (0xCE, 0xCC, 0xBD, 0x69, 0xA1, 0x3C, 0x18, 0x76,
           0x0F, 0x04, 0xF2, 0x3A, 0x93, 0x24, 0x19, 0x51),  # TA_01
    0x30C: (0x0F,) * 16,  # ACC_02
    0x30F: (0x0C,) * 16,  # SWA_01
    0x324: (0x27,) * 16,  # ACC_04
    0x3BE: (0x1F, 0x28, 0xC6, 0x85, 0xE6, 0xF8, 0xB0, 0x19,
           0x5B, 0x64, 0x35, 0x21, 0xE4, 0xF7, 0x9C, 0x24),  # Motor_14
    0x3C0: (0xC3,) * 16,  # Klemmen_Status_01
    0x3D5: (0xC5, 0x39, 0xC7, 0xF9, 0x92, 0xD8, 0x24, 0xCE,
           0xF1, 0xB5, 0x7A, 0xC4, 0xBC, 0x60, 0xE3, 0xD1),  # Licht_Anf_01
    0x65D: (0xAC, 0xB3, 0xAB, 0xEB, 0x7A, 0xE1, 0x3B, 0xF7,
           0x73, 0xBA, 0x7C, 0x9E, 0x06, 0x5F, 0x02, 0xD9),  # ESP_20
}


_H2F = ALGORITHMS['crc8_h2f'][0]
_NIBBLES = tuple((b & 0xF) + (b >> 4) for b in range(256))


def toyota_checksum(address: int, data: bytes | bytearray, is_extended: bool = False) -> int:
    """Return Toyota's checksum byte (opendbc ``toyota_checksum``; it is the last data byte)."""
    s = len(data)
    addr = address
    while addr:
        s += addr & 0xFF
        addr >>= 8
    return (s + sum(data[:-1])) & 0xFF


def honda_checksum(address: int, data: bytes | bytearray, is_extended: bool = False) -> int:
    """Return Honda's 4-bit checksum (opendbc ``honda_checksum``; low nibble of the last byte).

    opendbc takes an id above 0x7FF for an extended one; an extended id at or below 0x7FF is
    not distinguishable there and is treated as extended here (``is_extended``).
    """
    s = 0
    addr = address
    while addr:
        s += addr & 0xF
        addr >>= 4
    if data:
        # every nibble but the last byte's low one (the checksum itself)
        s += sum(map(_NIBBLES.__getitem__, data[:-1])) + (data[-1] >> 4)
    s = 8 - s
    if is_extended or address > 0x7FF:
        s += 3
    return s & 0xF


def vw_mqb_checksum(address: int, data: bytes | bytearray, counter: int,
                    data_ids: Sequence[int] = ()) -> int:
    """Return the VW MQB/MEB CRC (opendbc ``volkswagen_mqb_meb_checksum``; byte 0).

    :param data_ids: 16 per-counter (or 1 constant) data ids; default: opendbc's table for
        ``address`` (no data id byte for an id not in it, as opendbc).
    """
    ids = tuple(data_ids) or VW_MQB_DATA_IDS.get(address, ())
    crc = 0xFF
    for b in data[1:]:
        crc = _H2F[crc ^ b]
    if ids:
        crc = _H2F[crc ^ ids[counter % len(ids)]]
    return crc ^ 0xFF


def hkg_nibble_checksum(address: int, zeroed: bytes | bytearray) -> int:
    """Return the Hyundai/Kia nibble-sum checksum (opendbc safety ``hyundai_compute_checksum``).

    :param zeroed: the data with the checksum field set to 0.
    """
    s = 0
    for i, b in enumerate(zeroed):
        if address == 0x394 and i == 7:
            continue
        s += (b & 0xF) + (b >> 4)
    return (16 - s % 16) % 16


def hkg_can_fd_checksum(address: int, data: bytes | bytearray) -> int:
    """Return the Hyundai/Kia CAN FD CRC-16 (opendbc ``hkg_can_fd_checksum``; bytes 0..1).

    CRC-16/XMODEM (``binascii.crc_hqx``, the same polynomial 0x1021 and table as opendbc's
    ``CRC16_XMODEM``) over bytes 2.. and the id's two low bytes, XORed with a length constant.
    """
    crc = binascii.crc_hqx(bytes(data[2:]) + bytes((address & 0xFF, (address >> 8) & 0xFF)), 0)
    return crc ^ {8: 0x5F29, 16: 0x041D, 24: 0x819D, 32: 0x9F5B}.get(len(data), 0)


#: Ford checksums as opendbc defines them: CAN id -> (checksum byte, name, the summed terms
#: ``(byte, shift, mask)``: ``(data[byte] >> shift) & mask``)
FORD_CHECKSUMS: dict[int, tuple[int, str, tuple[tuple[int, int, int], ...]]] = {
    0x415: (3, 'BrakeSysFeatures', (
        (0, 0, 0xFF), (1, 0, 0xFF),        # Veh_V_ActlBrk
        (2, 6, 0x3),                        # VehVActlBrk_D_Qf
        (2, 2, 0xF))),                      # VehVActlBrk_No_Cnt
    0x91: (4, 'Yaw_Data_FD1', (
        (0, 0, 0xFF), (1, 0, 0xFF),        # VehRol_W_Actl
        (2, 0, 0xFF), (3, 0, 0xFF),        # VehYaw_W_Actl
        (5, 0, 0xFF),                       # VehRollYaw_No_Cnt
        (6, 6, 0x3),                        # VehRolWActl_D_Qf
        (6, 4, 0x3))),                      # VehYawWActl_D_Qf
    0x202: (1, 'EngVehicleSpThrottle2', (
        (2, 3, 0xF),                        # VehVActlEng_No_Cnt
        (4, 5, 0x3),                        # VehVActlEng_D_Qf
        (6, 0, 0xFF), (7, 0, 0xFF))),      # Veh_V_ActlEng
}


def ford_checksum(address: int, data: bytes | bytearray) -> int:
    """Return Ford's checksum byte (opendbc ``ford_compute_checksum``).

    :raises KeyError: ``address`` is not one of :data:`FORD_CHECKSUMS`.
    """
    _, _, terms = FORD_CHECKSUMS[address]
    s = 0
    for byte, shift, mask in terms:
        s += (data[byte] >> shift) & mask
    return 0xFF - (s & 0xFF)


#: algorithm -> (checksum bits, where it must be, description); the CRC8 family of
#: :data:`ALGORITHMS` (any whole byte) and ``autosar_crc8`` (= ``crc8_h2f``) besides
CHECKSUMS: dict[str, tuple[int, str, str]] = {
    'toyota': (8, 'last_byte', 'Toyota sum checksum'),
    'honda': (4, 'last_low_nibble', 'Honda nibble checksum'),
    'vw_mqb': (8, 'byte0', 'VW MQB/MEB CRC8H2F with data ids'),
    'hkg_nibble': (4, 'any', 'Hyundai/Kia nibble-sum checksum'),
    'hkg_can_fd': (16, 'bytes01', 'Hyundai/Kia CAN FD CRC-16'),
    'ford': (8, 'ford_byte', 'Ford sum checksum (BrakeSysFeatures, Yaw_Data_FD1, '
                             'EngVehicleSpThrottle2)'),
}
#: other names accepted for an algorithm
ALIASES = {'autosar_crc8': 'crc8_h2f'}


def frame_checksum(algorithm: str, address: int, data: bytes | bytearray, counter: int,
                   data_ids: Sequence[int], crc_byte: int, crc_mask: int,
                   is_extended: bool = False) -> int:
    """Return the checksum a frame must carry under ``algorithm``.

    :param data: the frame's data (the checksum field's content is ignored).
    :param counter: the frame's alive counter (selects the data id).
    :param crc_byte: the checksum's byte (CRC8 family).
    :param crc_mask: the checksum's bits in ``int.from_bytes(data, 'little')``.
    :raises KeyError: unknown algorithm.
    """
    if algorithm in ALGORITHMS:
        return frame_crc(data, crc_byte, counter, data_ids, algorithm)
    if algorithm == 'toyota':
        return toyota_checksum(address, data)
    if algorithm == 'honda':
        return honda_checksum(address, data, is_extended)
    if algorithm == 'vw_mqb':
        return vw_mqb_checksum(address, data, counter, data_ids)
    if algorithm == 'hkg_nibble':
        n = len(data)
        zeroed = (int.from_bytes(data, 'little') & ~crc_mask).to_bytes(n, 'little')
        return hkg_nibble_checksum(address, zeroed)
    if algorithm == 'hkg_can_fd':
        return hkg_can_fd_checksum(address, data)
    if algorithm == 'ford':
        return ford_checksum(address, data)
    raise KeyError(algorithm)
