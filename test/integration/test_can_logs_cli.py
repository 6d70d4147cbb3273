"""CAN logs and ``road2track can decode``: offline decode equals the live decode.

The logs are the simulated vehicle's frames (``vehicle_sim_node``), so this test of the
bridge's decoder lives here, across packages.
"""

import csv
import math

import can
import pytest

from can_bridge_node.decoder import BusDecoder
from can_bridge_node.errors import ConfigError
from can_bridge_node.logs import decode_frames, read_log, write_candump_log
from can_bridge_node.mapping import load_mapping
from road2track.cli import main as cli
from road2track_core.can.codec import suite_codec
from road2track_core.testing import circle_plan
from vehicle_sim_node.sim import SimSettings, VehicleSim

C = suite_codec()


def drive_log(seconds=6.0, corrupt_every=0):
    """Frames of the simulated vehicle on a circle (fed the plan directly), with time stamps."""
    plan = circle_plan(n=300, v_mps=3.0)
    sim = VehicleSim(SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0])))
    k = 0
    for i in range(len(plan)):
        for name, sig in (('R2T_PathPos', {'PointIndex': i, 'PosX': plan.x_m[i],
                                           'PosY': plan.y_m[i]}),
                          ('R2T_PathVel', {'PointIndex': i, 'Speed': 3.0,
                                           'Heading': math.remainder(plan.psi_rad[i],
                                                                     2 * math.pi)})):
            sim.on_frame(C.message(name).frame_id, C.encode(name, sig, counter=i))
    frames = []
    for step in range(int(seconds * 50)):
        if step % 3 == 0:
            sim.on_frame(0x200, C.encode('R2T_Command', {'EngageRequest': 1}, counter=step // 3))
        sim.step()
        for fid, data in sim.frames():
            k += 1
            if corrupt_every and k % corrupt_every == 0:
                data = bytes([data[0] ^ 0xFF]) + data[1:]
            frames.append(can.Message(timestamp=1.7e9 + step * 0.02 + 0.0001 * (fid & 3),
                                      arbitration_id=fid, data=data, is_extended_id=False))
    return frames


def test_candump_log_roundtrip_and_offline_decode_equals_live(tmp_path):
    frames = drive_log()
    path = tmp_path / 'drive.log'
    assert write_candump_log(frames, path) == len(frames)
    back = list(read_log(path))
    assert [(m.arbitration_id, bytes(m.data)) for m in back] == \
           [(m.arbitration_id, bytes(m.data)) for m in frames]
    assert back[5].timestamp == pytest.approx(frames[5].timestamp, abs=1e-6)
    mapping = load_mapping('mapping_road2track.yaml')
    offline = decode_frames(back, mapping).states
    live = BusDecoder(mapping)
    got = [s for m in frames for s in [live.feed(m.arbitration_id, m.data, m.timestamp,
                                                  rx_time=m.timestamp)] if s is not None]
    assert len(offline) == len(got) == 299
    assert all(a.values == pytest.approx(b.values, abs=1e-9, nan_ok=True)
               for a, b in zip(offline, got, strict=True))


def test_candump_screen_format_and_python_can_asc_are_read(tmp_path):
    frames = drive_log(1.0)[:40]
    scr = tmp_path / 'screen.txt'
    scr.write_text(''.join(f' ({m.timestamp:.6f})  vcan0  {m.arbitration_id:03X}   [8]  '
                           + ' '.join(f'{b:02X}' for b in m.data) + '\n' for m in frames))
    assert [bytes(m.data) for m in read_log(scr)] == [bytes(m.data) for m in frames]
    asc = tmp_path / 'drive.asc'
    with can.ASCWriter(str(asc)) as w:
        for m in frames:
            w.on_message_received(m)
    assert [bytes(m.data) for m in read_log(asc)] == [bytes(m.data) for m in frames]


def test_bad_log_line_names_file_and_line(tmp_path):
    p = tmp_path / 'bad.log'
    p.write_text('(1.0) can0 300#0011223344556677\nhello world\n')
    with pytest.raises(ConfigError, match=r'bad.log:2: not a candump line'):
        list(read_log(p))
    with pytest.raises(ConfigError, match='no such CAN log'):
        list(read_log(tmp_path / 'none.log'))


def test_cli_decode_writes_csv_and_reports_rejections(tmp_path, capsys):
    path = tmp_path / 'drive.log'
    write_candump_log(drive_log(corrupt_every=97), path)
    out_csv = tmp_path / 'states.csv'
    rc = cli(['can', 'decode', str(path), '--mapping', 'mapping_road2track.yaml',
              '--dbc', 'road2track.dbc', '--csv', str(out_csv)])
    text = capsys.readouterr().out
    assert rc == 0
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) > 250 and rows[0].keys() >= {'stamp_s', 'ax_mps2', 'speed_mps', 'x_m'}
    n_bad = int([ln for ln in text.splitlines() if 'crc_errors' in ln][0].split()[-1])
    assert n_bad == 1200 // 97
    line = [ln for ln in text.splitlines() if ln.startswith('sign check')][0]
    assert line.endswith(': OK') and 'a_y = +1.0' in line
    assert float(rows[-1]['speed_mps']) == pytest.approx(3.0, abs=0.1)


def test_sign_check_catches_a_flipped_yaw_rate(tmp_path, capsys):
    import yaml

    from can_bridge_node.mapping import bundled
    from road2track_core.can.codec import data_path

    doc = yaml.safe_load(bundled('mapping_road2track.yaml').read_text())
    doc['fields']['yaw_rate_radps']['sign'] = -1                 # a wrong mapping
    doc['dbc'] = str(data_path('road2track.dbc'))
    bad = tmp_path / 'flipped.yaml'
    bad.write_text(yaml.safe_dump(doc))
    path = tmp_path / 'drive.log'
    write_candump_log(drive_log(), path)
    assert cli(['can', 'decode', str(path), '--mapping', str(bad)]) == 0
    assert 'WRONG SIGN' in capsys.readouterr().out


def test_cli_decode_bad_mapping_exits_2(tmp_path, capsys):
    p = tmp_path / 'drive.log'
    p.write_text('(1.0) can0 300#0011223344556677\n')
    assert cli(['can', 'decode', str(p), '--mapping', str(tmp_path / 'none.yaml')]) == 2
    assert 'no such file' in capsys.readouterr().err
