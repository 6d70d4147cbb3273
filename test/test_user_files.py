"""A user's files are never touched, and a full disk is one line (issue 26, sections 1, 5, 6).

* user files beside every output: ``demo -o DIR`` and ``report -o X.html`` (its ``X_files/``)
  refuse a folder holding files they did not write, and replace their own earlier output;
  a recorder never overwrites a file; the MISC logger never writes over a run's files;
* a full disk (a 64 kB tmpfs) for every writer: one line naming the file, exit 2, no
  temporary file left, an older file of the same name kept;
* ``demo -o`` naming a file or an unwritable place is one line, before any node starts.
"""

import hashlib
import os
from pathlib import Path
import subprocess

import numpy as np
import pytest

cli = pytest.importorskip('road2track.cli')


def run(capsys, *argv) -> tuple[int, str, str]:
    """Run ``road2track ARGV`` in-process; return (exit status, stdout, stderr)."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def tree(folder: Path) -> dict[str, str]:
    """Every file below ``folder`` with its SHA-256 (hidden files too)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob('*')) if p.is_file()}


def one_line(code: int, err: str, *words: str) -> None:
    assert code == 2, err
    assert 'Traceback' not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    for w in words:
        assert w in err, err


@pytest.fixture
def tiny_disk(tmp_path):
    """A 64 kB tmpfs (root only), unmounted afterwards."""
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    disk = tmp_path / 'disk'
    disk.mkdir()
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(disk)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs: {r.stderr.strip()}')
    try:
        yield disk
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)


def _fill(disk: Path, leave: int = 8 << 10) -> None:
    """Leave at most ``leave`` bytes free on ``disk`` (0: full)."""
    with open(disk / 'filler', 'wb', buffering=0) as f:
        try:
            while os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize > leave:
                f.write(b'\0' * 1024)
        except OSError:  # full
            pass


@pytest.fixture(scope='module')
def drive(tmp_path_factory):
    """A 40 s drive as CSV (the planner's and msdv's format)."""
    d = tmp_path_factory.mktemp('drive')
    t = np.arange(0, 40, 0.02)
    ax, ay, v = 0.5 * np.sin(0.3 * t), np.sin(0.2 * t), 8 + 2 * np.sin(0.05 * t)
    lines = ['t,ax,ay,v,yaw_rate'] + [f'{t[i]:.3f},{ax[i]:.5f},{ay[i]:.5f},{v[i]:.4f},'
                                      f'{ay[i] / v[i]:.5f}' for i in range(len(t))]
    (d / 'rec.csv').write_text('\n'.join(lines) + '\n')
    return d / 'rec.csv'


@pytest.fixture(scope='module')
def study(tmp_path_factory):
    from road2track_report.study import StudySpec, generate_study

    d = tmp_path_factory.mktemp('study')
    generate_study(d, StudySpec(participants=2, duration_s=120.0, vehicle_rate_hz=10.0, seed=4))
    return d


# --- user files beside every output ------------------------------------------------------

def test_demo_refuses_a_folder_holding_the_users_files(tmp_path, capsys):
    out = tmp_path / 'mine'
    (out / 'logs').mkdir(parents=True)
    for name in ('plan.mcap', 'onroad.mcap', 'logs/recorder.log'):
        (out / name).write_text(f'the user\'s {name}\n')
    before = tree(out)
    code, stdout, err = run(capsys, 'demo', '-o', out, '--duration', '20', '--speed', '0')
    one_line(code, err, f'-o {out}', 'did not write', 'plan.mcap', 'logs/recorder.log')
    assert stdout == ''  # refused before any step
    assert tree(out) == before
    # one stray file among an earlier demo's files is enough to refuse
    from road2track_core.io import files

    own = tmp_path / 'earlier'
    (own / 'logs').mkdir(parents=True)
    (own / 'logs' / 'recorder.log').write_text('a demo wrote this\n')
    files.write_manifest(own, 'demo')
    (own / 'notes.txt').write_text('the user\'s notes\n')
    before = tree(own)
    code, _, err = run(capsys, 'demo', '-o', own, '--duration', '20', '--speed', '0')
    one_line(code, err, 'notes.txt')
    assert tree(own) == before


@pytest.mark.parametrize('where', ['file', 'proc', 'file_parent'])
def test_demo_output_that_cannot_be_a_folder_is_one_line(where, tmp_path, capsys):
    f = tmp_path / 'afile'
    f.write_text('a file\n')
    target = {'file': f, 'proc': Path('/proc/x'), 'file_parent': f / 'sub'}[where]
    code, stdout, err = run(capsys, 'demo', '-o', target, '--duration', '20', '--speed', '0')
    one_line(code, err, str(target))
    assert stdout == '' and f.read_text() == 'a file\n'


def test_report_keeps_a_users_file_in_its_folder(study, tmp_path, capsys):
    html = tmp_path / 'X.html'
    folder = tmp_path / 'X_files'
    folder.mkdir()
    (folder / 'notes.txt').write_text('the user\'s notes\n')
    (folder / 'extra.csv').write_text('a,b\n1,2\n')
    before = tree(folder)
    code, _, err = run(capsys, 'report', study, '-o', html)
    one_line(code, err, 'X_files', 'did not write', 'extra.csv', 'notes.txt')
    assert tree(folder) == before and not html.exists()
    # its own folder: replaced as a whole, every time
    html2 = tmp_path / 'Y.html'
    for _ in range(2):
        code, _, err = run(capsys, 'report', study, '-o', html2)
        assert code == 0, err
    names = {p.name for p in (tmp_path / 'Y_files').iterdir()}
    assert 'summary.json' in names and '.road2track-manifest.json' in names
    # ... until the user adds a file to it
    (tmp_path / 'Y_files' / 'mine.txt').write_text('kept\n')
    before = tree(tmp_path / 'Y_files')
    code, _, err = run(capsys, 'report', study, '-o', html2)
    one_line(code, err, 'mine.txt')
    assert tree(tmp_path / 'Y_files') == before


def test_the_recorder_never_overwrites_a_file(tmp_path):
    from recorder_node.errors import ConfigError
    from recorder_node.recorder import RecorderSettings

    for name in ('run.mcap', 'run_000.mcap'):
        (tmp_path / name).write_bytes(b'the user\'s file')
        with pytest.raises(ConfigError, match=f'{name} exists; pick a new file name'):
            RecorderSettings(output=str(tmp_path / 'run.mcap'))
        (tmp_path / name).unlink()
    RecorderSettings(output=str(tmp_path / 'run.mcap'))
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'notes.txt').write_text('mine')
    with pytest.raises(ConfigError, match='exists and is not empty'):
        RecorderSettings(output=str(tmp_path / 'bag'))


def test_the_misc_logger_never_writes_over_a_runs_files(tmp_path):
    from misc_logger_node.errors import OutputError
    from misc_logger_node.output import RunRecorder
    from misc_logger_node.session import LoggerSettings, SessionMeta

    for name in ('r1_summary.json', 'r1_misc.csv'):
        (tmp_path / name).write_text('the user\'s file\n')
        rec = RunRecorder(tmp_path, LoggerSettings())
        with pytest.raises(OutputError, match=f'{name} exists: run id'):
            rec.bind(SessionMeta('P11', 'on-road', 2, 600.0, run_id='r1'))
        assert (tmp_path / name).read_text() == 'the user\'s file\n'
        (tmp_path / name).unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# --- a full disk for every writer --------------------------------------------------------

def _misc_run(folder: Path) -> Path:
    from misc_logger_node.output import RunRecorder
    from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta

    rec = RunRecorder(folder, LoggerSettings())
    rec.bind(SessionMeta('P11', 'on-road', 2, 600.0, run_id='good'))
    clock = FakeClock()
    s = MiscSession(rec.meta, LoggerSettings(), clock, sinks=[rec])
    s.start()
    for k, value in [(0, 1), (1, 3)]:
        while s.run_time() < 60.0 * k + 2.0:
            clock.advance(1.0)
            s.tick()
        s.submit(value, 'keypad')
    rec.close()
    return folder / 'good_events.jsonl'


def test_misc_summary_csv_on_a_full_disk(tmp_path, tiny_disk, capsys):
    log = _misc_run(tmp_path)
    out = tiny_disk / 'study.csv'
    _fill(tiny_disk, leave=0)
    before = tree(tiny_disk)
    code, _, err = run(capsys, 'misc', 'summary', log, '--csv', out)
    one_line(code, err, f'--csv: cannot write {out}: the disk is full')
    assert tree(tiny_disk) == before  # no temporary left


def test_misc_logger_run_files_on_a_full_disk(tmp_path, tiny_disk):
    """The result files of a run are written as a set: none, and no temporary, on ENOSPC."""
    from misc_logger_node.errors import OutputError
    from misc_logger_node.output import rebuild_from_events, write_results

    meta, settings, series, summary = rebuild_from_events(_misc_run(tmp_path))
    _fill(tiny_disk)
    before = sorted(p.name for p in tiny_disk.iterdir())
    big = {'padding': 'x' * (16 << 10)}  # more than the disk has left
    with pytest.raises(OutputError,
                       match=r'cannot write .*good_summary.json .*disk is full; none'):
        write_results(tiny_disk, meta, settings, series, summary, extra=big)
    assert sorted(p.name for p in tiny_disk.iterdir()) == before


def test_msdv_series_on_a_full_disk(drive, tiny_disk, capsys):
    (tiny_disk / 'series.csv').write_text('the old series\n')
    _fill(tiny_disk, leave=0)
    before = tree(tiny_disk)
    code, _, err = run(capsys, 'msdv', drive, '--series', tiny_disk / 'series.csv')
    one_line(code, err, 'series.csv', 'disk is full')
    assert tree(tiny_disk) == before


def test_plan_on_a_full_disk(drive, tiny_disk, capsys):
    _fill(tiny_disk)
    before = tree(tiny_disk)
    code, _, err = run(capsys, 'plan', drive, '-o', tiny_disk / 'p.mcap', '--csv',
                       tiny_disk / 'p.csv', '--quiet', '--duration', '30')
    assert code == 2 and 'Traceback' not in err, err
    assert 'no file replaced' in err
    assert f'cannot write {tiny_disk / "p.mcap"}: the disk is full' in err
    assert tree(tiny_disk) == before


def test_report_on_a_full_disk(study, tiny_disk, capsys):
    _fill(tiny_disk)
    before = tree(tiny_disk)
    code, _, err = run(capsys, 'report', study, '-o', tiny_disk / 'r.html')
    assert code == 2 and 'Traceback' not in err, err
    assert 'No space left' in err or 'disk is full' in err, err
    assert tree(tiny_disk) == before


def test_demo_summary_and_manifest_on_a_full_disk(tiny_disk):
    """write_manifest, the last thing the demo writes, fails cleanly on a full disk."""
    from road2track_core.io import files

    (tiny_disk / 'run').mkdir()
    for i in range(8):
        (tiny_disk / 'run' / f'f{i:02d}.txt').write_text('x')
    _fill(tiny_disk, leave=0)
    before = tree(tiny_disk)
    with pytest.raises(files.WriteError, match='disk is full'):
        files.write_manifest(tiny_disk / 'run', 'demo')
    assert tree(tiny_disk) == before


# --- one line, never a traceback ----------------------------------------------------------

@pytest.mark.parametrize('text, words', [
    ('mpc:\n  x_init: 3.0\n', ['cfg.yaml', 'mpc.x_init', 'expected 8 values', 'got 3.0']),
    ('mpc:\n  x_init: {X: 1}\n', ['cfg.yaml', 'mpc.x_init', 'expected 8 values']),
    ('solver:\n  cache_dir: CACHE\n', ['cfg.yaml', 'solver.cache_dir', 'a file']),
])
def test_planner_config_errors_name_the_file_and_the_key(text, words, drive, tmp_path,
                                                         capsys):
    cfg = tmp_path / 'cfg.yaml'
    cfg.write_text(text.replace('CACHE', str(drive)))
    code, _, err = run(capsys, 'plan', drive, '-o', tmp_path / 'p.mcap', '--config', cfg,
                       '--quiet', '--no-figure')
    one_line(code, err, *words)
    assert str(drive) not in err.split('solver.cache_dir')[0]  # not reported as the reference
    assert not (tmp_path / 'p.mcap').exists()


def test_a_bom_csv_is_read_alike_by_plan_and_msdv(drive, tmp_path, capsys):
    """Excel's "CSV UTF-8" starts with a byte order mark: msdv read it, plan refused it."""
    bom = tmp_path / 'bom.csv'
    bom.write_bytes(b'\xef\xbb\xbf' + drive.read_bytes())
    code, out_bom, err = run(capsys, 'msdv', bom, '--json')
    assert code == 0, err
    code, out, err = run(capsys, 'msdv', drive, '--json')
    assert code == 0 and out == out_bom.replace(str(bom), str(drive))
    code, _, err = run(capsys, 'plan', bom, '-o', tmp_path / 'p.mcap', '--quiet',
                       '--no-figure', '--duration', '15')
    assert code == 0, err
    from road2track_core.io import load_plan

    assert load_plan(tmp_path / 'p.mcap').duration_s > 10


def test_demo_drive_that_is_not_text_is_one_line(tmp_path, capsys):
    bad = tmp_path / 'latin.csv'
    bad.write_bytes(b't,ax,ay\n0.0,0.1,0.2\n0.02,\xe9,0\n')
    code, _, err = run(capsys, 'demo', '--drive', bad, '-o', tmp_path / 'd', '--duration', '20',
                       '--speed', '0')
    one_line(code, err, 'latin.csv', 'line 3', 'not UTF-8')


def test_player_node_without_a_bag_is_one_line(tmp_path):
    import sys

    exe = Path(sys.executable).parent / 'player_node'
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60, env=os.environ)
    assert r.returncode == 2 and 'Traceback' not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and 'bag.path' in r.stderr


def test_can_decode_csv_on_a_full_disk(tmp_path, tiny_disk, capsys):
    pytest.importorskip('opendbc')
    from can_bridge_node.real_cars import car_frames, write_log

    mapping = tmp_path / 'toyota.yaml'
    mapping.write_text(
        'dbc: opendbc:toyota_nodsu_pt_generated.dbc\ntrigger: KINEMATICS\n'
        'messages: {KINEMATICS: {protection: none}, SPEED: {protection: none}}\n'
        'fields:\n'
        '  ax_mps2: {message: KINEMATICS, signal: ACCEL_X}\n'
        '  ay_mps2: {message: KINEMATICS, signal: ACCEL_Y}\n'
        '  yaw_rate_radps: {message: KINEMATICS, signal: YAW_RATE}\n'
        '  speed_mps: {message: SPEED, signal: SPEED}\n')
    log = tmp_path / 'drive.log'
    write_log(car_frames('toyota', seconds=10.0).frames, log)
    out = tiny_disk / 'states.csv'
    out.write_text('the old states\n')
    _fill(tiny_disk, leave=0)
    before = tree(tiny_disk)
    code, _, err = run(capsys, 'can', 'decode', log, '--mapping', mapping, '--csv', out)
    assert code == 2 and 'Traceback' not in err, err
    assert str(out) in err and ('No space left' in err or 'disk is full' in err), err
    assert tree(tiny_disk) == before
