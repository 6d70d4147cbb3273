"""The demo in simulated time (--speed 8) drives the same run as in real time (issue 18).

One plan of the synthetic drive, driven three times with every node: on the wall clock, on the
wall clock while a host stalls every process of the run, and at 8x on ``/clock``; and one plan
of the bundled real drive (its first 40 s, ``--drive`` with the CSV), in real time and at 8x.
The driven path agrees within 0.5 m (each position of one run to the other's path, its
segments: to its nearest sample, 0.1 s apart, was up to 0.36 m at 7 m/s where the paths were
8 cm apart) and the MSDV table's test-track column within 2 % for MSDV_x, MSDV_y and MSDV_total
(x, y).

The stalled run stops the whole process tree (this test's process with the bus server and the
demo's monitor, and every node) with SIGSTOP for 0.6 s every 2.6 s, the way a VM host that
takes the CPU away does.  Before the simulated vehicle caught up after a stall longer than
0.5 s, such a run lost the stalled time: its drive was stretched in time and its MSDV_x was
5-18 % off (one CI run had a real-time MSDV_x 14 % above the fast run's).  Its follower also
lost the commands of a stall (they all arrived at the first step after it) and braked.

All recordings end ``demo.SETTLE_S`` of drive time after the car stood at the plan's end (on
simulated time the clock is stopped first).
"""

import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from road2track_core import io as mcap_io
from road2track_core.io import bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION_S = 40.0
REAL_DRIVE = (Path(__file__).resolve().parents[1] / 'data' / 'real_drives'
              / 'corolla_auckland_trip1_20hz.csv')
STALL_MS, STALL_EVERY_S = 600, 2.0

#: stops every process below the pid in argv[1] (but itself) for argv[2] ms every argv[3] s,
#: until argv[4] exists; prints the number of stalls
STALLER = '''
import os, signal, sys, time
root, ms, every, flag = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
def tree(pid):
    try:
        kids = open(f'/proc/{pid}/task/{pid}/children').read().split()
    except OSError:
        return [pid]
    return [pid] + [p for k in kids for p in tree(int(k))]
n = 0
while not os.path.exists(flag):
    time.sleep(every)
    pids = [p for p in tree(root) if p != os.getpid()]
    for sig in (signal.SIGSTOP, signal.SIGCONT):
        for p in pids:
            try:
                os.kill(p, sig)
            except OSError:
                pass
        if sig == signal.SIGSTOP:
            time.sleep(ms / 1000)
    n += 1
print(n, flush=True)
'''


def _path(run: Path) -> np.ndarray:
    xy = []
    for f in bag.mcap_files(run):
        for _topic, m, _ns in mcap_io.read_messages(f, topics=['/vehicle/state']):
            if m.has_pose:
                xy.append((m.x_m, m.y_m))
    return np.array(xy)


def _demo(d: Path, speed, drive=None):
    from road2track.demo import DemoSettings, run_demo

    return run_demo(DemoSettings(out_dir=d, duration_s=DURATION_S, seed=3, speed=speed,
                                 drive=drive), progress=lambda s: None)


def _stalled_demo(d: Path):
    """A real-time demo while the whole process tree is stopped again and again."""
    flag = d / 'stop-stalling'
    staller = subprocess.Popen([sys.executable, '-c', STALLER, str(os.getpid()), str(STALL_MS),
                                str(STALL_EVERY_S), str(flag)], stdout=subprocess.PIPE,
                               text=True)
    try:
        r = _demo(d, None)
    finally:
        flag.touch()
        out, _ = staller.communicate(timeout=30)
    r.drive['stalls'] = int(out.strip() or 0)
    return r


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    return {'real': _demo(tmp_path_factory.mktemp('demo_real'), None),
            'stalled': _stalled_demo(tmp_path_factory.mktemp('demo_stalled')),
            'fast': _demo(tmp_path_factory.mktemp('demo_fast'), 8.0)}


@pytest.fixture(scope='module')
def real_drive_runs(tmp_path_factory):
    return {label: _demo(tmp_path_factory.mktemp(f'demo_corolla_{label}'), speed, REAL_DRIVE)
            for label, speed in (('real', None), ('fast', 8.0))}


def test_every_run_reaches_the_end_of_the_plan(runs, real_drive_runs):
    for label, r in [*runs.items(), *(('corolla ' + k, v) for k, v in real_drive_runs.items())]:
        assert r.drive['finished'], (label, r.drive)
        assert not r.drive['aborts'], (label, r.drive['aborts'])


def test_the_real_time_vehicle_kept_real_time_through_the_stalls(runs):
    stalled = runs['stalled'].drive
    assert stalled['stalls'] >= 10, stalled
    timing = stalled['vehicle_timing']
    assert timing['max_late_ms'] >= 0.8 * STALL_MS, timing   # the stalls reached the vehicle
    assert timing['lost_s'] == 0.0, timing                   # and it caught up every time
    assert runs['real'].drive['vehicle_timing']['lost_s'] == 0.0
    assert 'vehicle_timing' not in runs['fast'].drive         # no wall clock to keep


def _msdv(r):
    return r.table.set_index('axis')['test-track']


@pytest.mark.parametrize('other', ['fast', 'stalled'])
def test_msdv_table_matches_the_real_time_run(runs, other):
    real, b = _msdv(runs['real']), _msdv(runs[other])
    for axis in ('x', 'y', 'total'):
        assert abs(float(b[axis]) - float(real[axis])) <= 0.02 * abs(float(real[axis])), (
            axis, float(real[axis]), float(b[axis]), runs['real'].drive.get('vehicle_timing'))


@pytest.mark.parametrize('other', ['fast', 'stalled'])
def test_path_matches_the_real_time_run(runs, other, distance_to_polyline):
    real, b = _path(runs['real'].run), _path(runs[other].run)
    assert len(real) > 100 and len(b) > 100
    d = distance_to_polyline(b, real[:, 0], real[:, 1])
    assert d.max() <= 0.5, d.max()


def test_a_plan_of_the_real_drive_driven_fast_matches_real_time(real_drive_runs,
                                                                distance_to_polyline):
    real, fast = real_drive_runs['real'], real_drive_runs['fast']
    a, b = _msdv(real), _msdv(fast)
    for axis in ('x', 'y', 'total'):
        assert abs(float(b[axis]) - float(a[axis])) <= 0.02 * abs(float(a[axis])), (
            axis, float(a[axis]), float(b[axis]), real.drive.get('vehicle_timing'))
    pr, pf = _path(real.run), _path(fast.run)
    d = distance_to_polyline(pf, pr[:, 0], pr[:, 1])
    assert d.max() <= 0.5, d.max()


def test_the_real_drives_on_road_column_is_the_csvs_dose(real_drive_runs):
    """The CSV became the on-road recording: its MSDV is the CSV's own first 40 s."""
    from motion_sickness.msdv import MsdvConfig, compute_msdv

    data = np.genfromtxt(REAL_DRIVE, delimiter=',', names=True)
    first = data[data['t'] - data['t'][0] <= DURATION_S]
    direct = compute_msdv(first['t'], {'x': first['ax'], 'y': first['ay']}, MsdvConfig())
    onroad = real_drive_runs['real'].table.set_index('axis')['on-road']
    for axis in ('x', 'y'):
        # the table block-averages the 20 Hz CSV to 10 Hz first (the Wf band is below 1 Hz)
        assert float(onroad[axis]) == pytest.approx(direct.axes[axis].msdv, rel=0.03), axis
    assert real_drive_runs['real'].participant == 'P00'
