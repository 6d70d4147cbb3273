"""Fixtures of the end-to-end tests: a bag recorded from the real nodes."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

BIN = Path(sys.executable).parent


def _stop(proc, sig=signal.SIGINT):
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


@pytest.fixture(scope='session')
def bus_bag(tmp_path_factory):
    """Record ~6 s of the simulated vehicle's bus through the bridge (remote bus, DDS)."""
    from road2track_core.can.transport import start_remote_server

    out = tmp_path_factory.mktemp('vcan_replay')
    path = out / 'bus.mcap'
    srv = start_remote_server(port=0)
    logs = {}
    procs = []
    try:
        for name, cmd in (
                ('recorder', [str(BIN / 'recorder_node'), '--ros-args', '-p',
                              f'output.path:={path}', '-p', 'discovery.interval_s:=0.2',
                              '-p', 'topics:=[/vehicle/state,/can/rx]']),
                ('sim', [str(BIN / 'vehicle_sim_node'), '--ros-args', '-p',
                         f'bus.remote_url:={srv.url}']),
                ('bridge', [str(BIN / 'can_bridge_node'), '--ros-args', '-p',
                            f'bus.remote_url:={srv.url}'])):
            logs[name] = open(out / f'{name}.log', 'w')  # noqa: SIM115
            procs.append((name, subprocess.Popen(cmd, stdout=logs[name],
                                                 stderr=subprocess.STDOUT, env=os.environ)))
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            time.sleep(0.5)
            n = 0
            if path.exists():
                from mcap.reader import NonSeekingReader

                with open(path, 'rb') as f:
                    try:
                        for _s, ch, _m in NonSeekingReader(f).iter_messages(
                                log_time_order=False):
                            n += ch.topic == '/vehicle/state'
                    except Exception:  # noqa: BLE001 - the open end of the file
                        pass
            if n >= 300:
                break
    finally:
        for _name, p in procs[1:]:
            _stop(p)
        rc = _stop(procs[0][1])
        srv.close()
        for f in logs.values():
            f.close()
    assert rc == 0, (out / 'recorder.log').read_text()[-2000:]
    return path




def _distance_to_polyline(xy, px, py):
    """Distance of each point of ``xy`` (n x 2) to the polyline (px, py), segment by segment."""
    px, py = np.asarray(px, float), np.asarray(py, float)
    ax, ay = px[:-1], py[:-1]
    sx, sy = px[1:] - ax, py[1:] - ay
    seg2 = np.maximum(sx * sx + sy * sy, 1e-12)
    d = np.empty(len(xy))
    for i in range(0, len(xy), 500):
        x, y = xy[i:i + 500, :1], xy[i:i + 500, 1:]
        u = np.clip(((x - ax) * sx + (y - ay) * sy) / seg2, 0.0, 1.0)
        d[i:i + 500] = np.min(np.hypot(ax + u * sx - x, ay + u * sy - y), axis=1)
    return d


@pytest.fixture(scope='session')
def distance_to_polyline():
    """``f(xy, px, py)``: each point's distance to a driven path (to its segments, not to its
    samples: samples 0.1 s apart at 10 m/s would add up to 0.5 m on their own)."""
    return _distance_to_polyline
