"""Real cars, round 2 (issue 26 §7): Ford's checksum, Hyundai's unit-less yaw rate, Honda's
ENGINE_DATA checksum against opendbc, and the suite's own CAN ids shared with a car.
"""

import ast
import importlib.resources
import math
from pathlib import Path

import can
import numpy as np
import pytest

from can_bridge_node.bridge import ERROR, BridgeCore, BridgeSettings
from can_bridge_node.decoder import KEYPAD_MAX_FRAMES_PER_S, BusDecoder, DecodedState, KeypadEvent
from can_bridge_node.errors import ConfigError
from can_bridge_node.logs import write_candump_log
from can_bridge_node.mapping import load_mapping, mapping_from_dict, own_id_collisions
from road2track_core.can.codec import Codec, Protection, load_database, resolve_dbc, suite_codec
from road2track_core.can.crc import FORD_CHECKSUMS, ford_checksum, honda_checksum
from road2track_core.can.errors import CanConfigError

DEG = math.pi / 180
SUITE = suite_codec()
FORD_ABSENT = ['APIM_Request_Signals_5_FD1', 'EngVehicleSpThrottle2', 'TorqueDataEngFlags']


def opendbc_ford_checksum():
    """opendbc's own Ford checksum (``checksum`` of opendbc/safety/tests/test_ford.py).

    The test module needs opendbc's compiled safety library to import; its checksum function
    is pure Python, so it is taken from the installed source and run as it is.
    """
    src = Path(str(importlib.resources.files('opendbc') / 'safety' / 'tests' / 'test_ford.py'))
    tree = ast.parse(src.read_text())
    keep = [n for n in tree.body if (isinstance(n, ast.FunctionDef) and n.name == 'checksum')
            or (isinstance(n, ast.Assign) and all(isinstance(t, ast.Name)
                                                   and t.id.startswith('MSG_')
                                                   for t in n.targets))]
    scope: dict = {}
    exec(compile(ast.Module(body=keep, type_ignores=[]), str(src), 'exec'), scope)  # noqa: S102
    fn = scope['checksum']
    return lambda addr, data: fn((addr, bytes(data), 0))[1]


@pytest.mark.parametrize('address', sorted(FORD_CHECKSUMS))
def test_ford_checksum_equals_opendbcs_on_random_frames(address):
    ref = opendbc_ford_checksum()
    byte = FORD_CHECKSUMS[address][0]
    rng = np.random.default_rng(address)
    for data in rng.integers(0, 256, size=(3000, 8), dtype=np.uint8):
        data = bytes(data)
        assert ford_checksum(address, data) == ref(address, data)[byte]


@pytest.mark.parametrize('address, data, want', [
    # BrakeSysFeatures: 0x10 + 0xCC + Qf (0x8C >> 6 = 2) + counter ((0x8C >> 2) & 0xF = 3)
    #   = 225 -> 0xFF - 225 = 0x1E
    (0x415, '10cc8c0000000000', 0x1E),
    # Yaw_Data_FD1: 0x80 + 0x00 + 0x81 + 0xF4 + counter 0x07 + Qf 3 + Qf 3 = 514 -> 0xFD
    (0x91, '800081f40007f000', 0xFD),
    # EngVehicleSpThrottle2: counter 5 + Qf 3 + 0x13 + 0x88 = 163 -> 0x5C
    (0x202, '0000280060001388', 0x5C),
])
def test_ford_checksum_vectors(address, data, want):
    assert ford_checksum(address, bytes.fromhex(data)) == want


def ford_doc(**extra):
    doc = {'dbc': 'opendbc:ford_lincoln_base_pt.dbc', 'trigger': 'Yaw_Data_FD1',
           'messages': {
               'Yaw_Data_FD1': {'protection': {'counter': 'VehRollYaw_No_Cnt',
                                               'crc': 'VehRollYawW_No_Cs', 'algorithm': 'ford'}},
               'Accel_Data_FD1': {'protection': {'counter': 'VehLatLongVert_No_Cnt',
                                                 'crc': None, 'algorithm': 'none'}},
               'BrakeSysFeatures': {'protection': {'counter': 'VehVActlBrk_No_Cnt',
                                                   'crc': 'VehVActlBrk_No_Cs',
                                                   'algorithm': 'ford'}}},
           'fields': {'ax_mps2': {'message': 'Accel_Data_FD1', 'signal': 'VehLong2_A_Actl'},
                      'ay_mps2': {'message': 'Accel_Data_FD1', 'signal': 'VehLat2_A_Actl'},
                      'yaw_rate_radps': {'message': 'Yaw_Data_FD1', 'signal': 'VehYaw_W_Actl'},
                      'speed_mps': {'message': 'BrakeSysFeatures',
                                    'signal': 'Veh_V_ActlBrk'}},
           'absent_messages': FORD_ABSENT}
    doc.update(extra)
    return doc


def ford_frames(n=500, corrupt=()):
    """A Ford bus at 50 Hz (cantools-encoded, opendbc's checksum); the expected states."""
    db = load_database(resolve_dbc('opendbc:ford_lincoln_base_pt.dbc'))
    ref = opendbc_ford_checksum()
    frames, expected = [], []
    for i in range(n):
        t = 100.0 + 0.02 * i
        v_kmh = 30.0 + 20.0 * math.sin(0.05 * i)
        r, ax, ay = 0.3 * math.sin(0.1 * i), 2.0 * math.cos(0.07 * i), 3.0 * math.sin(0.09 * i)
        msgs = [('BrakeSysFeatures', {'Veh_V_ActlBrk': v_kmh, 'VehVActlBrk_No_Cnt': i % 16,
                                      'VehVActlBrk_D_Qf': 3}),
                ('Accel_Data_FD1', {'VehLong2_A_Actl': ax, 'VehLat2_A_Actl': ay,
                                    'VehLatLongVert_No_Cnt': i % 256}),
                ('Yaw_Data_FD1', {'VehYaw_W_Actl': r, 'VehRol_W_Actl': 0.0,
                                  'VehRollYaw_No_Cnt': i % 256, 'VehYawWActl_D_Qf': 3,
                                  'VehRolWActl_D_Qf': 3})]
        decoded = {}
        for name, values in msgs:
            m = db.get_message_by_name(name)
            data = bytearray(m.encode({sg.name: 0 for sg in m.signals} | values, strict=False,
                                      padding=True))
            if m.frame_id in FORD_CHECKSUMS:
                byte = FORD_CHECKSUMS[m.frame_id][0]
                data = bytearray(ref(m.frame_id, data))
                if i in corrupt and name == 'Yaw_Data_FD1':
                    data[byte] ^= 0x01
            decoded[name] = m.decode(bytes(data))
            frames.append(can.Message(timestamp=t, arbitration_id=m.frame_id,
                                      data=bytes(data), is_extended_id=False))
        if i not in corrupt:
            expected.append((t, decoded))
    return frames, expected


def test_a_ford_decodes_exactly_with_the_ford_checksum():
    dec = BusDecoder(mapping_from_dict(ford_doc()))
    frames, expected = ford_frames(corrupt={100, 300})
    states = [s for m in frames
              if isinstance(s := dec.feed(m.arbitration_id, m.data, m.timestamp,
                                          rx_time=m.timestamp), DecodedState)]
    assert dec.counts['crc_errors'] == 2 and dec.counts['dlc_errors'] == 0
    got = {round(s.stamp_s, 6): s for s in states}
    # the first frame of each message only seeds its counter; after a corrupt frame the
    # counter resynchronises on the next one
    assert len(states) >= len(expected) - 4
    for t, d in expected:
        s = got.get(round(t, 6))
        if s is None:
            continue
        assert s.values['yaw_rate_radps'] == pytest.approx(d['Yaw_Data_FD1']['VehYaw_W_Actl'])
        assert s.values['speed_mps'] == pytest.approx(d['BrakeSysFeatures']['Veh_V_ActlBrk'] / 3.6)
        assert s.values['ax_mps2'] == pytest.approx(d['Accel_Data_FD1']['VehLong2_A_Actl'])
        assert s.values['ay_mps2'] == pytest.approx(d['Accel_Data_FD1']['VehLat2_A_Actl'])


def test_ford_on_a_message_opendbc_does_not_define_it_for_is_refused():
    db = load_database(resolve_dbc('opendbc:ford_lincoln_base_pt.dbc'))
    with pytest.raises(CanConfigError, match=r'on one of the messages .*BrakeSysFeatures'):
        Codec(db, {'Accel_Data_FD1': Protection(counter_signal='VehLatLongVert_No_Cnt',
                                                crc_signal='VehLatLongVertA_No_Cs',
                                                algorithm='ford')})


def test_the_bridge_refuses_a_car_dbc_on_the_suites_own_ids(tmp_path):
    doc = ford_doc()
    del doc['absent_messages']
    m = mapping_from_dict(doc, where='ford.yaml')
    assert {s for _, s in own_id_collisions(m)} == {'R2T_Command (0x200)', 'R2T_PlanInfo (0x202)',
                                                    'R2T_PathVel (0x211)'}
    with pytest.raises(ConfigError) as e:
        BridgeCore(BridgeSettings(), mapping=m)
    text = str(e.value)
    assert 'ford.yaml' in text and 'EngVehicleSpThrottle2 on R2T_PlanInfo (0x202)' in text
    assert 'absent_messages' in text
    BridgeCore(BridgeSettings(), mapping=mapping_from_dict(ford_doc())).close()  # declared
    used = ford_doc()
    used['messages']['EngVehicleSpThrottle2'] = {'protection': 'none'}
    used['fields']['speed_mps'] = {'message': 'EngVehicleSpThrottle2', 'signal': 'Veh_V_ActlEng'}
    used['absent_messages'] = ['APIM_Request_Signals_5_FD1', 'TorqueDataEngFlags']
    with pytest.raises(ConfigError, match='EngVehicleSpThrottle2 is used by the mapping: this car '
                                          'cannot share its bus'):
        BridgeCore(BridgeSettings(), mapping=mapping_from_dict(used))
    used['absent_messages'].append('EngVehicleSpThrottle2')
    with pytest.raises(ConfigError, match='used by the mapping; it cannot be absent'):
        mapping_from_dict(used)


@pytest.mark.parametrize('name', ['mapping_toyota.yaml', 'mapping_honda.yaml',
                                  'mapping_hyundai_canfd.yaml', 'mapping_vw_mqb.yaml',
                                  'mapping_road2track.yaml'])
def test_the_bundled_mappings_are_accepted(name):
    BridgeCore(BridgeSettings(), mapping=load_mapping(name)).close()


def keypad(value, counter):
    return SUITE.encode('R2T_Keypad', {'MiscValue': value}, counter=counter)


def feed_all(dec, frames):
    return [dec.feed(fid, data, t, rx_time=t) for t, fid, data in frames]


def test_a_car_frame_on_the_keypad_id_is_a_fault_never_a_rating():
    dec = BusDecoder(load_mapping('mapping_honda.yaml'))
    # the Honda bus: 4-byte frames on 0x320, 10 per second
    out = feed_all(dec, [(1.0 + 0.1 * i, 0x320, bytes([i, 0, 0, 7])) for i in range(50)])
    assert not any(isinstance(o, KeypadEvent) for o in out)
    assert dec.counts['foreign_frames'] == 50 and dec.counts['dlc_errors'] == 0
    fault = dec.take_foreign_fault()
    assert '0x320' in fault and '4 data bytes' in fault and '50 such frames' in fault
    assert dec.take_foreign_fault() is None  # once per episode
    # a sender of 8-byte frames at 100 Hz, even ones that pass the keypad's CRC
    out = feed_all(dec, [(20.0 + 0.01 * i, 0x320, keypad(3, i % 16)) for i in range(200)])
    events = [o for o in out if isinstance(o, KeypadEvent)]
    assert len(events) <= KEYPAD_MAX_FRAMES_PER_S and dec.counts['foreign_frames'] >= 180
    assert 'a keypad sends at most' in dec.take_foreign_fault()
    # after FOREIGN_QUIET_S without one, the real keypad is read again
    assert dec.feed(0x320, keypad(4, 5), 40.0, rx_time=40.0).value == 4
    assert not dec.foreign_active(40.0)


def test_a_frame_on_an_id_the_suite_sends_is_a_foreign_sender():
    dec = BusDecoder(load_mapping('mapping_vw_mqb.yaml'))
    cmd = SUITE.encode('R2T_Command', {}, counter=1)
    assert dec.feed(0x200, cmd, 1.0, rx_time=1.0) is None
    assert dec.counts['foreign_frames'] == 1 and dec.counts['ignored'] == 0
    assert 'R2T_Command (0x200)' in dec.take_foreign_fault()
    # offline, a test-track log holds the suite's own frames: valid ones are not foreign
    offline = BusDecoder(load_mapping('mapping_vw_mqb.yaml'), own_frames_expected=True)
    offline.feed(0x200, cmd, 1.0, rx_time=1.0)
    offline.feed(0x200, bytes(8), 1.1, rx_time=1.1)  # a CRC no suite frame has
    assert offline.counts['foreign_frames'] == 1 and offline.counts['ignored'] == 1


def test_the_bridge_raises_a_fault_for_a_foreign_sender():
    events = []
    core = BridgeCore(BridgeSettings(allow_unverified_plan=True),
                      mapping=load_mapping('mapping_honda.yaml'),
                      on_event=lambda lvl, text: events.append((lvl.name, text)))
    ch = 'foreign-sender'
    car = can.Bus(interface='virtual', channel=ch, ignore_config=True)
    core.attach(can.Bus(interface='virtual', channel=ch, ignore_config=True))
    try:
        for i in range(30):
            car.send(can.Message(arbitration_id=0x320, data=bytes(4), is_extended_id=False))
            core.poll(1.0 + 0.1 * i)
        bus = {d.name: d for d in core.diagnostics()}['can_bridge: bus']
    finally:
        car.shutdown()
        core.close()
    faults = [t for lvl, t in events if lvl == 'ERROR' and 'foreign sender' in t]
    assert len(faults) == 1 and '0x320' in faults[0]
    assert bus.level == ERROR and 'foreign sender' in bus.message
    assert int(bus.values['foreign_frames']) == 30


GENESIS = {'dbc': 'opendbc:hyundai_i30_2014.dbc', 'trigger': 'ESP2',
           'messages': {'ESP2': {'period_s': 0.02, 'timeout_s': 0.2, 'protection': 'none'},
                        'WHL_SPD': {'period_s': 0.02, 'timeout_s': 0.2, 'protection': 'none'}},
           'fields': {'ax_mps2': {'message': 'ESP2', 'signal': 'LONG_ACCEL'},
                      'ay_mps2': {'message': 'ESP2', 'signal': 'LAT_ACCEL'},
                      'yaw_rate_radps': {'message': 'ESP2', 'signal': 'YAW_RATE'},
                      'speed_mps': {'message': 'WHL_SPD', 'signal': 'WHL_SPD_FL'}}}


def test_a_signal_without_a_dbc_unit_asks_for_one_in_the_mapping():
    with pytest.raises(ConfigError) as e:
        mapping_from_dict(GENESIS, where='genesis.yaml')
    text = str(e.value)
    assert 'genesis.yaml.fields.yaw_rate_radps' in text and 'ESP2.YAW_RATE no unit' in text
    assert '"unit: deg/s"' in text


def test_genesis_esp2_frames_decode_exactly_with_unit_deg_s():
    import copy

    doc = copy.deepcopy(GENESIS)
    doc['fields']['yaw_rate_radps']['unit'] = 'deg/s'
    m = mapping_from_dict(doc)
    db = m.codec.db
    esp2, whl = db.get_message_by_name('ESP2'), db.get_message_by_name('WHL_SPD')
    dec = BusDecoder(m)
    rng = np.random.default_rng(26)
    want, got = [], []
    for i in range(3642):
        t = 0.02 * i
        spd = whl.encode({s.name: 0 for s in whl.signals} | {'WHL_SPD_FL': 50.0}, strict=False)
        dec.feed(whl.frame_id, spd, t, rx_time=t)
        values = {s.name: 0 for s in esp2.signals}
        values.update(LONG_ACCEL=rng.uniform(-8, 8), LAT_ACCEL=rng.uniform(-8, 8),
                      YAW_RATE=rng.uniform(-40, 40))
        data = esp2.encode(values, strict=False)
        want.append(esp2.decode(data))
        s = dec.feed(esp2.frame_id, data, t + 0.001, rx_time=t + 0.001)
        got.append(s)
    assert all(isinstance(s, DecodedState) for s in got) and dec.counts['states'] == 3642
    for s, w in zip(got, want, strict=True):
        assert s.values['yaw_rate_radps'] == pytest.approx(w['YAW_RATE'] * DEG, abs=1e-12)
        assert s.values['ax_mps2'] == pytest.approx(w['LONG_ACCEL'], abs=1e-12)


def test_honda_engine_data_checksum_equals_opendbcs_on_real_like_frames():
    from opendbc.car.honda.hondacan import honda_checksum as od_honda

    db = load_database(resolve_dbc('opendbc:honda_civic_touring_2016_can_generated.dbc'))
    msg = db.get_message_by_name('ENGINE_DATA')
    codec = Codec(db, {'ENGINE_DATA': Protection(counter_signal='COUNTER',
                                                 crc_signal='CHECKSUM', algorithm='honda')})
    check = codec.frame_checker(msg.frame_id, False)
    rng = np.random.default_rng(344)
    passed = 0
    n = 3187
    bad = {1234}
    for i in range(n):
        values = {s.name: 0 for s in msg.signals}
        values.update(XMISSION_SPEED=rng.uniform(0, 150), ENGINE_RPM=rng.uniform(700, 6000),
                      XMISSION_SPEED2=rng.uniform(0, 150), ODOMETER=i % 256, COUNTER=i % 4)
        data = bytearray(msg.encode(values, strict=False))
        data[-1] = (data[-1] & 0xF0) | od_honda(msg.frame_id, None, data)
        assert honda_checksum(msg.frame_id, data) == od_honda(msg.frame_id, None, data)
        if i in bad:
            data[2] ^= 0x10  # one bit flipped on the wire
        try:
            check(bytes(data))
            passed += 1
        except Exception:  # noqa: BLE001 - counted
            pass
    assert passed == n - len(bad)


def test_can_decode_reports_frames_on_the_suites_ids_in_a_log(tmp_path, capsys):
    from can_bridge_node.real_cars import car_frames
    from road2track.cli import main

    frames = list(car_frames('honda', seconds=6.0).frames)
    t0 = frames[0].timestamp
    frames += [can.Message(timestamp=t0 + 0.1 * i, arbitration_id=0x320, data=bytes(4),
                           is_extended_id=False) for i in range(40)]
    frames.sort(key=lambda m: m.timestamp)
    log = tmp_path / 'honda.log'
    write_candump_log(frames, log)
    assert main(['can', 'decode', str(log), '--mapping', 'mapping_honda.yaml']) == 0
    out = capsys.readouterr().out
    assert 'own ids: 40 frames on R2T_Keypad (0x320) (lengths [4]' in out
    assert 'came from another sender' in out


def decode(tmp_path, capsys, frames, mapping='mapping_honda.yaml', name='x.log'):
    from road2track.cli import main

    log = tmp_path / name
    write_candump_log(frames, log)
    rc = main(['can', 'decode', str(log), '--mapping', mapping])
    return rc, capsys.readouterr()


def honda(seconds=4.0, **kw):
    from can_bridge_node.real_cars import car_frames

    return car_frames('honda', seconds=seconds, **kw).frames


def test_can_decode_without_states_is_an_error_that_says_why(tmp_path, capsys):
    rc, cap = decode(tmp_path, capsys, honda(), mapping='mapping_vw_mqb.yaml')
    assert rc == 2 and cap.err.count('\n') == 1
    assert '0 vehicle states' in cap.err and "none of the mapping's messages" in cap.err
    assert 'ESP_02 (0x101)' in cap.err and 'another car' in cap.err
    ext = [can.Message(timestamp=1.0 + 0.02 * i, arbitration_id=0x18FEF100 + i % 3,
                       data=bytes(8), is_extended_id=True) for i in range(100)]
    rc, cap = decode(tmp_path, capsys, ext, name='ext.log')
    assert rc == 2 and 'only extended (29-bit) ids' in cap.err and '0x18FEF100 (ext)' in cap.err
    rc, cap = decode(tmp_path, capsys, honda(break_crc={'VEHICLE_DYNAMICS': 1}), name='crc.log')
    assert rc == 2 and 'frames of the trigger VEHICLE_DYNAMICS were rejected' in cap.err
    assert 'crc_errors' in cap.err
    rc, cap = decode(tmp_path, capsys, [], name='empty.log')
    assert rc == 2 and 'no CAN frames' in cap.err
    rc, cap = decode(tmp_path, capsys, honda(), name='good.log')
    assert rc == 0 and cap.err == ''


def test_can_decode_span_and_rate_for_out_of_order_stamps(tmp_path, capsys):
    import re

    frames = honda(seconds=8.0)
    rc, cap = decode(tmp_path, capsys, frames, name='ordered.log')
    assert rc == 0 and 'out of order' not in cap.out
    want = re.search(r'span\s+(\S+) s\s+state rate (\S+) Hz', cap.out).groups()
    half = len(frames) // 2
    shuffled = frames[half:] + frames[:half]  # a log written from a ring buffer
    rc, cap = decode(tmp_path, capsys, shuffled, name='shuffled.log')
    assert rc == 0
    got = re.search(r'span\s+(\S+) s\s+state rate (\S+) Hz', cap.out).groups()
    assert float(got[0]) == pytest.approx(float(want[0]), abs=0.05)
    assert float(got[1]) == pytest.approx(float(want[1]), rel=0.02)
    assert 'time stamps are out of order: 1 frame stamped' in cap.out


def test_can_decode_of_a_corrupt_gz_is_one_line(tmp_path, capsys):
    from road2track.cli import main

    log = tmp_path / 'drive.log.gz'
    log.write_bytes(b'\x1f\x8b\x08\x00' + b'\x00' * 40)  # a gzip header, then no deflate data
    assert main(['can', 'decode', str(log), '--mapping', 'mapping_honda.yaml']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'drive.log.gz:1: cannot read' in err
