"""``replay A B``: only one run's split files are joined (issue 26 §4); SIGTERM stops cleanly."""

import os
from pathlib import Path
import signal
import subprocess
import sys

import pytest

from recorder_node import replay
from road2track.cli import main
from road2track_core import io as mcap_io

VS = 'road2track_interfaces/msg/VehicleState'
T0 = 1_800_000_000_000_000_000
S = 1_000_000_000
DAY = 86400 * S


def state(i):
    return {'header': {'stamp': {'sec': 1, 'nanosec': i}, 'frame_id': 'base_link'},
            'ax_mps2': 0.1 * i, 'ay_mps2': 0.0, 'az_mps2': 0.0, 'roll_rate_radps': 0.0,
            'pitch_rate_radps': 0.0, 'yaw_rate_radps': 0.0, 'speed_mps': 3.0,
            'steering_angle_rad': 0.0, 'has_pose': False, 'x_m': 0.0, 'y_m': 0.0,
            'heading_rad': 0.0, 'sequence': i}


def recording(path, start_ns, seconds=2.0, run_id=None, step_ns=20_000_000, cut=False):
    """A recording of vehicle states from ``start_ns`` (with the recorder's session record)."""
    with mcap_io.Writer(path) as w:
        if run_id is not None:
            w.add_metadata('road2track.session', {'run_id': run_id, 'participant_id': 'P01'})
        for i in range(int(seconds * S / step_ns) + 1):
            w.write('/vehicle/state', VS, state(i), start_ns + i * step_ns)
    if cut:  # a crash: the end of the file is lost
        data = path.read_bytes()
        path.write_bytes(data[:len(data) - 200])
    return path


def splits(tmp_path, n=3, seconds=2.0, run_id='P01-s1', gap_ns=20_000_000):
    out, t = [], T0
    for k in range(n):
        out.append(recording(tmp_path / f'run_{k:03d}.mcap', t, seconds, run_id))
        t += int(seconds * S) + gap_ns
    return out


def test_one_runs_splits_are_accepted(tmp_path):
    replay.check_splits(splits(tmp_path))
    (tmp_path / 'x').mkdir()
    replay.check_splits(splits(tmp_path / 'x', gap_ns=30 * S, run_id=None))  # a restart


@pytest.mark.parametrize('case, words', [
    ('months', ['does not continue', '214 days after']),
    ('hours', ['does not continue', '5.0 h after']),
    ('order', ['was recorded before', 'recorded order']),
    ('overlap', ['overlaps', 'by 1.5 s']),
    ('run_id', ["run ids 'P02-s1' and 'P01-s1'"]),
])
def test_unrelated_recordings_are_refused(tmp_path, capsys, case, words):
    a = recording(tmp_path / 'a.mcap', T0, run_id='P01-s1')
    start = {'months': T0 + 214 * DAY, 'hours': T0 + 2 * S + 5 * 3600 * S,
             'order': T0 - 100 * S, 'overlap': T0 + S // 2, 'run_id': T0 + 2 * S + S // 50}[case]
    b = recording(tmp_path / 'b.mcap', start, run_id='P02-s1' if case == 'run_id' else 'P01-s1')
    with pytest.raises(replay.ReplayError) as e:
        replay.check_splits([a, b])
    for w in words:
        assert w in str(e.value)
    assert str(a) in str(e.value) and str(b) in str(e.value)
    assert main(['replay', str(a), str(b)]) == 2  # refused before any node starts
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and words[0] in err and 'Traceback' not in err


def test_a_crashed_split_is_timed_from_its_messages(tmp_path):
    a = recording(tmp_path / 'run_000.mcap', T0, run_id='r')
    b = recording(tmp_path / 'run_001.mcap', T0 + 2 * S + S // 50, run_id='r', cut=True)
    assert not mcap_io.is_complete(b)
    first, last = replay.file_span_ns(b)
    assert first == T0 + 2 * S + S // 50 and last > first
    replay.check_splits([a, b])
    late = recording(tmp_path / 'late.mcap', T0 + 3 * DAY, run_id='r', cut=True)
    with pytest.raises(replay.ReplayError, match='3 days after'):
        replay.check_splits([a, late])


@pytest.mark.ros
def test_sigterm_stops_a_replay_with_its_summary_not_a_traceback(tmp_path):
    path = recording(tmp_path / 'long.mcap', T0, seconds=3600.0, step_ns=1800 * S)
    proc = subprocess.Popen([str(Path(sys.executable).parent / 'road2track'), 'replay',
                             str(path), '--delay', '0'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=os.environ)
    try:
        seen = []
        for line in proc.stderr:  # the player is up and playing (its progress lines)
            seen.append(line)
            if line.startswith('[replay]'):
                break
        assert any('playing' in ln for ln in seen), seen
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert 'Traceback' not in err, err
    assert 'stopped by SIGTERM before the end' in err
    assert 'replayed 1 messages' in out and proc.returncode == 0
