"""YAML mappings: the suite's own bus, and a production VW MQB DBC from opendbc."""

import math

import cantools
import pytest

from can_bridge_node.decoder import BusDecoder
from can_bridge_node.errors import ConfigError
from can_bridge_node.mapping import (
    G0,
    TIMING_PARAMS,
    MessageTiming,
    load_mapping,
    mapping_from_dict,
)
from road2track_core.can.codec import resolve_dbc


def mqb_frame(db, name, counter, values):
    """Build a frame with cantools from the opendbc DBC; checksum with opendbc's function."""
    from opendbc.car.volkswagen.mqbcan import volkswagen_mqb_meb_checksum

    m = db.get_message_by_name(name)
    full = {s.name: 0 for s in m.signals}
    full.update(values)
    full['COUNTER'] = counter
    data = bytearray(m.encode(full, strict=True))
    data[0] = volkswagen_mqb_meb_checksum(m.frame_id, None, data)
    return m.frame_id, bytes(data)


@pytest.fixture(scope='module')
def mqb():
    return cantools.database.load_file(str(resolve_dbc('opendbc:vw_mqb.dbc')), strict=False)


def test_vw_mqb_mapping_converts_units_and_sign_bits(mqb):
    mapping = load_mapping('mapping_vw_mqb.yaml')
    dec = BusDecoder(mapping)
    t = 100.0
    out = []
    for k in range(3):
        for name, vals in (
                ('ESP_21', {'ESP_v_Signal': 36.0}),                       # 36 km/h
                ('LWI_01', {'LWI_Lenkradwinkel': 156.0, 'LWI_VZ_Lenkradwinkel': 1}),
                ('ESP_02', {'ESP_Laengsbeschl': -1.5, 'ESP_Querbeschleunigung': 0.2,
                            'ESP_Gierrate': 11.46, 'ESP_VZ_Gierrate': 1})):
            fid, data = mqb_frame(mqb, name, k, vals)
            t += 0.005
            r = dec.feed(fid, data, t, rx_time=t)
            if r is not None:
                out.append(r)
    assert len(out) == 2 and dec.counts['resync_frames'] == 3
    assert dec.counts['crc_errors'] == 0 and dec.counts['counter_errors'] == 0
    s = out[-1].values
    assert s['speed_mps'] == pytest.approx(10.0, abs=0.003)              # km/h -> m/s
    assert s['ax_mps2'] == pytest.approx(-1.5, abs=0.02)
    assert s['ay_mps2'] == pytest.approx(0.2 * G0, abs=0.01 * G0)        # g -> m/s^2
    assert s['yaw_rate_radps'] == pytest.approx(-math.radians(11.46), abs=1e-4)  # sign bit
    assert s['steering_angle_rad'] == pytest.approx(-math.radians(156.0) * 0.0641, rel=1e-3)
    assert math.isnan(s['x_m']) and not out[-1].has_pose
    assert out[-1].stamp_s == pytest.approx(t)                          # the ESP_02 frame's time


def test_vw_mqb_wrong_checksum_and_frozen_counter_are_rejected(mqb):
    dec = BusDecoder(load_mapping('mapping_vw_mqb.yaml'))
    fid, good = mqb_frame(mqb, 'ESP_02', 3, {'ESP_Laengsbeschl': 0.5})
    bad = bytes([good[0] ^ 0xFF]) + good[1:]
    assert dec.feed(fid, bad, 1.0, rx_time=1.0) is None
    assert dec.counts['crc_errors'] == 1
    fid, seed = mqb_frame(mqb, 'ESP_02', 2, {'ESP_Laengsbeschl': 0.5})
    assert dec.feed(fid, seed, 1.01, rx_time=1.01) is None               # seeds the counter
    assert dec.feed(fid, good, 1.02, rx_time=1.02) is not None
    assert dec.feed(fid, good, 1.04, rx_time=1.04) is None               # same counter again
    assert dec.counts['counter_errors'] == 1


def test_suite_keypad_is_decoded_next_to_a_production_dbc():
    from road2track_core.can.codec import suite_codec

    dec = BusDecoder(load_mapping('mapping_vw_mqb.yaml'))
    ev = dec.feed(0x320, suite_codec().encode('R2T_Keypad', {'MiscValue': 7}, counter=3), 2.0)
    assert ev.value == 7 and dec.counts['keypad_events'] == 1


def test_other_production_frames_are_ignored_not_decoded(mqb):
    dec = BusDecoder(load_mapping('mapping_vw_mqb.yaml'))
    fid, data = mqb_frame(mqb, 'ESP_05', 0, {})
    assert dec.feed(fid, data, 1.0) is None
    assert dec.counts['ignored'] == 1 and dec.counts['crc_errors'] == 0


BASE = {'dbc': 'road2track.dbc', 'trigger': 'VEH_Accel',
        'messages': {'VEH_Accel': {}, 'VEH_Rates': {}, 'VEH_Speed': {}},
        'fields': {'ax_mps2': {'message': 'VEH_Accel', 'signal': 'AccelX'},
                   'ay_mps2': {'message': 'VEH_Accel', 'signal': 'AccelY'},
                   'yaw_rate_radps': {'message': 'VEH_Rates', 'signal': 'YawRate'},
                   'speed_mps': {'message': 'VEH_Speed', 'signal': 'Speed'}}}


def variant(**fields):
    import copy

    d = copy.deepcopy(BASE)
    for k, v in fields.items():
        if v is None:
            d['fields'].pop(k)
        else:
            d['fields'][k] = v
    return d


@pytest.mark.parametrize('doc, match', [
    (variant(speed_mps=None), r"required field\(s\) \['speed_mps'\]"),
    (variant(speed_mps={'message': 'VEH_Speed', 'signal': 'Sped'}), "no signal 'Sped'"),
    (variant(speed_mps={'message': 'VEH_Speed', 'signal': 'Speed', 'unit': 'deg'}),
     "'deg' is a unit of angle"),
    (variant(speed_mps={'message': 'VEH_Speed', 'signal': 'Speed', 'unit': 'furlong'}),
     "unknown unit 'furlong'"),
    (variant(speed_mps={'message': 'VEH_Speed', 'signal': 'Speed', 'sign': 2}),
     'expected 1 or -1'),
    (variant(speed_mps={'message': 'VEH_Pose', 'signal': 'PosX'}), 'not listed under messages'),
    (variant(wheel_mps={'message': 'VEH_Speed', 'signal': 'Speed'}),
     'not a vehicle state field'),
    (variant(x_m={'message': 'VEH_Accel', 'signal': 'AccelX', 'unit': 'm'}),
     'map all of'),
    ({**BASE, 'trigger': 'VEH_Pose'}, 'must be one of the listed messages'),
    ({**BASE, 'messages': {**BASE['messages'], 'ESP_02': {}}}, "no message 'ESP_02'"),
    ({**BASE, 'colour': 'red'}, r"unknown key\(s\) \['colour'\]"),
    ({**BASE, 'messages': {'VEH_Accel': {'period_s': 0.02, 'timeout_s': 0.01},
                           'VEH_Rates': {}, 'VEH_Speed': {}}}, 'timeout_s'),
])
def test_mapping_errors_name_what_is_wrong(doc, match):
    with pytest.raises(ConfigError, match=match):
        mapping_from_dict(doc, where='m.yaml')


def test_timing_rows_defaults_are_the_loaders_defaults():
    # the loader: period_s the DBC's cycle time (else the row's default), timeout_s 5 periods
    from can_bridge_node import mapping
    period, timeout = (row.default for row in TIMING_PARAMS)
    assert mapping._DEFAULT_PERIOD_S == period
    assert timeout == pytest.approx(mapping._TIMEOUT_PERIODS * period)
    m = mapping_from_dict(BASE, where='m.yaml')  # no period given: the DBC's 20 ms
    for name, timing in m.messages.items():
        cycle_s = m.codec.db.get_message_by_name(name).cycle_time / 1000.0
        assert (timing.period_s, timing.timeout_s) == pytest.approx((cycle_s, 5 * cycle_s))
    prot = next(iter(m.messages.values())).protection
    with pytest.raises(ConfigError, match=r'timeout_s .*expected float'):
        MessageTiming(0.02, True, prot)
    with pytest.raises(ConfigError, match=r'period_s: expected > 0'):
        MessageTiming(0.0, 0.1, prot)


def test_qualifier_signal_makes_a_field_nan_not_a_wrong_value():
    doc = variant(ax_mps2={'message': 'VEH_Accel', 'signal': 'AccelX'},
                  speed_mps={'message': 'VEH_Speed', 'signal': 'Speed',
                             'invalid_signal': 'FollowerFault', 'invalid_when': 1})
    for name, did in (('VEH_Accel', 0), ('VEH_Rates', 1), ('VEH_Speed', 2)):
        doc['messages'][name] = {'protection': {'data_id': did}}
    dec = BusDecoder(mapping_from_dict(doc))
    from road2track_core.can.codec import suite_codec

    c = suite_codec()
    out = []
    for k, fault in enumerate((0, 0, 1)):
        for name, sig in (('VEH_Rates', {}), ('VEH_Speed', {'Speed': 4.0,
                                                            'FollowerFault': fault}),
                          ('VEH_Accel', {'AccelX': 1.0})):
            r = dec.feed(c.message(name).frame_id, c.encode(name, sig, counter=k), k * 0.02,
                         rx_time=k * 0.02)
            out += [r] if r is not None else []
    assert out[0].values['speed_mps'] == pytest.approx(4.0)
    assert math.isnan(out[1].values['speed_mps']) and out[1].values['ax_mps2'] == 1.0
    with pytest.raises(ConfigError, match="no signal 'QBit'"):
        mapping_from_dict(variant(speed_mps={'message': 'VEH_Speed', 'signal': 'Speed',
                                             'invalid_signal': 'QBit'}))


def test_missing_mapping_file_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match='no such file'):
        load_mapping(tmp_path / 'nope.yaml')
    (tmp_path / 'bad.yaml').write_text('fields: [1, 2\n')
    with pytest.raises(ConfigError, match=r'bad.yaml:2: not valid YAML'):
        load_mapping(tmp_path / 'bad.yaml')


def test_cli_decodes_a_vw_mqb_left_turn_and_the_sign_check_agrees(mqb, tmp_path, capsys):
    """A steady left turn at 36 km/h, 0.2 g: yaw rate positive (sign bit 0, as openpilot)."""
    import can

    from can_bridge_node.logs import write_candump_log
    from road2track.cli import main as cli

    v, ay = 10.0, 0.2 * G0
    r_deg = math.degrees(ay / v)
    frames, t = [], 1000.0
    for k in range(60):
        for name, vals in (('ESP_21', {'ESP_v_Signal': v * 3.6}),
                           ('ESP_02', {'ESP_Querbeschleunigung': 0.2, 'ESP_Gierrate': r_deg,
                                       'ESP_VZ_Gierrate': 0, 'ESP_Laengsbeschl': 0.0})):
            fid, data = mqb_frame(mqb, name, k % 16, vals)
            t += 0.01
            frames.append(can.Message(timestamp=t, arbitration_id=fid, data=data,
                                      is_extended_id=False))
    log = tmp_path / 'left.log'
    write_candump_log(frames, log)
    assert cli(['can', 'decode', str(log), '--mapping', 'mapping_vw_mqb.yaml',
                '--csv', str(tmp_path / 's.csv')]) == 0
    out = capsys.readouterr().out
    assert 'states   59' in out and 'crc_errors       0' in out
    sign = [ln for ln in out.splitlines() if ln.startswith('sign check')][0]
    assert sign.endswith(': OK'), sign


def test_a_field_named_twice_is_refused_with_the_line(tmp_path):
    # PyYAML kept the last entry: every ax was decoded from the lateral signal
    from can_bridge_node.mapping import bundled

    text = bundled('mapping_road2track.yaml').read_text()
    line = '  ay_mps2:            {message: VEH_Accel, signal: AccelY}\n'
    assert line in text
    dup = text.replace(line, line + '  ax_mps2:            {message: VEH_Accel, signal: AccelY}\n')
    f = tmp_path / 'mapping_dup.yaml'
    f.write_text(dup)
    where = text[:text.index(line)].count('\n') + 2
    with pytest.raises(ConfigError, match=rf"mapping_dup.yaml:{where}: duplicate key 'ax_mps2' "
                                          rf"\(first at line {where - 2}\)"):
        load_mapping(f, dbc=str(resolve_dbc('road2track.dbc')))
    f.write_text(text)   # the file without the second entry loads
    assert load_mapping(f, dbc=str(resolve_dbc('road2track.dbc'))).fields['ax_mps2'] is not None


def test_the_mapping_names_a_files_value_as_the_dbc_layer_does():
    from can_bridge_node import mapping
    from road2track_core import file_value
    from road2track_core.can import codec

    assert mapping.file_value is file_value is codec.file_value
