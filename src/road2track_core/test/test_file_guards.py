"""road2track_core.io.files (output guards, atomic writes, bounded lines) and the MCAP reader."""

import os
from pathlib import Path
import subprocess
import sys

import pytest

from road2track_core.io import (
    McapReadError,
    Writer,
    check_mcap,
    files,
    iter_records,
    read_messages,
    read_metadata,
    recover,
    topic_types,
)

STATE = 'road2track_interfaces/msg/VehicleState'


def _recording(path, n=400, chunk_size=4096):
    with Writer(path, chunk_size=chunk_size,
                        metadata={'road2track.session': {'participant_id': 'P01'}}) as w:
        for i in range(n):
            ns = 10**9 + i * 20_000_000
            w.write('/vehicle/state', STATE, {
                'header': {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9}},
                'ax_mps2': 0.01 * i}, ns)
    return path


# --- outputs --------------------------------------------------------------------------------

def test_an_output_that_is_an_input_under_any_name_is_refused(tmp_path):
    src = tmp_path / 'in.csv'
    src.write_text('t,ax\n')
    os.link(src, tmp_path / 'hard.csv')
    (tmp_path / 'soft.csv').symlink_to(src)
    for name in ('in.csv', 'hard.csv', 'soft.csv', './in.csv'):
        with pytest.raises(files.FileCheckError, match='is the input'):
            files.check_outputs([('-o', tmp_path / name)], inputs=[src])
    with pytest.raises(files.FileCheckError, match='also the output of -o'):
        files.check_outputs([('-o', tmp_path / 'a.csv'), ('--csv', tmp_path / 'a.csv')])
    with pytest.raises(files.FileCheckError, match='inside the input folder'):
        files.check_outputs([('-o', tmp_path / 'sub' / 'x.html')],
                            input_folders=[tmp_path])
    with pytest.raises(files.FileCheckError, match='is a folder'):
        files.check_outputs([('-o', tmp_path)])
    with pytest.raises(files.FileCheckError, match='is not a folder'):
        files.check_outputs([('-o', src / 'x.csv')])
    # a new file in a folder that does not exist yet: its nearest existing parent is probed
    out = files.check_outputs([('-o', tmp_path / 'new' / 'deeper' / 'x.csv'), ('--csv', None)],
                              inputs=[src])
    assert out == [tmp_path / 'new' / 'deeper' / 'x.csv']
    assert not (tmp_path / 'new').exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['hard.csv', 'in.csv', 'soft.csv']


def test_an_output_folder_that_holds_an_input_is_refused(tmp_path):
    (tmp_path / 'runs').mkdir()
    run = tmp_path / 'runs' / 'a.mcap'
    run.write_bytes(b'x')
    with pytest.raises(files.FileCheckError, match='holds the input'):
        files.check_output_folder('-o', tmp_path / 'runs', inputs=[run])
    with pytest.raises(files.FileCheckError, match='overlaps the input folder'):
        files.check_output_folder('-o', tmp_path / 'runs', input_folders=[tmp_path / 'runs'])
    with pytest.raises(files.FileCheckError, match='is a file'):
        files.check_output_folder('-o', run)
    assert files.check_output_folder('-o', tmp_path / 'out', inputs=[run]) == tmp_path / 'out'


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    target = tmp_path / 'plan.png'
    target.write_bytes(b'old')
    with pytest.raises(RuntimeError), files.atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == '.png'  # savefig picks the format
        tmp.write_bytes(b'half a fi')
        raise RuntimeError('disk full')
    assert target.read_bytes() == b'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['plan.png']
    files.atomic_write_text(tmp_path / 'sub' / 'x.txt', 'new\n')
    assert (tmp_path / 'sub' / 'x.txt').read_text() == 'new\n'
    assert oct((tmp_path / 'sub' / 'x.txt').stat().st_mode & 0o777) != oct(0o600)


def test_output_set_replaces_all_or_none(tmp_path):
    old = {'plan.mcap': b'old plan', 'plan.csv': b'old csv', 'r.json': b'{}'}
    for name, data in old.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / 'r_files').mkdir()
    (tmp_path / 'r_files' / 'a.csv').write_text('old a\n')
    (tmp_path / 'r_files' / 'gone.csv').write_text('only in the old report\n')

    def state():
        return {str(p.relative_to(tmp_path)): p.read_bytes() for p in tmp_path.rglob('*')
                if p.is_file()}

    before = state()
    for fail_at in range(4):  # an error after 0..3 outputs were written: nothing replaced
        with pytest.raises(OSError, match='disk full'), files.OutputSet() as outs:
            for i, name in enumerate(['plan.mcap', 'plan.csv', 'r.json']):
                if i == fail_at:
                    raise OSError('disk full')
                outs.file(tmp_path / name).write_bytes(b'new ' + name.encode())
            folder = outs.folder(tmp_path / 'r_files')
            (folder / 'a.csv').write_text('new a\n')
            raise OSError('disk full')
        assert state() == before  # the old files, and no temporaries left
    with files.OutputSet() as outs:
        folder = outs.folder(tmp_path / 'r_files')
        assert folder.parent == tmp_path and folder.name.startswith('.r_files.')
        (folder / 'a.csv').write_text('new a\n')
        (folder / 'summary.json').write_text('{}')
        for name in ('plan.mcap', 'plan.csv'):
            tmp = outs.file(tmp_path / name)
            assert tmp.suffix == Path(name).suffix  # savefig / to_csv pick the format by it
            tmp.write_bytes(b'new ' + name.encode())
    assert outs.committed
    assert state() == {'plan.mcap': b'new plan.mcap', 'plan.csv': b'new plan.csv',
                       'r.json': b'{}', 'r_files/a.csv': b'new a\n',
                       'r_files/summary.json': b'{}'}
    assert sorted(p.name for p in tmp_path.iterdir()) == ['plan.csv', 'plan.mcap', 'r.json',
                                                          'r_files']


def test_folders_swap_atomically_and_stale_temporaries_go(tmp_path):
    a, b = tmp_path / 'a', tmp_path / 'b'
    a.mkdir()
    b.mkdir()
    (a / 'x').write_text('a')
    (b / 'y').write_text('b')
    assert files.exchange_paths(a, b)  # ext4, tmpfs, btrfs, xfs support RENAME_EXCHANGE
    assert [p.name for p in a.iterdir()] == ['y'] and [p.name for p in b.iterdir()] == ['x']
    # what a killed writer (a process that no longer runs) left: removed by the next one
    dead = subprocess.run([sys.executable, '-c', 'import os; print(os.getpid())'],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = [tmp_path / f'.r_files.r2t{dead}.abc.tmp', tmp_path / f'.r.html.r2t{dead}.x.tmp.html']
    stale[0].mkdir()
    (stale[0] / 'half.png').write_bytes(b'x')
    stale[1].write_text('<html')
    mine = tmp_path / f'.r.html.r2t{os.getpid()}.y.tmp.html'  # a live writer's: kept
    mine.write_text('<html')
    assert sorted(files.remove_stale_temporaries(tmp_path / 'r_files')) == [stale[0]]
    with files.OutputSet() as outs:
        outs.file(tmp_path / 'r.html').write_text('<html></html>')
    assert not stale[1].exists() and mine.exists()


def test_text_lines_are_bounded_and_name_file_and_line(tmp_path):
    f = tmp_path / 'a.csv'
    f.write_bytes(b'ok\n' + b'x' * 5000 + b'\n')
    with pytest.raises(files.FileCheckError, match=r'a.csv: line 2 is longer than 1.0 kB'):
        list(files.iter_text_lines(f, max_line_bytes=1000))
    f.write_bytes(b'ok\nfine \xff\n')
    with pytest.raises(files.FileCheckError, match=r'line 2, byte 6: not UTF-8'):
        list(files.iter_text_lines(f))
    f.write_bytes(b'\0\0\0')
    with pytest.raises(files.FileCheckError, match='NUL'):
        list(files.iter_text_lines(f))
    f.write_text('a\nb')
    assert list(files.iter_text_lines(f)) == [(1, 'a\n'), (2, 'b')]
    f.write_bytes(b'\xef\xbb\xbft,ax\n\xef\xbb\xbf1,2\n')  # Excel's CSV UTF-8: a BOM first
    assert list(files.iter_text_lines(f)) == [(1, 't,ax\n'), (2, '\ufeff1,2\n')]
    assert files.shorten('y' * 1000, 20) == 'y' * 20 + '... (1000 characters)'


def test_check_input(tmp_path):
    with pytest.raises(FileNotFoundError, match='no such reference file'):
        files.check_input(tmp_path / 'nope', 'reference')
    with pytest.raises(files.FileCheckError, match='is a folder'):
        files.check_input(tmp_path)
    big = tmp_path / 'big'
    with open(big, 'wb') as fh:
        fh.truncate(3_000_000)
    with pytest.raises(files.FileCheckError, match=r'3.0 MB, more than the 1.0 MB'):
        files.check_input(big, max_bytes=1_000_000)


# --- the tolerant MCAP reader -----------------------------------------------------------------

def test_reader_on_a_recording_cut_short(tmp_path):
    full = _recording(tmp_path / 'full.mcap')
    raw = full.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(raw[:len(raw) // 2])
    n_full = sum(1 for _ in read_messages(full))
    assert n_full == 400
    damage = []
    got = list(read_messages(cut, on_damage=damage.append))
    assert 0 < len(got) < n_full and len(damage) == 1
    assert 'cut.mcap ends early' in damage[0] and 'record --recover' in damage[0]
    assert [m.ax_mps2 for _, m, _ in got] == pytest.approx([0.01 * i for i in range(len(got))])
    with pytest.raises(McapReadError, match='cut.mcap: ends early'):
        list(read_messages(cut, on_damage=None))  # strict: a reader needing it whole


def test_readers_open_a_crashed_split_with_a_warning(tmp_path, capfd):
    raw = _recording(tmp_path / 'full.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(raw[:len(raw) * 2 // 3])
    got = list(read_messages(cut))  # the default: read on, one warning line
    assert 0 < len(got) < 400
    err = capfd.readouterr().err
    assert err.count('\n') == 1 and err.startswith('warning: ') and str(cut) in err
    assert 'record --recover' in err
    assert topic_types(cut) == {'/vehicle/state': STATE}
    assert read_metadata(cut) == {'road2track.session': {'participant_id': 'P01'}}


def test_reader_refuses_what_is_not_mcap(tmp_path):
    cases = {'empty.mcap': (b'', 'empty file'),
             'text.mcap': (b't,ax\n0,1\n', 'is not an MCAP file'),
             'zeros.mcap': (bytes(100), 'is not an MCAP file')}
    for name, (data, message) in cases.items():
        (tmp_path / name).write_bytes(data)
        for fn in (lambda p: list(read_messages(p)), topic_types,
                   read_metadata, lambda p: list(iter_records(p))):
            with pytest.raises(McapReadError, match=message):
                fn(tmp_path / name)
    with pytest.raises(FileNotFoundError):
        list(read_messages(tmp_path / 'nope.mcap'))
    with pytest.raises(McapReadError, match='not a file'):
        check_mcap(tmp_path)


def test_reader_stops_at_zeroed_records_and_absurd_lengths(tmp_path):
    raw = _recording(tmp_path / 'full.mcap').read_bytes()
    header_end = 8 + 9 + int.from_bytes(raw[9:17], 'little')
    zeros = tmp_path / 'zeros.mcap'  # a pre-allocated file whose data never reached the disk
    with open(zeros, 'wb') as f:
        f.write(raw[:header_end])
        f.truncate(200 << 20)
    damage = []
    assert list(read_messages(zeros, on_damage=damage.append)) == []
    assert 'opcode 0x00' in damage[0]
    huge = tmp_path / 'huge.mcap'  # a record claiming 1 TB
    huge.write_bytes(raw[:header_end] + b'\x05' + (1 << 40).to_bytes(8, 'little') + b'\x00' * 64)
    with pytest.raises(McapReadError, match='RecordLengthLimitExceeded'):
        list(read_messages(huge, on_damage=None))
    r = recover(zeros, tmp_path / 'fixed.mcap')
    assert r['messages'] == 0 and 'opcode 0x00' in r['stopped_at']


def test_a_message_that_does_not_decode_names_file_and_topic(tmp_path):
    bad = tmp_path / 'bad.mcap'
    with Writer(bad) as w:
        w.write('/vehicle/state', STATE, b'\x00\x01\x00\x00\x01', 10**9)  # 1 byte of CDR
    with pytest.raises(McapReadError,
                       match=r'bad.mcap: topic /vehicle/state: a message at log time 1.000 s '
                             'does not decode'):
        list(read_messages(bad))


# --- a user's files are never touched -----------------------------------------------------

def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob('*')
            if p.is_file()}


def test_an_output_folder_holding_a_users_file_is_refused(tmp_path):
    out = tmp_path / 'run'
    assert files.check_own_folder('-o', out, 'demo') is False  # absent
    out.mkdir()
    assert files.check_own_folder('-o', out, 'demo') is False  # empty
    (out / 'plan.mcap').write_bytes(b'the user\'s plan')
    (out / 'logs').mkdir()
    (out / 'logs' / 'recorder.log').write_text('the user\'s log\n')
    before = _tree(out)
    with pytest.raises(files.FileCheckError,
                       match=r'-o .*run: the folder holds files road2track demo did not write '
                             r'\(logs/recorder.log, plan.mcap\)'):
        files.check_own_folder('-o', out, 'demo')
    assert _tree(out) == before
    with pytest.raises(files.FileCheckError, match='is a file'):
        files.check_own_folder('-o', out / 'plan.mcap', 'demo')


def test_a_folder_the_command_wrote_may_be_replaced_until_a_user_changes_it(tmp_path):
    out = tmp_path / 'r_files'
    out.mkdir()
    (out / 'a.csv').write_text('1\n')
    (out / 'sub').mkdir()
    (out / 'sub' / 'b.png').write_bytes(b'png')
    files.write_manifest(out, 'report')
    assert files.check_own_folder('-o', out, 'report') is True
    with pytest.raises(files.FileCheckError, match='did not write'):  # another command's
        files.check_own_folder('-o', out, 'demo')
    (out / 'a.csv').write_text('2\n')  # edited by the user since
    with pytest.raises(files.FileCheckError, match=r'\(a.csv\)'):
        files.check_own_folder('-o', out, 'report')
    files.write_manifest(out, 'report')
    (out / 'notes.txt').write_text('mine')
    with pytest.raises(files.FileCheckError, match=r'\(notes.txt\)'):
        files.check_own_folder('-o', out, 'report')
    (out / 'notes.txt').unlink()
    (out / 'link').symlink_to(tmp_path)
    with pytest.raises(files.FileCheckError, match=r'\(link\)'):
        files.check_own_folder('-o', out, 'report')


def test_output_set_folder_keeps_a_users_file_and_replaces_its_own(tmp_path):
    target = tmp_path / 'x_files'
    with files.OutputSet() as outs:
        (outs.folder(target, command='report') / 'a.csv').write_text('first\n')
    assert (target / files.MANIFEST).is_file()
    with files.OutputSet() as outs:  # the command's own folder: replaced as a whole
        (outs.folder(target, command='report') / 'b.csv').write_text('second\n')
    assert sorted(p.name for p in target.iterdir()) == [files.MANIFEST, 'b.csv']
    (target / 'notes.txt').write_text('the user\'s notes\n')
    with pytest.raises(files.FileCheckError, match='notes.txt'), files.OutputSet() as outs:
        outs.folder(target, command='report')
    # a file added while the command ran is found at the commit: nothing replaced
    (target / 'notes.txt').unlink()
    with pytest.raises(files.FileCheckError, match='late.txt'), files.OutputSet() as outs:
        (outs.folder(target, command='report') / 'c.csv').write_text('third\n')
        (target / 'late.txt').write_text('added meanwhile\n')
    assert sorted(p.name for p in target.iterdir()) == [files.MANIFEST, 'b.csv', 'late.txt']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['x_files']  # no temporaries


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


def test_atomic_write_on_a_full_disk_is_one_error_and_leaves_nothing(tiny_disk):
    (tiny_disk / 'old.csv').write_text('old\n')
    with pytest.raises(files.WriteError, match=r'cannot write .*big.csv: the disk is full'):
        files.atomic_write_text(tiny_disk / 'big.csv', 'x' * 200_000)
    with pytest.raises(files.WriteError, match='old.csv: the disk is full') as e:
        files.atomic_write_text(tiny_disk / 'old.csv', 'y' * 200_000)
    assert isinstance(e.value, OSError) and e.value.errno == 28
    assert sorted(p.name for p in tiny_disk.iterdir()) == ['old.csv']
    assert (tiny_disk / 'old.csv').read_text() == 'old\n'
