"""CI: a recorded bag replayed onto vcan0; the bridge's vehicle state equals the bag's.

The bag is recorded here, natively, from the real nodes on the default (remote) bus: the
simulated vehicle sends its 50 Hz bus, ``can_bridge_node`` decodes it into ``vehicle/state``
and publishes every frame on ``can/rx``, ``recorder_node`` writes both. Then
``vcan_replay_scenario.py`` replays the bag's ``can/rx`` frames onto ``vcan0`` with
``recorder_node.replay`` (natively where vcan0 exists, else in the ``shared/tools/vcanvm``
guest) and decodes them with the bridge's decoder; every decoded state must equal the
recorded ``vehicle/state`` it came from, field by field.
"""

import json
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import warnings

import pytest

from road2track_core import io as mcap_io

pytestmark = [pytest.mark.vcan, pytest.mark.ros, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SCENARIO = HERE / 'vcan_replay_scenario.py'
BIN = Path(sys.executable).parent
FIELDS = ('ax_mps2', 'ay_mps2', 'az_mps2', 'roll_rate_radps', 'pitch_rate_radps',
          'yaw_rate_radps', 'speed_mps', 'steering_angle_rad', 'x_m', 'y_m', 'heading_rad')


def _run(cmd, timeout, env=None):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=env or dict(os.environ))


def _where():
    """Return (command prefix, env, description) for running the scenario with vcan0."""
    if shutil.which('ip') and _run(['ip', 'link', 'show', 'vcan0'], 10).returncode == 0:
        _run(['ip', 'link', 'set', 'vcan0', 'up'], 10)
        return [], dict(os.environ), 'native vcan0'
    if shutil.which('ip') and _run(['ip', 'link', 'add', 'dev', 'vcan0', 'type', 'vcan'],
                                   10).returncode == 0:
        _run(['ip', 'link', 'set', 'vcan0', 'up'], 10)
        return [], dict(os.environ), 'native vcan0'
    vm = os.environ.get('ROAD2TRACK_VCANVM',
                        str(REPO.parent / 'shared' / 'tools' / 'vcanvm' / 'run-in-vcan-vm.sh'))
    env = dict(os.environ)
    if not env.get('VCANVM_KROOT') and Path('/var/cache/road2track/vcan-kernel').is_dir():
        env['VCANVM_KROOT'] = '/var/cache/road2track/vcan-kernel'
    missing = [c for c in ('qemu-system-x86_64', 'busybox') if not shutil.which(c)]
    if not os.access(vm, os.X_OK) or missing:
        msg = (f'!!! vcan replay test SKIPPED: no vcan0 and no usable vcanvm harness ({vm}, '
               f'missing {missing}); the replay onto SocketCAN is NOT tested !!!')
        warnings.warn(msg, stacklevel=1)
        pytest.skip(msg)
    return [vm, '-t', '240', '-C', str(REPO), '--'], env, 'vcanvm guest'


def _stop(proc, sig=signal.SIGINT):
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def test_replayed_frames_decode_to_the_recorded_vehicle_state(bus_bag):
    bag = bus_bag
    recorded = [[getattr(m, k) for k in FIELDS]
                for _, m, _ in mcap_io.read_messages(bag, ['/vehicle/state'])]
    assert len(recorded) >= 300
    prefix, env, where = _where()
    out = bag.with_suffix('.replay.json')
    r = _run(prefix + [sys.executable, str(SCENARIO), str(bag), str(out), '1.0'], 300, env)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('RESULT ')]
    assert lines, f'{where}: no result (rc {r.returncode})\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}'
    text = lines[-1][len('RESULT '):].strip()
    res = json.loads(text) if text.startswith('{') else json.loads(Path(text).read_text())
    assert 'error' not in res, f'{where}: {res["error"]}'
    assert res['sent'] == res['frames'] and res['send_errors'] == 0, res
    assert res['received'] == res['sent'], f'{where}: frames lost on vcan0'
    # recorded timing: the replay took as long as the recording (rate 1)
    assert res['wall_s'] == pytest.approx(res['recorded_s'], rel=0.1, abs=0.5)
    live = res['states']
    counts = res['decoder_counts']
    assert all(v == 0 for k, v in counts.items() if k.endswith('errors')), counts

    def same(a, b):
        return all((math.isnan(x) and math.isnan(y)) or x == y for x, y in zip(a, b,
                                                                               strict=True))

    # the recorder subscribed to can/rx and vehicle/state a moment apart: align on the first
    # decoded state, then every state must be the recorded one, in order
    # the recorder subscribes to can/rx and vehicle/state a moment apart, either first: align
    # the first live state in the recording, or the first recorded state among the live ones
    start = next((i for i, s in enumerate(recorded) if same(s, live[0])), None)
    if start is None:
        skip = next((j for j, s in enumerate(live[:50]) if same(s, recorded[0])), None)
        assert skip is not None, 'the first replayed state is not in the recording'
        live, start = live[skip:], 0
    overlap = min(len(live), len(recorded) - start)
    assert overlap >= 0.95 * len(recorded) - 5
    mismatched = [i for i in range(overlap) if not same(live[i], recorded[start + i])]
    assert mismatched == [], f'{len(mismatched)} of {overlap} states differ ({where})'
