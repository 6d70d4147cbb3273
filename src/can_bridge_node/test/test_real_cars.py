"""Production cars' DBCs and logs (issue 15): four makes' opendbc DBCs, their checksums, logs in
every python-can format, plausibility in SI and DBC ranges only where they are real."""

import csv
import math
import random

import cantools
import pytest

from can_bridge_node.decoder import BusDecoder
from can_bridge_node.logs import CSV_COLUMNS, decode_frames
from can_bridge_node.mapping import load_mapping, mapping_from_dict
from can_bridge_node.real_cars import CARS, car_frames, write_log
from road2track.cli import main as cli
from road2track_core.can.codec import Codec, Protection, load_database, real_range, resolve_dbc
from road2track_core.can.crc import (
    frame_checksum,
    hkg_nibble_checksum,
    honda_checksum,
    toyota_checksum,
    vw_mqb_checksum,
)
from road2track_core.can.errors import FrameError

MAKES = ['toyota', 'honda', 'hyundai_canfd', 'vw_mqb']
#: the formats each make's log is written in (python-can's CSV and TRC writers have no CAN FD)
FORMATS = {'toyota': ['.log', '.asc', '.blf', '.trc', '.csv', '.log.gz', '.blf.gz'],
           'honda': ['.log', '.asc', '.blf', '.trc'],
           'hyundai_canfd': ['.log', '.asc', '.blf'],
           'vw_mqb': ['.log', '.blf', '.csv']}


def read_csv(path):
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    return rows


# -- checksums against opendbc's own functions ------------------------------------------------

def test_toyota_honda_vw_hkg_checksums_equal_opendbcs_functions():
    from opendbc.car.honda.hondacan import honda_checksum as od_honda
    from opendbc.car.hyundai.hyundaicanfd import hkg_can_fd_checksum as od_hkg
    from opendbc.car.toyota.toyotacan import toyota_checksum as od_toyota
    from opendbc.car.volkswagen.mqbcan import volkswagen_mqb_meb_checksum as od_vw

    from road2track_core.can.crc import hkg_can_fd_checksum

    rng = random.Random(15)
    for _ in range(300):
        n = rng.choice([4, 5, 6, 8])
        d = bytearray(rng.randrange(256) for _ in range(n))
        addr = rng.choice([0x24, 0xB4, 0x260, 0x1EA, 0x18DAF1, 0x1FFFFFFF, rng.randrange(0x800)])
        assert toyota_checksum(addr, d) == od_toyota(addr, None, d)
        assert honda_checksum(addr, d) == od_honda(addr, None, d)
        vw_addr = rng.choice([0x101, 0xFD, 0x86, 0x123])        # 0x123: no data id in opendbc
        assert vw_mqb_checksum(vw_addr, d, d[1] & 0x0F) == od_vw(vw_addr, None, d)
        fd = bytearray(rng.randrange(256) for _ in range(rng.choice([8, 16, 24, 32])))
        assert hkg_can_fd_checksum(addr & 0x7FF, fd) == od_hkg(addr & 0x7FF, None, fd)


def _opendbc_hkg_nibble(addr, dat):
    """opendbc/safety/tests/test_hyundai.py ``checksum`` (nibble part), verbatim logic."""
    chksum = 0
    for i, b in enumerate(dat):
        if addr in [0x260, 0x421] and i == 7:
            b &= 0x0F if addr == 0x421 else 0xF0
        elif addr == 0x394 and i == 6:
            b &= 0xF0
        elif addr == 0x394 and i == 7:
            continue
        chksum += sum(divmod(b, 16))
    return (16 - chksum) % 16


def test_hkg_nibble_checksum_equals_opendbc_safety_on_tcs13_frames():
    db = load_database(resolve_dbc('opendbc:hyundai_kia_generic.dbc'))
    codec = Codec(db, {'TCS13': Protection(counter_signal='AliveCounterTCS',
                                           crc_signal='CheckSum_TCS3', algorithm='hkg_nibble')},
                  enforce_ranges=False)
    rng = random.Random(3)
    for k in range(100):
        data = codec.encode('TCS13', {'aBasis': rng.uniform(-8, 8), 'TQI_SCC': 50.0,
                                      'DriverBraking': k % 2}, counter=k)
        assert data[6] & 0x0F == _opendbc_hkg_nibble(0x394, data)
        name, v, counter = codec.decode(0x394, data)
        assert counter == k % 8
        bad = bytearray(data)
        bad[6] ^= 0x01
        with pytest.raises(FrameError) as e:
            codec.decode(0x394, bytes(bad))
        assert e.value.kind == 'crc'
    for addr in (0x260, 0x421):
        d = bytes(rng.randrange(256) for _ in range(8))
        zeroed = bytearray(d)
        if addr == 0x421:
            zeroed[7] &= 0x0F
        else:
            zeroed[7] &= 0xF0
        assert hkg_nibble_checksum(addr, zeroed) == _opendbc_hkg_nibble(addr, d)


@pytest.mark.parametrize('make', MAKES)
def test_codec_encode_equals_opendbcs_packer(make):
    """The bridge's encoder and opendbc's CANPacker build the same bytes (counter, checksum)."""
    from opendbc.can.packer import CANPacker

    car = CARS[make]
    mapping = load_mapping(car.mapping)
    packer = CANPacker(car.dbc.split(':', 1)[1][:-4])
    log = car_frames(make, seconds=2.0)
    db = load_database(resolve_dbc(car.dbc))
    checked = 0
    for name, (counter_sig, crc_sig, _) in car.protection.items():
        m = db.get_message_by_name(name)
        for k in range(20):
            values = {s.name: 0 for s in m.signals if s.name not in (counter_sig, crc_sig)}
            values.update(car.messages[name]({'v': 3.0 + k, 'ax': -2.5, 'ay': -3.0, 'r': -0.2,
                                              'steer': -0.05, 't': 0.0}))
            if counter_sig:
                packer.counters[m.frame_id] = k % 2 ** m.get_signal_by_name(counter_sig).length
            _, want, _ = packer.make_can_msg(name, 0, values)
            got = mapping.codec.encode(name, values, counter=k)
            assert got == bytes(want), (name, k)
            checked += 1
    assert checked >= 20 and log.trigger_frames == 100


# -- decode of every make in several log formats -------------------------------------------

@pytest.mark.parametrize('make', MAKES)
def test_can_decode_yields_one_state_per_trigger_frame_in_every_format(make, tmp_path, capsys):
    car = CARS[make]
    log = car_frames(make, seconds=12.0)
    mapping = load_mapping(car.mapping)
    counted = mapping.codec.protection(car.trigger).counter_signal is not None
    # the first frame of a message with a counter only synchronises it
    n_states = log.trigger_frames - (1 if counted else 0)
    assert min(e['ax_mps2'] for e in log.expected) < -5.0        # hard braking
    assert min(e['ay_mps2'] for e in log.expected) < -3.0        # right turns
    if 'yaw_rate_radps' in log.expected[0]:
        assert min(e['yaw_rate_radps'] for e in log.expected) < -0.3
    for ext in FORMATS[make]:
        path = tmp_path / f'{make}{ext}'
        write_log(log.frames, path)
        out = tmp_path / f'{make}{ext}.csv'
        rc = cli(['can', 'decode', str(path), '--mapping', car.mapping, '--csv', str(out)])
        text = capsys.readouterr().out
        assert rc == 0, text
        rows = read_csv(out)
        assert list(rows[0]) == CSV_COLUMNS
        assert len(rows) == n_states, (ext, text)
        assert 'range_errors     0' in text and 'crc_errors       0' in text
        # after the first cycle (other messages resynchronise), every value back to 1e-3
        want = log.expected[len(log.expected) - n_states:]
        for row, exp in list(zip(rows, want, strict=True))[2:]:
            for k, v in exp.items():
                assert float(row[k]) == pytest.approx(v, abs=1e-3), (ext, k)
        if make == 'honda':
            assert all(r['yaw_rate_radps'] == '' for r in rows)
            assert 'not on this bus (NaN): yaw_rate_radps' in text
        assert 'sign check' in text and 'OK' in text.split('sign check')[1] or make == 'honda'


def test_sqlite_log_is_read(tmp_path, capsys):
    """python-can's SQLite format (``.db``); its writer is kept under 500 frames (one batch)."""
    log = car_frames('toyota', seconds=2.0)
    path = tmp_path / 'drive.db'
    write_log(log.frames, path)
    assert cli(['can', 'decode', str(path), '--mapping', 'mapping_toyota.yaml']) == 0
    assert 'states   100 ' in capsys.readouterr().out


@pytest.mark.parametrize('make, message', [('toyota', 'SPEED'), ('honda', 'VEHICLE_DYNAMICS'),
                                           ('honda', 'WHEEL_SPEEDS'),
                                           ('hyundai_canfd', 'WHEEL_SPEEDS'),
                                           ('vw_mqb', 'ESP_02')])
def test_broken_checksum_frames_are_rejected_and_counted(make, message):
    car = CARS[make]
    log = car_frames(make, seconds=6.0, break_crc={message: 7})
    assert log.corrupted['crc'] > 30
    r = decode_frames(log.frames, load_mapping(car.mapping))
    c = r.decoder.counts
    assert c['crc_errors'] == log.corrupted['crc']
    assert car.mapping and car.protection[message][2] is not None
    if message == car.trigger:
        # a broken trigger frame gives no state; the counter then resynchronises (1 frame)
        assert len(r.states) < log.trigger_frames - log.corrupted['crc']


@pytest.mark.parametrize('make, message', [('honda', 'VEHICLE_DYNAMICS'),
                                           ('hyundai_canfd', 'STEERING_SENSORS'),
                                           ('vw_mqb', 'ESP_21')])
def test_repeated_counter_frames_are_rejected_and_counted(make, message):
    car = CARS[make]
    log = car_frames(make, seconds=6.0, repeat_counter={message: 9})
    r = decode_frames(log.frames, load_mapping(car.mapping))
    c = r.decoder.counts
    assert log.corrupted['counter'] > 20
    assert c['counter_errors'] == log.corrupted['counter']
    assert c['crc_errors'] == 0                  # the checksum was right for the frame


def test_two_bit_counter_never_accepts_a_step_back():
    """Honda's 2-bit counter: a step of 3 is a step back by one, not 2 lost frames."""
    car = CARS['honda']
    mapping = load_mapping(car.mapping)
    log = car_frames('honda', seconds=1.0)
    trig = [f for f in log.frames if f.arbitration_id == 0x1EA]
    dec = BusDecoder(mapping)
    out = [dec.feed(f.arbitration_id, f.data, f.timestamp, rx_time=f.timestamp,
                    is_extended=False) for f in trig[:4]]
    assert out[0] is None and out[1] is not None
    back = dec.feed(0x1EA, trig[2].data, 9.0, rx_time=9.0, is_extended=False)  # counter 2 again
    assert back is None and dec.counts['counter_errors'] == 1


# -- plausibility and DBC ranges ------------------------------------------------------------

def test_toyota_placeholder_ranges_decode_every_frame_the_issue_case(tmp_path, capsys):
    """60 s of a Toyota bus with negative yaw rates and accelerations: every frame decodes."""
    db = load_database(resolve_dbc('opendbc:toyota_nodsu_pt_generated.dbc'))
    yaw = db.get_message_by_name('KINEMATICS').get_signal_by_name('YAW_RATE')
    assert (yaw.minimum, yaw.maximum) == (0, 65535) and real_range(yaw) is None
    speed = db.get_message_by_name('SPEED').get_signal_by_name('SPEED')
    assert real_range(speed) == pytest.approx((-0.005, 250.005))
    log = car_frames('toyota', seconds=60.0)
    path = tmp_path / 'rav4.log'
    write_log(log.frames, path)
    m4 = tmp_path / 'four.yaml'
    m4.write_text('dbc: opendbc:toyota_nodsu_pt_generated.dbc\ntrigger: KINEMATICS\n'
                  'messages: {KINEMATICS: {protection: none}, SPEED: {protection: none}}\n'
                  'fields:\n'
                  '  ax_mps2: {message: KINEMATICS, signal: ACCEL_X}\n'
                  '  ay_mps2: {message: KINEMATICS, signal: ACCEL_Y}\n'
                  '  yaw_rate_radps: {message: KINEMATICS, signal: YAW_RATE}\n'
                  '  speed_mps: {message: SPEED, signal: SPEED}\n')
    assert cli(['can', 'decode', str(path), '--mapping', str(m4)]) == 0
    text = capsys.readouterr().out
    assert 'states   3000' in text and 'range_errors     0' in text


def _toyota_doc(**fields):
    doc = {'dbc': 'opendbc:toyota_nodsu_pt_generated.dbc', 'trigger': 'KINEMATICS',
           'messages': {'KINEMATICS': {'protection': 'none'},
                        'SPEED': {'protection': {'counter': None, 'crc': 'CHECKSUM',
                                                 'algorithm': 'toyota'}}},
           'fields': {'ax_mps2': {'message': 'KINEMATICS', 'signal': 'ACCEL_X'},
                      'ay_mps2': {'message': 'KINEMATICS', 'signal': 'ACCEL_Y'},
                      'yaw_rate_radps': {'message': 'KINEMATICS', 'signal': 'YAW_RATE'},
                      'speed_mps': {'message': 'SPEED', 'signal': 'SPEED'}},
           # the DBC's VSC1S07 is on the keypad's 0x320; this bus does not carry it
           'absent_messages': ['VSC1S07']}
    for k, v in fields.items():
        doc['fields'][k].update(v)
    return doc


def _toyota_frames(mapping, ax, speed_kmh, n=20):
    c = mapping.codec
    frames = []
    for _ in range(n):
        frames.append((0xB4, c.encode('SPEED', {'SPEED': speed_kmh})))
        frames.append((0x24, c.encode('KINEMATICS', {'ACCEL_X': ax, 'ACCEL_Y': -1.0,
                                                     'YAW_RATE': -20.0})))
    return frames


def _feed(mapping, frames):
    dec = BusDecoder(mapping)
    out = [dec.feed(fid, d, i * 0.01, rx_time=i * 0.01) for i, (fid, d) in enumerate(frames)]
    return dec, [o for o in out if o is not None]


def test_implausible_value_is_counted_per_field_and_never_a_state():
    m = mapping_from_dict(_toyota_doc())
    dec, states = _feed(m, _toyota_frames(m, ax=-17.0, speed_kmh=50))     # |ax| > 15 m/s^2
    assert states == []
    assert dec.counts['plausibility_errors'] == 20 and dec.counts['implausible_ax_mps2'] == 20
    assert 'ax_mps2 = -17' in dec.last_error and '[-15, 15]' in dec.last_error
    # speed above 70 m/s (260 km/h) rejects the SPEED frames: states have no speed
    dec, states = _feed(m, _toyota_frames(m, ax=-3.0, speed_kmh=260))
    assert dec.counts['implausible_speed_mps'] == 20 and len(states) == 20
    assert all(math.isnan(s.values['speed_mps']) for s in states)
    # per-field plausibility in the mapping lets it through
    m2 = mapping_from_dict(_toyota_doc(ax_mps2={'plausible': [-18, 18]}))
    dec, states = _feed(m2, _toyota_frames(m2, ax=-17.0, speed_kmh=50))
    assert len(states) == 20 and states[0].values['ax_mps2'] == pytest.approx(-17.0, abs=0.02)
    m3 = mapping_from_dict({**_toyota_doc(), 'plausibility': {'speed_mps': [0, 80]}})
    dec, states = _feed(m3, _toyota_frames(m3, ax=0.0, speed_kmh=260))
    assert states[-1].values['speed_mps'] == pytest.approx(260 / 3.6, abs=1e-3)


def test_dbc_ranges_only_where_the_mapping_asks_and_never_placeholders():
    plaus = {'plausibility': {'speed_mps': [0, 100]}}
    # SPEED's DBC range [0|250] km/h is real; by default a foreign DBC's is not enforced
    m = mapping_from_dict({**_toyota_doc(), **plaus})
    fast = _toyota_frames(m, ax=0.0, speed_kmh=300)
    dec, states = _feed(m, fast)
    assert dec.counts['range_errors'] == 0 and states[-1].values['speed_mps'] > 80
    # asked for on the field: rejected and counted
    m = mapping_from_dict({**_toyota_doc(speed_mps={'enforce_dbc_range': True}), **plaus})
    dec, states = _feed(m, fast)
    assert dec.counts['range_errors'] == 20 and 'SPEED.SPEED' in dec.last_error
    # asked for on KINEMATICS, whose ranges are placeholders: still every frame decodes
    doc = _toyota_doc()
    doc['messages']['KINEMATICS'] = {'protection': 'none', 'enforce_dbc_range': True}
    m = mapping_from_dict({**doc, 'enforce_dbc_range': True})
    dec, states = _feed(m, _toyota_frames(m, ax=-9.0, speed_kmh=50))
    assert dec.counts['range_errors'] == 0 and len(states) == 20
    assert states[0].values['yaw_rate_radps'] == pytest.approx(-20 * math.pi / 180, abs=5e-3)


def test_suite_dbc_ranges_are_enforced():
    from road2track_core.can.codec import suite_codec

    c = suite_codec()
    data = bytearray(c.encode('R2T_Keypad', {'MiscValue': 10}, counter=2))
    data[2] = 12
    data[0] = frame_checksum('crc8_h2f', 0x320, data, 2, [0x20], 0, 0xFF)
    with pytest.raises(FrameError) as e:
        c.decode(0x320, bytes(data))
    assert e.value.kind == 'range'


def test_bridge_diagnostics_publish_the_plausibility_counts(tmp_path):
    """The bridge's vehicle-state status counts implausible values per field and warns."""
    import can
    import yaml

    from can_bridge_node.bridge import WARN, BridgeCore, BridgeSettings

    path = tmp_path / 'toyota.yaml'
    path.write_text(yaml.safe_dump(_toyota_doc()))
    core = BridgeCore(BridgeSettings(mapping=str(path), allow_unverified_plan=True),
                      on_event=lambda *a: None, on_stop=lambda *a: None)
    ch = 'plaus-diag'
    car = can.Bus(interface='virtual', channel=ch, ignore_config=True)
    core.attach(can.Bus(interface='virtual', channel=ch, ignore_config=True))
    states = []
    core.on_state = states.append
    try:
        for i, (fid, data) in enumerate(_toyota_frames(core.mapping, ax=-17.0, speed_kmh=50)
                                        + _toyota_frames(core.mapping, ax=-3.0, speed_kmh=50)):
            car.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            core.poll(1.0 + 0.005 * i)
        diag = {d.name: d for d in core.diagnostics()}['can_bridge: vehicle state']
    finally:
        car.shutdown()
        core.close()
    assert diag.values['plausibility_errors'] == '20'
    assert diag.values['implausible_ax_mps2'] == '20'
    assert diag.values['implausible_speed_mps'] == '0'
    assert diag.level == WARN and '20 plausibility_errors' in diag.message
    assert len(states) == 20 and all(s.values['ax_mps2'] < -2.9 for s in states)


def test_checksum_layout_must_fit_the_algorithm():
    db = load_database(resolve_dbc('opendbc:toyota_nodsu_pt_generated.dbc'))
    with pytest.raises(Exception, match='honda checksum must be the low nibble'):
        Codec(db, {'SPEED': Protection(counter_signal=None, crc_signal='CHECKSUM',
                                       algorithm='honda')})
    hdb = load_database(resolve_dbc('opendbc:honda_civic_touring_2016_can_generated.dbc'))
    with pytest.raises(Exception, match='toyota checksum must be the whole last byte'):
        Codec(hdb, {'VEHICLE_DYNAMICS': Protection(counter_signal='COUNTER',
                                                   crc_signal='CHECKSUM', algorithm='toyota')})
    assert Protection(algorithm='autosar_crc8').algorithm == 'crc8_h2f'


def test_generated_opendbc_dbcs_resolve_and_cantools_agrees():
    for name in ('toyota_nodsu_pt_generated', 'honda_civic_touring_2016_can_generated',
                 'hyundai_canfd_generated'):
        db = load_database(resolve_dbc(f'opendbc:{name}.dbc'))
        assert len(db.messages) > 20
    db = load_database(resolve_dbc('opendbc:toyota_nodsu_pt_generated.dbc'))
    ref = cantools.database.load_string(
        __import__('opendbc').get_generated_dbcs()['toyota_nodsu_pt_generated'], strict=False)
    assert {m.name for m in db.messages} == {m.name for m in ref.messages}
