"""Bad input never costs data (issue 16): clear refusals, inputs never overwritten, bounded.

One test per class of failure, several inputs each, across ``msdv``, ``plan``, ``report``,
``replay``, ``record --recover`` and ``misc summary`` (the CAN commands have their own tests):

* outputs that would clobber an input are refused before any work (the input's sha256 is
  unchanged, exit 2); outputs in unwritable folders are refused before any work;
* truncated, empty and garbage MCAP files, and bad text files, give one line naming the file
  (exit 2, no traceback);
* option limits (finite, in range, bounded durations, compilable regexes) are checked by the
  parser;
* a 1 GB sparse file costs less than 500 MB (peak RSS of a fresh process per case);
* non-finite results are errors, and JSON output is valid JSON.

Most cases call the CLI's ``main`` in-process (fast); the memory cases run a subprocess each.
"""

import hashlib
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

import numpy as np
import pytest

cli = pytest.importorskip('road2track.cli')

ROOT = Path(__file__).resolve().parents[1]
MB = 1 << 20


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def run(capsys, *argv) -> tuple[int, str, str]:
    """Run ``road2track ARGV`` in-process; return (exit status, stdout, stderr)."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def fill(arg: str, names: dict[str, str]) -> str:
    for key, value in names.items():
        arg = arg.replace(key, value)
    return arg


def assert_clean_refusal(code, err, expect=2, name=None):
    assert code == expect, err
    assert 'Traceback' not in err
    lines = [ln for ln in err.splitlines() if ln.startswith('road2track')]
    assert lines, err
    assert len(err) < 2000, f'error message of {len(err)} characters'
    if name is not None:
        assert str(name) in err, err


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    """A 40 s drive as CSV and MCAP, damaged copies, bad text files and MISC event logs."""
    from road2track_core.io import Writer

    d = tmp_path_factory.mktemp('bad_input')
    t = np.arange(0, 40, 0.02)
    ax, ay, v = 0.5 * np.sin(0.3 * t), np.sin(0.2 * t), 8 + 2 * np.sin(0.05 * t)
    lines = ['t,ax,ay,v,yaw_rate'] + [f'{t[i]:.3f},{ax[i]:.5f},{ay[i]:.5f},{v[i]:.4f},'
                                      f'{ay[i] / v[i]:.5f}' for i in range(len(t))]
    (d / 'rec.csv').write_text('\n'.join(lines) + '\n')
    with Writer(d / 'rec.mcap', chunk_size=32 * 1024) as w:
        for i in range(len(t)):
            ns = int(t[i] * 1e9) + 10**9
            w.write('/vehicle/state', 'road2track_interfaces/msg/VehicleState', {
                'header': {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9}},
                'speed_mps': v[i], 'ax_mps2': ax[i], 'ay_mps2': ay[i],
                'yaw_rate_radps': ay[i] / v[i]}, ns)
    raw = (d / 'rec.mcap').read_bytes()
    rng = np.random.default_rng(16)
    (d / 'cut.mcap').write_bytes(raw[:len(raw) // 2])
    (d / 'head.mcap').write_bytes(raw[:30])
    (d / 'empty.mcap').write_bytes(b'')
    (d / 'garbage.mcap').write_bytes(rng.bytes(5000))
    (d / 'magic_garbage.mcap').write_bytes(b'\x89MCAP0\r\n' + rng.bytes(5000))
    header_len = 8 + 9 + int.from_bytes(raw[9:17], 'little')
    with open(d / 'zeros.mcap', 'wb') as f:  # header, then 50 MB never written (zeros)
        f.write(raw[:header_len])
        f.truncate(50 * MB)
    bad = list(lines)
    bad[51] = bad[51].split(',')[0] + ',1e308,1e308,8,0'
    (d / 'huge_cell.csv').write_text('\n'.join(bad) + '\n')
    bad = list(lines)
    bad[6] = bad[6].split(',')[0] + ',' + '1' * 200_000 + ',0,8,0'
    (d / 'long_field.csv').write_text('\n'.join(bad) + '\n')
    (d / 'latin1.csv').write_bytes('\n'.join(lines[:5]).encode() + b'\n1.0,\xe9,0,8,0\n')
    (d / 'binary.csv').write_bytes(b't,ax,ay\n' + bytes(range(256)) * 10)
    (d / 'afile').write_text('a file, not a folder')
    _event_logs(d)
    return d


def _event_logs(d: Path) -> None:
    from misc_logger_node.output import RunRecorder
    from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta

    ev = d / 'ev'
    ev.mkdir()
    rec = RunRecorder(ev, LoggerSettings())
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


@pytest.fixture
def readonly_dir(tmp_path):
    """A folder no file can be created in, even by root (a read-only tmpfs where possible)."""
    ro = tmp_path / 'ro'
    ro.mkdir()
    if os.geteuid() != 0:
        ro.chmod(0o555)
        yield ro
        ro.chmod(0o755)
        return
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'ro,size=1m', 'road2track-ro', str(ro)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a read-only tmpfs: {r.stderr.decode().strip()}')
    try:
        yield ro
    finally:
        subprocess.run(['umount', str(ro)], check=False)


# --- outputs never clobber inputs ---------------------------------------------------------

CLOBBER = {
    'msdv --series CSV': ('rec.csv', ['msdv', '{rec.csv}', '--series', '{rec.csv}']),
    'msdv --series MCAP': ('rec.mcap', ['msdv', '{rec.mcap}', '--series', '{rec.mcap}']),
    'plan -o REC': ('rec.mcap', ['plan', '{rec.mcap}', '-o', '{rec.mcap}', '--quiet']),
    'plan --csv REF': ('rec.csv', ['plan', '{rec.csv}', '-o', '{out}/p.mcap', '--csv',
                                   '{rec.csv}', '--quiet']),
    'plan --report REF': ('rec.csv', ['plan', '{rec.csv}', '-o', '{out}/p.mcap', '--report',
                                      '{rec.csv}', '--quiet']),
    'plan --figure REF': ('rec.csv', ['plan', '{rec.csv}', '-o', '{out}/p.mcap', '--figure',
                                      '{rec.csv}', '--quiet']),
    'plan --figure link to REF': (
        'rec.csv', ['plan', '{rec.csv}', '-o', '{out}/p.mcap', '--figure', '{link}',
                    '--quiet']),
    'record --recover -o SRC': ('rec.mcap', ['record', '--recover', '{rec.mcap}', '-o',
                                             '{rec.mcap}']),
    'record --recover -o link to SRC': ('rec.mcap', ['record', '--recover', '{rec.mcap}',
                                                     '-o', '{link}']),
    'misc summary --csv LOG': ('ev/good_events.jsonl', [
        'misc', 'summary', '{ev/good_events.jsonl}', '--csv', '{ev/good_events.jsonl}']),
    'report -o REC': ('rec.mcap', ['report', '{rec.mcap}', '-o', '{rec.mcap}']),
}


@pytest.mark.parametrize('case', list(CLOBBER))
def test_an_output_that_is_an_input_is_refused(case, data, tmp_path, capsys):
    victim_name, template = CLOBBER[case]
    work = tmp_path / 'in'
    shutil.copytree(data, work, ignore=shutil.ignore_patterns('zeros.mcap'))
    (tmp_path / 'link').symlink_to(work / victim_name)  # another name of the same file
    names = {f'{{{n}}}': str(work / n) for n in ('rec.csv', 'rec.mcap', 'ev/good_events.jsonl')}
    names.update({'{out}': str(tmp_path / 'out'), '{link}': str(tmp_path / 'link')})
    argv = [fill(a, names) for a in template]
    before = sha(work / victim_name)
    code, _, err = run(capsys, *argv)
    assert_clean_refusal(code, err)
    assert sha(work / victim_name) == before
    assert not (tmp_path / 'out').exists()  # refused before any work: nothing else written


def test_report_never_writes_into_an_input_folder(data, tmp_path, capsys):
    runs = tmp_path / 'study_files'
    runs.mkdir()
    shutil.copy(data / 'rec.mcap', runs / 'a.mcap')
    (runs / 'runs.csv').write_text('my own table\n')  # the name report would write
    before = sha(runs / 'runs.csv')
    # DIR_files -o DIR.html: the report's folder is the input folder
    code, _, err = run(capsys, 'report', runs, '-o', tmp_path / 'study.html')
    assert_clean_refusal(code, err, name='study_files')
    # -o inside the input folder
    code, _, err = run(capsys, 'report', runs, '-o', runs / 'report.html')
    assert_clean_refusal(code, err, name='inside the input folder')
    # the plan CSV where the report writes its tables
    code, _, err = run(capsys, 'report', runs / 'a.mcap', '-o', tmp_path / 'x.html',
                       '--plan', tmp_path / 'x_files' / 'plan.csv')
    assert code == 2 and 'Traceback' not in err
    (tmp_path / 'x_files').mkdir()
    shutil.copy(data / 'rec.csv', tmp_path / 'x_files' / 'plan.csv')
    code, _, err = run(capsys, 'report', runs / 'a.mcap', '-o', tmp_path / 'x.html',
                       '--plan', tmp_path / 'x_files' / 'plan.csv')
    assert_clean_refusal(code, err, name='holds the input')
    assert sha(runs / 'runs.csv') == before
    assert sorted(p.name for p in runs.iterdir()) == ['a.mcap', 'runs.csv']
    assert not (tmp_path / 'study.html').exists() and not (tmp_path / 'x.html').exists()


def test_demo_study_never_overwrites_a_folder_of_other_files(tmp_path, capsys):
    (tmp_path / 'mine').mkdir()
    (tmp_path / 'mine' / 'plan.mcap').write_bytes(b'my plan')
    code, _, err = run(capsys, 'report', '--demo-study', tmp_path / 'mine', '-o',
                       tmp_path / 'r.html')
    assert_clean_refusal(code, err, name='holds other files')
    assert (tmp_path / 'mine' / 'plan.mcap').read_bytes() == b'my plan'


def test_unwritable_outputs_are_refused_before_any_work(data, readonly_dir, capsys):
    cases = [
        ['msdv', data / 'rec.csv', '--series', readonly_dir / 's.csv'],
        ['plan', data / 'rec.csv', '-o', readonly_dir / 'p.mcap', '--quiet'],
        ['plan', data / 'rec.csv', '-o', data / 'afile' / 'p.mcap', '--quiet'],
        ['plan', data / 'rec.csv', '-o', data / 'p.mcap', '--report', readonly_dir / 'r.json',
         '--quiet'],
        ['plan', '--make-urban-reference', readonly_dir / 'u.csv'],
        ['record', '--recover', data / 'cut.mcap', '-o', readonly_dir / 'x.mcap'],
        ['misc', 'summary', data / 'ev', '--csv', readonly_dir / 'study.csv'],
        ['report', data / 'rec.mcap', '-o', readonly_dir / 'r.html'],
    ]
    for argv in cases:
        code, out, err = run(capsys, *argv)
        assert_clean_refusal(code, err)
        assert 'not writable' in err or 'not a folder' in err, err
        assert 'planning' not in err and 'MSDV' not in out  # no work was done
    assert not (data / 'p.mcap').exists()


# --- outputs are written as a set: all or none ---------------------------------------------

def _plan_argv(data, out):
    return ['plan', data / 'rec.csv', '-o', out / 'p.mcap', '--csv', out / 'csv' / 'p.csv',
            '--report', out / 'r.json', '--duration', '15', '--quiet']


def _tree(folder):
    return {str(p.relative_to(folder)): sha(p) for p in sorted(folder.rglob('*'))
            if p.is_file()}


def test_plan_outputs_replace_all_or_none(data, tmp_path, capsys, monkeypatch):
    """A write that fails (the figure, drawn last) replaces none of the earlier run's files."""
    out = tmp_path / 'out'
    code, _, err = run(capsys, *_plan_argv(data, out))
    assert code == 0, err
    before = _tree(out)
    assert set(before) == {'p.mcap', 'csv/p.csv', 'r.json', 'p.png'}
    import mpc_planner_node.pipeline as pipeline  # it draws the figure (fidelity.plot)

    def broken_plot(*args, **kwargs):
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(pipeline, 'plot', broken_plot)
    code, _, err = run(capsys, *_plan_argv(data, out))
    assert_clean_refusal(code, err, name=f'cannot write {out / "p.png"}: the disk is full')
    assert 'no file replaced' in err
    assert _tree(out) == before  # the plan id holds the time: a new plan would differ
    monkeypatch.undo()
    code, _, err = run(capsys, *_plan_argv(data, out))
    assert code == 0, err
    after = _tree(out)
    assert set(after) == set(before) and after['p.mcap'] != before['p.mcap']


def test_plan_csv_folder_turning_read_only_replaces_nothing(data, tmp_path, capsys,
                                                            monkeypatch):
    if os.geteuid() != 0:
        pytest.skip('needs root to remount a tmpfs read-only')
    out = tmp_path / 'out'
    (out / 'csv').mkdir(parents=True)
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=4m', 'road2track-csv',
                        str(out / 'csv')], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs: {r.stderr.decode().strip()}')
    try:
        code, _, err = run(capsys, *_plan_argv(data, out))
        assert code == 0, err
        before = _tree(out)
        import road2track.commands.plan as plan_command  # the name the command calls

        plan_files = plan_command.plan_files

        def plan_then_lose_the_folder(*args, **kwargs):
            result = plan_files(*args, **kwargs)  # checked writable before, read-only now
            subprocess.run(['mount', '-o', 'remount,ro', str(out / 'csv')], check=True)
            return result

        monkeypatch.setattr(plan_command, 'plan_files', plan_then_lose_the_folder)
        code, _, err = run(capsys, *_plan_argv(data, out))
        assert_clean_refusal(code, err, name='Read-only file system')
        assert _tree(out) == before
    finally:
        subprocess.run(['umount', str(out / 'csv')], check=False)


@pytest.fixture(scope='module')
def small_study(tmp_path_factory):
    from road2track_report.study import StudySpec, generate_study

    d = tmp_path_factory.mktemp('small_study')
    generate_study(d, StudySpec(participants=2, duration_s=120.0, vehicle_rate_hz=10.0, seed=4))
    return d


def _report_state(out):
    """(report id of the HTML, report id of summary.json, files of the folder)."""
    import re

    page = (out / 'r.html').read_text(encoding='utf-8')
    assert page.endswith('</html>'), 'a partial HTML'
    html_id = re.search(r'name="road2track-report-id" content="([^"]+)"', page).group(1)
    summary = json.loads((out / 'r_files' / 'summary.json').read_text())
    return html_id, summary['report_id'], sorted(p.name for p in (out / 'r_files').iterdir())


def test_report_is_replaced_whole_or_not_at_all(small_study, tmp_path, capsys, monkeypatch):
    out = tmp_path / 'out'
    argv = ['report', small_study, '-o', out / 'r.html']
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    before = _tree(out)
    html_id, summary_id, names = _report_state(out)
    assert html_id == summary_id and 'summary.json' in names and len(names) > 20
    import road2track_report.figures as figs

    png_bytes, calls = figs.png_bytes, []

    def third_figure_fails(fig, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(28, 'No space left on device')
        return png_bytes(fig, *args, **kwargs)

    monkeypatch.setattr(figs, 'png_bytes', third_figure_fails)
    code, _, err = run(capsys, *argv)
    assert_clean_refusal(code, err, name='No space left on device')
    assert len(calls) == 3
    assert _tree(out) == before
    assert sorted(p.name for p in out.iterdir()) == ['r.html', 'r_files']  # no temporaries


_WRITER = """
import os, random, signal, sys
from pathlib import Path
from road2track_core.io import files

out, tag, kill_at, seed = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
calls = []
def die_at(name):
    calls.append(name)
    if len(calls) == kill_at:
        os.kill(os.getpid(), signal.SIGKILL)
for fn in ('replace', 'rename'):  # kill -9 right before the k-th rename of the commit
    real = getattr(os, fn)
    setattr(os, fn, lambda a, b, _real=real, _fn=fn: (die_at(_fn), _real(a, b))[1])
real_exchange = files.exchange_paths
files.exchange_paths = lambda a, b: (die_at('exchange'), real_exchange(a, b))[1]
rng = random.Random(seed)
with files.OutputSet() as outs:  # as build_report writes: the folder, then HTML and PDF
    folder = outs.folder(out / 'r_files')
    for i in range(30):
        (folder / f't{i}.csv').write_text(f'{tag} {i}\\n' * rng.randint(1, 5000))
    (folder / 'summary.json').write_text(tag)
    outs.file(out / 'r.html').write_text(f'<html>{tag}</html>')
    outs.file(out / 'r.pdf').write_text(f'%PDF {tag}')
print(len(calls))
"""


def _set_state(out):
    """The tag of each part of a report written by _WRITER, checking each part is whole."""
    names = sorted(p.name for p in (out / 'r_files').iterdir())
    assert names == sorted([f't{i}.csv' for i in range(30)] + ['summary.json'])
    tag = (out / 'r_files' / 'summary.json').read_text()
    for i in range(30):
        lines = set((out / 'r_files' / f't{i}.csv').read_text().splitlines())
        assert lines == {f'{tag} {i}'}, 'a table of another run, or half a table'
    html = (out / 'r.html').read_text()
    assert html.startswith('<html>') and html.endswith('</html>')
    return tag, html[6:-7], (out / 'r.pdf').read_text()[5:]


def test_a_set_killed_at_any_point_is_the_old_or_the_new_one(tmp_path):
    """kill -9 (real, in a subprocess) while a report set is written or renamed into place."""
    import random
    import signal
    import time

    out = tmp_path / 'out'
    out.mkdir()

    def write(tag, kill_at=0, seed=0, kill_after_s=None):
        proc = subprocess.Popen([sys.executable, '-c', _WRITER, str(out), tag, str(kill_at),
                                 str(seed)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        if kill_after_s is not None:
            time.sleep(kill_after_s)
            proc.send_signal(signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
        return proc.returncode, stdout.decode(), stderr.decode()

    code, stdout, err = write('old')
    assert code == 0, err
    renames = int(stdout)  # the commit's renames: the folder (an exchange), HTML, PDF
    assert renames >= 3
    assert _set_state(out) == ('old', 'old', 'old')
    for k in range(1, renames + 1):
        code, _, err = write(f'new{k}', kill_at=k)
        assert code == -signal.SIGKILL, err
        tag, html, pdf = _set_state(out)  # each part whole: the old one or the new one
        assert tag in ('old', f'new{k}') and html in ('old', f'new{k}')
        if k == 1:  # killed before anything was renamed: the old report, all of it
            assert (tag, html, pdf) == ('old', 'old', 'old')
        # Two directory entries cannot be renamed in one step: killed between the folder
        # swap and the HTML rename, the tables are new and the HTML is still the old one.
        code, _, err = write('old')
        assert code == 0, err
    rng = random.Random(16)
    for i in range(6):  # kill at random moments while the files are written
        code, _, err = write(f'rnd{i}', seed=i, kill_after_s=rng.uniform(0.05, 0.6))
        tag, html, pdf = _set_state(out)
        assert {tag, html, pdf} <= {'old', f'rnd{i}'}
        if code == 0:
            assert (tag, html, pdf) == (f'rnd{i}',) * 3
        write('old')
    assert sorted(p.name for p in out.iterdir()) == ['r.html', 'r.pdf', 'r_files']


# --- truncated, empty and garbage files ---------------------------------------------------

MCAP_CASES = ['empty.mcap', 'garbage.mcap', 'magic_garbage.mcap', 'head.mcap', 'zeros.mcap']


@pytest.mark.parametrize('name', MCAP_CASES)
def test_damaged_mcap_is_one_line_naming_the_file(name, data, tmp_path, capsys):
    f = data / name
    for argv in (['msdv', f], ['msdv', f, '--json'],
                 ['plan', f, '-o', tmp_path / 'p.mcap', '--quiet'],
                 ['replay', f, '--list'], ['replay', f, '--delay', '0'],
                 ['record', '--recover', f, '-o', tmp_path / 'r.mcap']):
        code, out, err = run(capsys, *argv)
        if argv[0] == 'record' and name == 'zeros.mcap':  # a header: an empty recording
            assert code == 0 and 'cut short' in out and ': 0 messages on 0 topics' in out
            continue
        assert_clean_refusal(code, err, name=f)
        assert out == ''
    assert not (tmp_path / 'p.mcap').exists()
    code, out, err = run(capsys, 'report', f, '-o', tmp_path / 'r.html')
    assert_clean_refusal(code, err)  # no usable run; the file is listed as unreadable


def test_a_recording_cut_short_is_read_up_to_the_damage(data, tmp_path, capsys):
    """A crashed split (its recorder killed) is read by every reader, with one warning."""
    cut = data / 'cut.mcap'
    code, out, err = run(capsys, 'msdv', cut, '--json')
    assert code == 0 and 'Traceback' not in err
    assert 'ends early' in err and 'record --recover' in err
    doc = json.loads(out)
    assert 10 < doc['duration_s'] < 40  # what came before the damage
    code, _, err = run(capsys, 'plan', cut, '-o', tmp_path / 'p.mcap', '--quiet',
                       '--no-figure')
    assert code == 0 and 'Traceback' not in err, err
    warnings = [ln for ln in err.splitlines() if ln.startswith('warning: ')]
    assert len(warnings) == 1 and str(cut) in warnings[0] and 'record --recover' in warnings[0]
    from road2track_core.io import load_plan

    assert 10 < load_plan(tmp_path / 'p.mcap').duration_s < 60
    code, out, err = run(capsys, 'record', '--recover', cut, '-o', tmp_path / 'fixed.mcap')
    assert code == 0 and 'cut short' in out
    code, out, err = run(capsys, 'msdv', tmp_path / 'fixed.mcap', '--json')
    assert code == 0 and err == ''
    assert json.loads(out)['duration_s'] == pytest.approx(doc['duration_s'], abs=0.05)


@pytest.mark.parametrize('name, message', [
    ('latin1.csv', 'line 6, byte 5: not UTF-8'),
    ('long_field.csv', 'line 7'),
    ('binary.csv', 'NUL'),
])
def test_bad_text_files_name_file_and_line(name, message, data, tmp_path, capsys):
    for argv in (['msdv', data / name], ['plan', data / name, '-o', tmp_path / 'p.mcap',
                                         '--quiet']):
        code, out, err = run(capsys, *argv)
        assert_clean_refusal(code, err, name=data / name)
        if argv[0] == 'msdv' or name != 'long_field.csv':
            assert message in err
    assert not (tmp_path / 'p.mcap').exists()


BAD_EVENTS = {
    'not an object': (lambda g: ['[1, 2]'] + g[1:], 'line 1: expected a JSON object'),
    'rating time text': (
        lambda g: g + ['{"kind": "rating", "run_time_s": "x", "value": 3}'], 'rating time'),
    'rating value list': (
        lambda g: g + ['{"kind": "rating", "run_time_s": 5, "value": [3]}'], 'MISC rating'),
    'rating without fields': (lambda g: g + ['{"kind": "rating"}'], 'no field'),
    'session not an object': (
        lambda g: ['{"kind": "start", "session": 5}'] + g[1:], 'session object'),
    'session empty': (lambda g: ['{"kind": "start", "session": {}}'] + g[1:], 'no field'),
    'NaN time': (lambda g: g[:2] + ['{"kind": "prompt", "run_time_s": NaN}'] + g[2:],
                 'NaN is not a number'),
    'infinite time': (lambda g: g + ['{"kind": "rating", "run_time_s": 1e999, "value": 3}'],
                      'finite run time'),
    'ndrt count text': (lambda g: g + ['{"kind": "ndrt", "count": "x", "run_time_s": 3}'],
                        'ndrt event'),
    'torn line in the middle': (lambda g: g[:2] + ['{"kind": "rat'] + g[2:], 'is not JSON'),
}


@pytest.mark.parametrize('case', list(BAD_EVENTS))
def test_malformed_misc_event_lines(case, data, tmp_path, capsys):
    make, message = BAD_EVENTS[case]
    good = (data / 'ev' / 'good_events.jsonl').read_text().splitlines()
    log = tmp_path / 'bad_events.jsonl'
    log.write_text('\n'.join(make(good)) + '\n')
    code, _, err = run(capsys, 'misc', 'summary', log)
    assert_clean_refusal(code, err, expect=1, name=log)
    assert message in err
    assert 'line ' in err


def test_misc_event_log_that_is_not_text(tmp_path, capsys):
    log = tmp_path / 'x_events.jsonl'
    log.write_bytes(b'\xe9\xe9\n')
    code, _, err = run(capsys, 'misc', 'summary', log)
    assert_clean_refusal(code, err, expect=1, name='not UTF-8')


# --- option limits ------------------------------------------------------------------------

OPTION_CASES = [
    ['msdv', '{csv}', '--fs', '1e8'],
    ['msdv', '{csv}', '--fs', 'nan'],
    ['msdv', '{csv}', '--fs', '-5'],
    ['msdv', '{csv}', '--max-gap', 'inf'],
    ['msdv', '{csv}', '-k', 'x=nan'],
    ['plan', '{csv}', '-o', '{tmp}/p.mcap', '--duration', '-1'],
    ['plan', '{csv}', '-o', '{tmp}/p.mcap', '--duration', 'inf'],
    ['plan', '{csv}', '-o', '{tmp}/p.mcap', '--duration', 'nan'],
    ['plan', '--make-urban-reference', '{tmp}/u.csv', '--urban-duration', '1e8'],
    ['plan', '--make-urban-reference', '{tmp}/u.csv', '--urban-duration', 'nan'],
    ['plan', '--make-urban-reference', '{tmp}/u.csv', '--urban-seed', '-1'],
    ['report', '{mcap}', '-o', '{tmp}/r.html', '--fs', 'nan'],
    ['report', '{mcap}', '-o', '{tmp}/r.html', '--event-duration', '1e300'],
    ['report', '{mcap}', '-o', '{tmp}/r.html', '--jobs', '-1'],
    ['replay', '{mcap}', '--rate', '-1'],
    ['replay', '{mcap}', '--rate', 'nan'],
    ['replay', '{mcap}', '--rate', '1e-300'],
    ['replay', '{mcap}', '--delay', 'inf'],
    ['replay', '{mcap}', '-x', 're:('],
    ['replay', '{mcap}', '--topics', 're:[a-'],
    ['record', '--duration', '-1'],
    ['record', '--duration', 'nan'],
    ['record', '--chunk-interval', 'inf'],
    ['record', '--split-size', 'nan'],
    ['record', '--session-number', '-1'],
    ['record', '-x', 're:('],
    ['record', 're:*'],
]


@pytest.mark.parametrize('argv', OPTION_CASES, ids=' '.join)
def test_option_limits_are_checked_before_work(argv, data, tmp_path, capsys):
    names = {'{csv}': str(data / 'rec.csv'), '{mcap}': str(data / 'rec.mcap'),
             '{tmp}': str(tmp_path)}
    args = [fill(a, names) for a in argv]
    code, out, err = run(capsys, *args)
    assert_clean_refusal(code, err)
    assert 'expected' in err or 'not a regular expression' in err or 'sample rate' in err
    assert out == '' and list(tmp_path.iterdir()) == []


# --- non-finite results, valid JSON -------------------------------------------------------

def test_msdv_overflow_is_an_error_naming_the_sample(data, capsys):
    for extra in ([], ['--json']):
        code, out, err = run(capsys, 'msdv', data / 'huge_cell.csv', *extra)
        assert_clean_refusal(code, err, name='x = 1e+308 at t = 1')
        assert out == ''


def strict_json(text: str):
    """``json.loads`` that fails on NaN/Infinity (not JSON)."""
    def no_constants(word):
        raise AssertionError(f'{word} in JSON output')

    return json.loads(text, parse_constant=no_constants)


def test_msdv_json_is_strict_json(data, capsys):
    code, out, _ = run(capsys, 'msdv', data / 'rec.mcap', '--json')
    assert code == 0
    doc = strict_json(out)
    assert set(doc['axes']) >= {'x', 'y'} and doc['msdv_total'] > 0


def test_plan_output_checks_and_json_helpers():
    from mpc_planner_node.pipeline import _json_safe

    safe = _json_safe({'a': float('nan'), 'b': [1.0, float('inf')], 'c': np.float64(2.5),
                       'd': np.array([np.nan, 1.0])})
    assert json.dumps(safe, allow_nan=False) == (
        '{"a": null, "b": [1.0, null], "c": 2.5, "d": [null, 1.0]}')


# --- bounded memory -----------------------------------------------------------------------

_MEASURE = """
import resource, subprocess, sys
r = subprocess.run(sys.argv[1:], capture_output=True, text=True, errors='replace')
peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
sys.stdout.write(f'{r.returncode}\\n{peak_kb}\\n' + r.stderr)
"""


@pytest.fixture(scope='module')
def sparse(tmp_path_factory):
    """1 GB sparse files: zeros as CSV, as events log, and an MCAP header followed by zeros."""
    d = tmp_path_factory.mktemp('sparse')
    for name in ('zeros.csv', 'zeros.mcap', 'zeros_events.jsonl'):
        with open(d / name, 'wb') as f:
            f.truncate(1 << 30)
    with open(d / 'zeros_400mb.csv', 'wb') as f:  # below the size limit: read line by line
        f.truncate(400 << 20)
    hdr = d / 'header_then_zeros.mcap'
    from road2track_core.io import Writer

    with Writer(d / 'tiny.mcap') as w:
        w.add_metadata('x', {'a': 'b'})
    raw = (d / 'tiny.mcap').read_bytes()
    with open(hdr, 'wb') as f:
        f.write(raw[:8 + 9 + int.from_bytes(raw[9:17], 'little')])
        f.truncate(1 << 30)
    return d


SPARSE_CASES = [
    (['msdv', 'zeros.csv'], 2), (['msdv', 'zeros.mcap'], 2), (['msdv', 'zeros_400mb.csv'], 2),
    (['plan', 'zeros_400mb.csv', '-o', 'p.mcap', '--quiet'], 2),
    (['msdv', 'header_then_zeros.mcap'], 2),
    (['plan', 'zeros.csv', '-o', 'p.mcap', '--quiet'], 2),
    (['plan', 'header_then_zeros.mcap', '-o', 'p.mcap', '--quiet'], 2),
    (['misc', 'summary', 'zeros_events.jsonl'], 1),
    (['record', '--recover', 'header_then_zeros.mcap', '-o', 'r.mcap'], 0),
    (['replay', 'header_then_zeros.mcap', '--list'], 2),
    (['report', 'header_then_zeros.mcap', '-o', 'out/r.html'], 2),
]


@pytest.mark.parametrize('argv, expect', SPARSE_CASES, ids=[' '.join(c[0]) for c in
                                                            SPARSE_CASES])
def test_1gb_sparse_file_costs_under_500mb(argv, expect, sparse, tmp_path):
    cmd = [sys.executable, '-c', _MEASURE, sys.executable, '-m', 'road2track.cli'] + [
        str(sparse / a) if (sparse / a).exists() else
        (str(tmp_path / a) if a.endswith(('.mcap', '.html')) else a) for a in argv]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    code, peak_kb, err = r.stdout.split('\n', 2)
    assert int(code) == expect, err
    assert 'Traceback' not in err
    assert len(err) < 2000
    assert int(peak_kb) * 1024 < 500 * MB, f'peak RSS {int(peak_kb) / 1024:.0f} MB'


def test_total_solver_failure_writes_no_plan(tmp_path):
    """write_outputs refuses a plan whose every MPC step failed, and leaves the files alone."""
    import copy

    from mpc_planner_node.pipeline import PlanFailedError, plan_urban, write_outputs

    out = plan_urban(15.0, seed=3)
    plan = tmp_path / 'plan.mcap'
    written = write_outputs(out, plan, csv_path=tmp_path / 'plan.csv',
                            report_path=tmp_path / 'report.json')
    assert written == [plan, tmp_path / 'plan.csv', tmp_path / 'report.json']
    strict_json((tmp_path / 'report.json').read_text())
    before = {p.name: sha(p) for p in tmp_path.iterdir()}
    failed = copy.copy(out)
    failed.report = copy.deepcopy(out.report)
    steps = failed.report['solver']['mpc_steps']
    assert steps > 100
    failed.report['solver']['failed_steps'] = steps
    with pytest.raises(PlanFailedError, match=f'failed at all {steps} MPC steps'):
        write_outputs(failed, plan, csv_path=tmp_path / 'plan.csv')
    assert {p.name: sha(p) for p in tmp_path.iterdir()} == before  # no temp files left either
    failed.report['solver']['failed_steps'] = steps - 1  # one good step: still a plan
    write_outputs(failed, tmp_path / 'plan2.mcap')
    assert (tmp_path / 'plan2.mcap').stat().st_size > 0


def test_implausible_reference_is_refused_before_planning(data, tmp_path, capsys):
    code, out, err = run(capsys, 'plan', data / 'huge_cell.csv', '-o', tmp_path / 'p.mcap',
                         '--quiet')
    assert_clean_refusal(code, err, name='ax_mps2 = 1e+308 at t = 1.000 s')
    assert not (tmp_path / 'p.mcap').exists()


def test_replay_pacer_never_sleeps_longer_than_a_minute():
    """A wild time stamp (or the slowest rate) cannot overflow the sleep (was OverflowError)."""
    from recorder_node.replay import MAX_SLEEP_S, Pacer

    now = [0.0]
    sleeps = []

    def sleep(s):
        sleeps.append(s)
        now[0] += s
        if len(sleeps) == 5:
            pacer.stop()

    pacer = Pacer(rate=1e-3, clock=lambda: now[0], sleep=sleep)
    assert pacer.wait(0) == 0.0
    assert pacer.wait(2**63 - 1) == -1.0  # stopped while waiting, in bounded steps
    assert sleeps == [MAX_SLEEP_S] * 5


def test_record_never_overwrites_an_existing_recording(data, tmp_path, capsys):
    old = tmp_path / 'run.mcap'
    shutil.copy(data / 'rec.mcap', old)
    before = sha(old)
    code, _, err = run(capsys, 'record', '-o', old, '--duration', '1')
    assert_clean_refusal(code, err, name='never overwritten')
    assert sha(old) == before
