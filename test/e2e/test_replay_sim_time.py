"""A replay publishes /clock: the MSDV monitor and the recorder run on the recording's time.

A 40 s recording of ``vehicle/state`` (50 Hz) is played by ``road2track replay --rate 8``. The
MSDV monitor and the recorder run with ``use_sim_time:=true``, so without the replay's
``/clock`` their timers would never fire (the monitor would publish nothing). With it:

- the monitor's last ``msdv/state`` equals the offline computation (``road2track msdv``) of the
  same recording, and it published about once per recorded second (``publish.rate_hz`` 1 on the
  recording's time), not once per wall second of the 5 s replay;
- the recorder stamps what it receives with the recording's time (the bag's span is the
  recording's 40 s, not the wall time the replay took).
"""

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from road2track_core import io as mcap_io
from road2track_core.io import bag as bags

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent
VS = 'road2track_interfaces/msg/VehicleState'
T0_NS = 1_800_000_000_000_000_000
FS, DURATION_S, RATE = 50.0, 40.0, 8.0


def _state(i: int) -> dict:
    t = i / FS
    stamp = T0_NS + int(round(i * 1e9 / FS))
    return {'header': {'stamp': {'sec': stamp // 1_000_000_000,
                                 'nanosec': stamp % 1_000_000_000}, 'frame_id': 'base_link'},
            'ax_mps2': 0.9 * math.sin(2 * math.pi * 0.25 * t) + 0.2 * math.sin(7.0 * t),
            'ay_mps2': 0.6 * math.sin(2 * math.pi * 0.15 * t + 0.5),
            'az_mps2': 0.0, 'roll_rate_radps': 0.0, 'pitch_rate_radps': 0.0,
            'yaw_rate_radps': 0.0, 'speed_mps': 8.0, 'steering_angle_rad': 0.0,
            'has_pose': False, 'x_m': 0.0, 'y_m': 0.0, 'heading_rad': 0.0, 'sequence': i}


def _write(path: Path, duration_s: float) -> Path:
    with mcap_io.Writer(path) as w:
        w.channel('/vehicle/state', VS, mcap_io.qos_profiles_yaml([{'depth': 10}]))
        for i in range(int(round(duration_s * FS)) + 1):
            w.write('/vehicle/state', VS, _state(i), T0_NS + int(round(i * 1e9 / FS)))
    return path


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    return _write(tmp_path_factory.mktemp('replay_clock') / 'drive.mcap', DURATION_S)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


@pytest.fixture(scope='module')
def replayed(recording):
    """Monitor + recorder on use_sim_time, the replay at RATE; return what came out."""
    import rclpy

    from road2track_interfaces.msg import MsdvState
    from road2track_ros import names, qos

    out = recording.parent
    logs = {n: open(out / f'{n}.log', 'w') for n in ('monitor', 'recorder')}  # noqa: SIM115
    procs = {
        'monitor': subprocess.Popen(
            [str(BIN / 'msdv_monitor_node'), '--ros-args', '-p', 'use_sim_time:=true'],
            stdout=logs['monitor'], stderr=subprocess.STDOUT, env=os.environ),
        'recorder': subprocess.Popen(
            [str(BIN / 'recorder_node'), '--ros-args', '-p', 'use_sim_time:=true',
             '-p', f'output.path:={out / "bag"}', '-p', 'discovery.interval_s:=0.2',
             '-p', 'topics:=[/vehicle/state,/msdv/state]', '-p', 'parameters.collect:=false'],
            stdout=logs['recorder'], stderr=subprocess.STDOUT, env=os.environ)}
    rclpy.init()
    got: list = []
    try:
        node = rclpy.create_node('replay_clock_probe')
        node.create_subscription(MsdvState, names.MSDV_STATE, got.append, qos.STATUS)
        end = time.monotonic() + 30  # the monitor is up (its publisher is discovered)
        while node.count_publishers(names.MSDV_STATE) < 1 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        t0 = time.monotonic()
        replay = subprocess.Popen(
            [str(BIN / 'road2track'), 'replay', str(recording), '--rate', str(RATE),
             '--delay', '5', '-q'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=os.environ)
        while replay.poll() is None and time.monotonic() - t0 < 120:
            rclpy.spin_once(node, timeout_sec=0.05)
        stdout, stderr = replay.communicate(timeout=30)
        wall = time.monotonic() - t0
        end = time.monotonic() + 3.0  # the monitor's last publication after the last sample
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        codes = {n: _stop(p) for n, p in procs.items()}
        for f in logs.values():
            f.close()
    assert replay.returncode == 0, stderr
    assert codes['recorder'] == 0, (out / 'recorder.log').read_text()[-2000:]
    return {'msdv': got, 'wall_s': wall, 'bag': out / 'bag', 'replay_out': stdout}


def test_the_replay_drives_the_monitor_to_the_offline_msdv(recording, replayed, tmp_path):
    live = [m for m in replayed['msdv'] if m.valid]
    assert live, f'no valid msdv/state from the monitor on use_sim_time: {replayed}'
    last = live[-1]
    axes = {a.axis: a.msdv for a in last.axes}
    # the monitor's timer runs on the recording's time: its last message comes at the last
    # whole second of it; the offline computation takes the recording up to the same time
    assert DURATION_S - 1.05 <= last.duration_s <= DURATION_S + 0.05, last.duration_s
    same = _write(tmp_path / 'same_span.mcap', last.duration_s)
    proc = subprocess.run([str(BIN / 'road2track'), 'msdv', str(same), '--json',
                           '--axes', 'x,y'],
                          capture_output=True, text=True, timeout=120, env=os.environ)
    assert proc.returncode == 0, proc.stderr
    offline = json.loads(proc.stdout)
    assert offline['duration_s'] == pytest.approx(last.duration_s, abs=0.03)
    for axis in ('x', 'y'):
        want = offline['axes'][axis]['msdv']
        assert axes[axis] == pytest.approx(want, rel=0.01), (axis, axes, offline)
    assert last.msdv_total == pytest.approx(offline['msdv_total'], rel=0.01)


def test_the_monitor_publishes_on_the_recordings_time(replayed):
    # publish.rate_hz 1 on the recording's 40 s: ~40 messages in a replay of ~5 s + delay
    assert 30 <= len(replayed['msdv']) <= 45, len(replayed['msdv'])
    assert replayed['wall_s'] < DURATION_S  # it was played faster than recorded


def test_the_recorder_stamps_with_the_recordings_time(replayed):
    times = [ns for f in bags.mcap_files(replayed['bag'])
             for _t, _m, ns in mcap_io.read_messages(f, topics=['/vehicle/state'])]
    assert len(times) > 0.9 * DURATION_S * FS
    span = (max(times) - min(times)) * 1e-9
    assert span == pytest.approx(DURATION_S, abs=1.0)       # recorded time, not the wall's
    assert T0_NS <= min(times) and max(times) <= T0_NS + int((DURATION_S + 1) * 1e9)
