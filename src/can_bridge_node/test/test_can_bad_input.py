"""``road2track can decode`` on bad input (issue 16, the CAN parts): every bad input is a one-line
error naming what is wrong (exit 2), never a traceback, unbounded memory, a silent wrong result
or an overwritten input."""

import hashlib
import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

from can_bridge_node.errors import ConfigError
from can_bridge_node.logs import read_log
from can_bridge_node.mapping import load_mapping
from can_bridge_node.real_cars import car_frames, write_log
from road2track.cli import main as cli

TOYOTA = ('dbc: opendbc:toyota_nodsu_pt_generated.dbc\ntrigger: KINEMATICS\n'
          'messages: {KINEMATICS: {protection: none}, SPEED: {protection: none}}\n'
          'fields:\n'
          '  ax_mps2: {message: KINEMATICS, signal: ACCEL_X}\n'
          '  ay_mps2: {message: KINEMATICS, signal: ACCEL_Y}\n'
          '  yaw_rate_radps: {message: KINEMATICS, signal: YAW_RATE}\n'
          '  speed_mps: {message: SPEED, signal: SPEED}\n')


def sha(path):
    return hashlib.sha256(open(path, 'rb').read()).hexdigest()


def decode(capsys, *args):
    rc = cli(['can', 'decode', *map(str, args)])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture
def toyota(tmp_path):
    m = tmp_path / 'toyota.yaml'
    m.write_text(TOYOTA)
    return m


# -- candump lines ---------------------------------------------------------------------------

@pytest.mark.parametrize('line, what', [
    ('(1.0) can0 024#0102030', 'odd number of hex digits'),
    ('(1.0) can0 024#01020G04', 'is not hex'),
    ('(1.0) can0 024#010203040506070809', '9 data bytes, at most 8'),
    ('(1.0) can0 40000300#0102030405060708', 'carries flag bits'),
    ('(1.0) can0 FFFFFFFF#01', 'carries flag bits'),
    ('(1.0) can0 900#0102030405060708', 'standard CAN id 0x900 is above 0x7FF'),
    ('(1.0) can0 024##', 'without its flags digit'),
    ('(1.0) can0 024#Rx', 'remote frame data'),
    ('(1.0)  can0  024   [3]  01 02 03 04', '[3] but 4 data bytes'),
    ('(1.0) can0 024 0102', 'not a candump line'),
])
def test_bad_candump_lines_are_errors_naming_file_and_line(tmp_path, toyota, capsys, line, what):
    log = tmp_path / 'bad.log'
    log.write_text('(0.5) can0 024#0000000000000000\n' + line + '\n')
    rc, out, err = decode(capsys, log, '--mapping', toyota)
    assert rc == 2 and 'Traceback' not in err
    assert f'{log}:2:' in err and what in err, err
    assert len(err.strip().splitlines()) == 1


def test_standard_and_extended_ids_are_kept_apart(tmp_path, toyota, capsys):
    m = load_mapping(toyota)
    data = m.codec.encode('KINEMATICS', {'ACCEL_X': -2.0, 'ACCEL_Y': -1.0, 'YAW_RATE': -10})
    speed = m.codec.encode('SPEED', {'SPEED': 36.0})
    log = tmp_path / 'ids.log'
    log.write_text(f'(1.00) can0 0B4#{speed.hex()}\n'
                   f'(1.01) can0 00000024#{data.hex()}\n'     # extended 0x24: not KINEMATICS
                   f'(1.02) can0 024#{data.hex()}\n'          # standard 0x24: KINEMATICS
                   f'(1.03) can0 20000040#0000000000000000\n'  # error frame, bus-off class
                   f'(1.04) can0 00000300#{data.hex()}\n')    # extended 0x300, not 0x300
    frames = list(read_log(log))
    assert [(f.arbitration_id, f.is_extended_id, f.is_error_frame) for f in frames] == [
        (0xB4, False, False), (0x24, True, False), (0x24, False, False), (0x40, False, True),
        (0x300, True, False)]
    rc, out, err = decode(capsys, log, '--mapping', toyota)
    assert rc == 0, err
    assert 'states   1 ' in out and 'bus_off          1' in out
    assert 'ignored          2' in out


# -- mapping files ---------------------------------------------------------------------------

@pytest.mark.parametrize('old, new, what', [
    ('trigger: KINEMATICS', 'trigger: [KINEMATICS, SPEED]',
     'trigger: expected a string, got a list of 2 item(s)'),
    ('trigger: KINEMATICS', 'trigger: 36', 'trigger: expected a string, got 36'),
    ('trigger: KINEMATICS', 'trigger: LWI_01', "trigger: 'LWI_01' must be one of"),
    ('dbc: opendbc:toyota_nodsu_pt_generated.dbc', 'dbc: [a, b]', 'dbc: expected a string'),
    ('messages: {KINEMATICS: {protection: none}, SPEED: {protection: none}}',
     'messages: [KINEMATICS, SPEED]', 'messages: expected a non-empty mapping'),
    ('{KINEMATICS: {protection: none}, SPEED', '{KINEMATICS: 5, SPEED',
     'KINEMATICS: expected a mapping {period_s'),
    ('{KINEMATICS: {protection: none}, SPEED', '{KINEMATICS: {protection: [1, 2]}, SPEED',
     'protection: expected a mapping'),
    ('{KINEMATICS: {protection: none}, SPEED', '{KINEMATICS: {period_s: fast}, SPEED',
     'period_s: expected a finite number'),
    ('{message: KINEMATICS, signal: ACCEL_X}', '{message: KINEMATICS, signal: {a: 1}}',
     'has no signal a dict of 1 item(s)'),
    ('{message: KINEMATICS, signal: ACCEL_X}', '{message: KINEMATICS, signal: ACCEL_X, unit: 3}',
     'unit: expected a unit string'),
    ('{message: KINEMATICS, signal: ACCEL_X}',
     '{message: KINEMATICS, signal: ACCEL_X, sign: true}', 'sign: expected 1 or -1'),
    ('{message: KINEMATICS, signal: ACCEL_X}',
     '{message: KINEMATICS, signal: ACCEL_X, plausible: [5, -5]}',
     'expected [lo, hi] with lo < hi'),
    ('{message: KINEMATICS, signal: ACCEL_X}',
     '{message: KINEMATICS, signal: ACCEL_X, enforce_dbc_range: yes please}',
     'enforce_dbc_range: expected true or false'),
    ('  ax_mps2: {message: KINEMATICS, signal: ACCEL_X}', '  ax_mps2: 7', 'expected {message'),
    ('trigger: KINEMATICS', 'trigger: KINEMATICS\nplausibility: {ax_mps2: 15}',
     'plausibility.ax_mps2: expected [lo, hi]'),
])
def test_mapping_yaml_scalars_are_type_checked(tmp_path, capsys, old, new, what):
    assert old in TOYOTA
    bad = tmp_path / 'bad.yaml'
    bad.write_text(TOYOTA.replace(old, new))
    log = tmp_path / 'x.log'
    log.write_text('')
    rc, out, err = decode(capsys, log, '--mapping', bad)
    assert rc == 2 and 'Traceback' not in err
    assert what in err, err
    assert len(err.strip().splitlines()) == 1 and len(err) < 400


BOMB = textwrap.dedent('''\
    a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]
    b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
    c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
    d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
    e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
    f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
    g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
    h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]
    i: &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]
    dbc: *i
    trigger: *i
    messages: {KINEMATICS: {}}
    fields: {}
    ''')


def run_measured(args, tmp_path, timeout=120):
    """Run ``road2track`` in a child; return (exit code, stderr, peak RSS [MB], seconds)."""
    # the child's own peak (VmHWM, its address space since exec): ru_maxrss would also count
    # the parent's RSS at the fork (1.1 GB when this runs late in a long pytest session)
    code = ('import sys\n'
            'from road2track.cli import main\n'
            'try:\n'
            '    rc = main(sys.argv[1:])\n'
            'finally:\n'
            '    hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM:")]\n'
            '    rss = int(hwm[0].split()[1]) / 1024\n'
            f'    open({str(tmp_path / "rss.json")!r}, "w").write(str(rss))\n'
            'sys.exit(rc)\n')
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, '-c', code, *map(str, args)], capture_output=True,
                       text=True, timeout=timeout)
    dt = time.monotonic() - t0
    rss = json.loads((tmp_path / 'rss.json').read_text())
    return p.returncode, p.stderr, rss, dt


def test_yaml_alias_bomb_is_refused_quickly_in_bounded_memory(tmp_path):
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text(BOMB)
    log = tmp_path / 'x.log'
    log.write_text('')
    rc, err, rss, dt = run_measured(['can', 'decode', log, '--mapping', bomb], tmp_path)
    assert rc == 2 and 'Traceback' not in err, err
    assert 'expands to more than' in err and len(err) < 400
    assert rss < 500 and dt < 60
    # the loader itself, in this process
    with pytest.raises(ConfigError, match='refusing to build it'):
        load_mapping(bomb)


def test_yaml_anchors_within_bounds_still_work(tmp_path):
    text = TOYOTA.replace('messages: {KINEMATICS: {protection: none}, SPEED: {protection: none}}',
                          'messages: {KINEMATICS: &p {protection: none, timeout_s: 0.3}, '
                          'SPEED: *p}')
    p = tmp_path / 'anchors.yaml'
    p.write_text(text)
    m = load_mapping(p)
    assert m.messages['SPEED'].timeout_s == 0.3


@pytest.mark.parametrize('role', ['log', 'asc', 'dbc', 'mapping'])
def test_a_1gb_sparse_file_costs_little_memory(tmp_path, toyota, role):
    big = tmp_path / {'log': 'big.log', 'asc': 'big.asc', 'dbc': 'big.dbc',
                      'mapping': 'big.yaml'}[role]
    with open(big, 'wb') as f:
        f.truncate(1 << 30)
    small = tmp_path / 'small.log'
    small.write_text('')
    args = {'log': [big, '--mapping', toyota], 'asc': [big, '--mapping', toyota],
            'dbc': [small, '--mapping', toyota, '--dbc', big],
            'mapping': [small, '--mapping', big]}[role]
    rc, err, rss, dt = run_measured(['can', 'decode', *args], tmp_path)
    assert rc == 2 and 'Traceback' not in err, err
    assert rss < 500, f'{rss:.0f} MB'
    assert len(err) < 400 and str(big) in err
    assert ('too large' in err or 'longer than 4096' in err or 'NUL' in err), err


# -- truncated BLF ---------------------------------------------------------------------------

def test_truncated_blf_is_an_error_and_allow_truncated_decodes_what_is_there(tmp_path, toyota,
                                                                           capsys):
    log = car_frames('toyota', seconds=10.0)
    blf = tmp_path / 'drive.blf'
    write_log(log.frames, blf)
    rc, out, err = decode(capsys, blf, '--mapping', toyota)
    assert rc == 0 and 'states   500 ' in out
    cut = tmp_path / 'cut.blf'
    raw = blf.read_bytes()
    cut.write_bytes(raw[:len(raw) // 2])
    rc, out, err = decode(capsys, cut, '--mapping', toyota, '--csv', tmp_path / 'cut.csv')
    assert rc == 2 and 'counts 1500 objects, but only' in err and '--allow-truncated' in err
    assert not (tmp_path / 'cut.csv').exists()
    rc, out, err = decode(capsys, cut, '--mapping', toyota, '--allow-truncated')
    assert rc == 0 and err.startswith('warning:') and 'counts 1500 objects' in err
    n = int(out.split('states')[1].split()[0])
    assert 0 < n < 500
    garbage = tmp_path / 'garbage.blf'
    garbage.write_bytes(b'LOGG' + os.urandom(300))
    rc, out, err = decode(capsys, garbage, '--mapping', toyota)
    assert rc == 2 and 'Traceback' not in err and str(garbage) in err


# -- outputs never clobber inputs ------------------------------------------------------------

def test_csv_output_never_overwrites_an_input(tmp_path, toyota, capsys):
    log = car_frames('toyota', seconds=2.0)
    path = tmp_path / 'drive.log'
    write_log(log.frames, path)
    dbc = tmp_path / 'toyota.dbc'
    dbc.write_text(__import__('opendbc').get_generated_dbcs()['toyota_nodsu_pt_generated'])
    link = tmp_path / 'link.log'
    os.link(path, link)
    before = {p: sha(p) for p in (path, toyota, dbc)}
    for out, what in ((path, 'the log'), (link, 'the log'), (toyota, 'the mapping'),
                      (dbc, 'the DBC')):
        rc, _, err = decode(capsys, path, '--mapping', toyota, '--dbc', dbc, '--csv', out)
        assert rc == 2 and f'is {what}; refusing to overwrite an input' in err, err
    rc, _, err = decode(capsys, path, '--mapping', toyota, '--csv', tmp_path)
    assert rc == 2 and 'is a folder' in err
    rc, _, err = decode(capsys, path, '--mapping', toyota, '--csv', tmp_path / 'no' / 'x.csv')
    assert rc == 2 and 'does not exist' in err
    assert {p: sha(p) for p in (path, toyota, dbc)} == before
    # a good output: written through a temporary file that does not stay behind
    rc, out, err = decode(capsys, path, '--mapping', toyota, '--csv', tmp_path / 'out.csv')
    assert rc == 0 and 'wrote 100 rows' in out
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith('.')) == []
