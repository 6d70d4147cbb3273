"""The demo's own folder (issue 26): a recorder crash leaves a bag every tool opens, and a rerun
replaces the folder as a whole.

A demo runs on simulated time at real speed; once its recording holds vehicle states the
recorder is killed with SIGKILL. The demo stops with one clear message, and the launcher has
repaired the bag in place: rosbags opens it as it is, with every state that had reached the
disk. The folder carries the demo's manifest, so a second demo into it replaces it (new files,
the same folder name, nothing left beside it).
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent


def _recorder_pid(out: Path) -> int | None:
    """The pid of the recorder node writing below ``out`` (from /proc)."""
    for p in Path('/proc').iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if any(c.endswith(b'recorder_node') for c in cmd) and any(
                str(out).encode() in c for c in cmd):
            return int(p.name)
    return None


def _states(bag_dir: Path) -> int:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag_dir]) as reader:
        return sum(1 for c, _, _ in reader.messages() if c.topic.endswith('vehicle/state'))


def test_a_recorder_killed_mid_demo_leaves_a_readable_bag_and_a_replaceable_folder(tmp_path):
    from road2track_core import io as mcap_io
    from road2track_core.io import bag

    out = tmp_path / 'demo'
    demo = subprocess.Popen([str(BIN / 'road2track'), 'demo', '-o', str(out), '--duration', '60',
                             '--speed', '1'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=os.environ)
    try:
        deadline = time.monotonic() + 240
        pid = None
        while time.monotonic() < deadline and demo.poll() is None:
            files = sorted((out / 'run').glob('*.mcap')) if (out / 'run').is_dir() else []
            if files and files[0].stat().st_size > 200_000:
                pid = _recorder_pid(out)
                if pid is not None:
                    break
            time.sleep(0.5)
        assert pid is not None, 'the demo never recorded'
        os.kill(pid, signal.SIGKILL)
        stdout, stderr = demo.communicate(timeout=240)
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.communicate()
    assert demo.returncode == 1, stderr
    assert 'Traceback' not in stderr
    assert 'recorder exited with status -9; its recording' in stderr, stderr
    assert 'was repaired in place' in stderr, stderr
    (f,) = bag.mcap_files(out / 'run')
    assert mcap_io.is_complete(f)
    kept = _states(out / 'run')  # rosbags opens it as it is: no record --recover
    assert kept > 100
    assert (out / '.road2track-manifest.json').is_file()
    # the failed run is the demo's: a second demo replaces the folder as a whole
    before = {p.name for p in tmp_path.iterdir()}
    r = subprocess.run([str(BIN / 'road2track'), 'demo', '-o', str(out), '--duration', '20',
                        '--speed', '0'], capture_output=True, text=True, timeout=400,
                       env=os.environ)
    assert r.returncode == 0, r.stderr
    assert {p.name for p in tmp_path.iterdir()} == before  # no temporary, no sibling
    assert f'recording (rosbag2 bag):  {out / "run"}' in r.stdout
    # the second run drove (its simulated length varies with the nodes' start-up)
    assert re.search(r'drive: \d+ s simulated', r.stdout) and _states(out / 'run') != kept
    assert not any(p.name.startswith('.') and p.name != '.road2track-manifest.json'
                   for p in out.iterdir())
