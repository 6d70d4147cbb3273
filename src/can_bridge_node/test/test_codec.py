"""CRC, codec and DBC checks of the suite's protocol."""

import random

import cantools
import crccheck.crc
import pytest

from road2track_core.can.codec import Codec, Protection, load_database, resolve_dbc, suite_codec
from road2track_core.can.crc import crc8, frame_crc
from road2track_core.can.errors import CanConfigError, FrameError, UnknownFrameError


def test_crc8_matches_the_standard_check_values_and_crccheck():
    assert crc8(b'123456789', 'crc8_h2f') == 0xDF            # AUTOSAR CRC8H2F check value
    assert crc8(b'123456789', 'crc8_j1850') == 0x4B          # SAE J1850 check value
    rng = random.Random(4)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
        assert crc8(data, 'crc8_h2f') == crccheck.crc.Crc8Autosar.calc(data)
        assert crc8(data, 'crc8_j1850') == crccheck.crc.Crc8SaeJ1850.calc(data)


def test_frame_crc_is_vw_mqb_e2e_checksum_from_opendbc():
    from opendbc.car.volkswagen.mqbcan import VOLKSWAGEN_MQB_MEB_CONSTANTS as K
    from opendbc.car.volkswagen.mqbcan import volkswagen_mqb_meb_checksum

    rng = random.Random(7)
    for address in (0x101, 0xFD, 0x86):
        for _ in range(50):
            d = bytearray(rng.randrange(256) for _ in range(8))
            counter = d[1] & 0x0F
            want = volkswagen_mqb_meb_checksum(address, None, d)
            assert frame_crc(d, 0, counter, K[address], 'crc8_h2f') == want


def test_encode_decode_roundtrip_with_counter_and_crc():
    c = suite_codec()
    data = c.encode('VEH_Accel', {'AccelX': 1.234, 'AccelY': -0.5, 'AccelZ': 0.25}, counter=13)
    name, v, counter = c.decode(0x300, data)
    assert name == 'VEH_Accel' and counter == 13
    assert v['AccelX'] == pytest.approx(1.234) and v['AccelY'] == pytest.approx(-0.5)
    # the CRC covers bytes 1..7 and the data id (low byte of the id): 0x300 -> 0x00
    assert data[0] == frame_crc(data, 0, 13, [0x00])
    # cantools agrees on the signal layout
    db = cantools.database.load_file(str(resolve_dbc('road2track.dbc')))
    assert db.decode_message(0x300, data)['AccelZ'] == pytest.approx(0.25)


@pytest.mark.parametrize('corrupt, kind', [
    (lambda d: bytes([d[0] ^ 0x01]) + d[1:], 'crc'),
    (lambda d: d[:6] + bytes([d[6] ^ 0x10]) + d[7:], 'crc'),
    (lambda d: d[:7], 'dlc'),
    (lambda d: d + b'\x00', 'dlc'),
])
def test_corrupted_frames_raise_frame_error_with_kind(corrupt, kind):
    c = suite_codec()
    data = c.encode('VEH_Speed', {'Speed': 3.0}, counter=1)
    with pytest.raises(FrameError) as e:
        c.decode(0x302, corrupt(data))
    assert e.value.kind == kind


def test_out_of_range_signal_is_rejected():
    c = suite_codec()
    data = bytearray(c.encode('R2T_Keypad', {'MiscValue': 10}, counter=2))
    data[2] = 12                                   # MISC 12 does not exist
    from road2track_core.can.crc import frame_crc as fc
    data[0] = fc(data, 0, 2, [0x20])               # with a valid CRC
    with pytest.raises(FrameError) as e:
        c.decode(0x320, bytes(data))
    assert e.value.kind == 'range' and 'MiscValue' in str(e.value)


def test_unknown_id_and_unknown_signal_are_errors():
    c = suite_codec()
    with pytest.raises(UnknownFrameError, match='0x7FF'):
        c.decode(0x7FF, bytes(8))
    with pytest.raises(UnknownFrameError, match='NoSuch'):
        c.message('NoSuch')
    with pytest.raises(CanConfigError, match="no signal 'Speeed'"):
        c.encode('VEH_Speed', {'Speeed': 1.0})
    with pytest.raises(CanConfigError, match='cannot encode'):
        c.encode('VEH_Speed', {'Speed': 99.0})      # beyond the DBC range


def test_duplicate_can_id_in_dbc_is_an_error(tmp_path):
    text = resolve_dbc('road2track.dbc').read_text().replace('BO_ 769 VEH_Rates',
                                                             'BO_ 768 VEH_Rates')
    p = tmp_path / 'dup.dbc'
    p.write_text(text)
    with pytest.raises(CanConfigError, match='0x300 is defined twice'):
        load_database(p)


def test_protection_validation_names_the_problem():
    db = load_database(resolve_dbc('road2track.dbc'))
    with pytest.raises(CanConfigError, match='no CRC signal'):
        Codec(db, {'VEH_Accel': Protection(crc_signal='Checksum')})
    with pytest.raises(CanConfigError, match='expected 1 or 16 data ids'):
        Codec(db, {'VEH_Accel': Protection(data_ids=(1, 2, 3))})
    with pytest.raises(CanConfigError, match='a CRC must be one whole byte'):
        Codec(db, {'VEH_Accel': Protection(crc_signal='AccelX')})
    with pytest.raises(CanConfigError, match='algorithm'):
        Protection(algorithm='crc32')
    with pytest.raises(CanConfigError, match='does not define'):
        Codec(db, {'ESP_02': Protection()})


def test_resolve_dbc_errors():
    with pytest.raises(CanConfigError, match='not found'):
        resolve_dbc('no_such.dbc')
    with pytest.raises(CanConfigError, match='no nope.dbc'):
        resolve_dbc('opendbc:nope.dbc')
    assert resolve_dbc('opendbc:vw_mqb.dbc').name == 'vw_mqb.dbc'
