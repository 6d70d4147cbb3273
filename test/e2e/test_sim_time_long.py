"""A 4-min closed-loop demo through the command line, in simulated time, with every node.

``road2track demo --duration 240 --speed 0`` (as fast as the lock-step allows) drives a 4-min
plan end to end: bus, simulated vehicle, bridge, planner, MSDV monitor, MISC logger with the
scripted participant, recorder, all on ``/clock``. ``test_sim_time_25min.py`` drives the full
25 min of a study run through :func:`road2track.demo.run_demo`; this one covers the command
(its options and output) on a shorter drive. The test checks the outcome, not the speed
(``benchmarks/bench_sim_time.py`` prints the factor and the CPU per simulated second):

- the run reaches the end of the plan, no abort;
- the recording holds every bus state of the whole drive (50 Hz of simulated time, nothing
  lost), stamped on the simulated time (the bag spans the drive, not the wall time);
- the driven path stays on the plan, through every standstill of the plan, to its end;
- the MSDV table is there, with the test-track exposure close to the plan's.

The follower once stood for good one point before a standstill whose last braking point shares
the standstill's bus position (seed 1 at 89 s); ``vehicle_sim_node/test/test_sim.py`` covers
that case on its own.
"""

import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest

from road2track.demo import SIM_CLOCK_STEP_S
from road2track_core import io as mcap_io
from road2track_core.io import bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION_S = 240.0


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo_long') / 'run'
    exe = Path(sys.executable).parent / 'road2track'
    proc = subprocess.run([str(exe), 'demo', '--duration', str(DURATION_S), '--speed', '0',
                           '-o', str(out)],
                          capture_output=True, text=True, timeout=1200, env=os.environ)
    m = re.search(r'simulated in (\d+) s of wall time \(([\d.]+)x real time\)', proc.stdout)
    if m:
        print(f'\n{DURATION_S:.0f} s demo: drive {m.group(1)} s wall, {m.group(2)}x real time')
    return out, proc


def test_long_demo_reaches_the_end_of_the_plan_with_every_node(demo):
    out, proc = demo
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert 'reached the end of the plan' in proc.stdout
    assert 'simulated time, as fast as the nodes allow' in proc.stdout
    for name in ('sim_clock', 'recorder', 'can_bridge_node', 'mpc_planner', 'msdv_monitor',
                 'misc_logger', 'vehicle_sim_node', 'scripted_participant'):
        assert f'started {name} (' in proc.stdout, name
    summary = json.loads((out / 'demo_summary.json').read_text())
    drive = summary['drive']
    assert drive['finished'] and not drive['aborts'], drive
    assert DURATION_S <= drive['driven_s'] <= DURATION_S + 60, drive
    assert drive['misc_ratings'], 'the scripted participant rated'


def test_long_demo_records_every_bus_state_on_simulated_time(demo):
    out, _ = demo
    files = bag.mcap_files(out / 'run')
    times, stamps = [], []
    for f in files:
        for _t, m, ns in mcap_io.read_messages(f, topics=['/vehicle/state']):
            times.append(ns)
            stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
    assert len(times) >= 0.98 * 50 * DURATION_S, len(times)
    # log times: simulated, not wall, seconds (the whole demo takes less wall time than the
    # drive); the bus stamps: one state per 20 ms (the clock ran before the drive too, while
    # the nodes came up, so the bag is longer than the plan)
    span = (max(times) - min(times)) * 1e-9
    assert span >= DURATION_S, span
    assert DURATION_S <= max(stamps) - min(stamps) <= 0.02 * len(stamps) + 1.0, len(stamps)
    dt = np.diff(np.array(stamps))
    assert np.median(dt) == pytest.approx(0.02, abs=1e-4)   # the 50 Hz bus, in /clock time
    assert dt.min() > 0 and dt.max() < 0.1, (dt.min(), dt.max())
    meta = mcap_io.read_metadata(files[-1])
    assert meta['road2track.recorder.end']['dropped'] == '0'


def test_long_demo_follows_the_plan(demo):
    from road2track_core.io import load_plan

    out, _ = demo
    plan = load_plan(out / 'plan.mcap')
    px, py = np.asarray(plan.x_m), np.asarray(plan.y_m)
    # the simulated vehicle's noise-free pose (vehicle/state carries the sensors' 0.5 m noise)
    xy = np.array([(m.x_m, m.y_m) for f in bag.mcap_files(out / 'run')
                   for _t, m, _ns in mcap_io.read_messages(f, topics=['/sim/truth'])])
    # sim/truth is a 10 Hz timer on the node clock: it fires once per /clock step (0.5 s)
    assert len(xy) >= 0.9 * DURATION_S / SIM_CLOCK_STEP_S, len(xy)
    # distance of each driven pose to the plan's polyline
    ax, ay = px[:-1], py[:-1]
    sx, sy = px[1:] - ax, py[1:] - ay
    seg2 = np.maximum(sx * sx + sy * sy, 1e-12)
    d = np.empty(len(xy))
    seg = np.empty(len(xy), dtype=int)
    for i in range(0, len(xy), 2000):
        x, y = xy[i:i + 2000, :1], xy[i:i + 2000, 1:]
        u = np.clip(((x - ax) * sx + (y - ay) * sy) / seg2, 0.0, 1.0)
        dist = np.hypot(ax + u * sx - x, ay + u * sy - y)
        d[i:i + 2000] = np.min(dist, axis=1)
        seg[i:i + 2000] = np.argmin(dist, axis=1)
    # until the plan's last segment: at the end the car brakes to a stop past the last point
    on = seg < len(ax) - 1
    assert on.mean() > 0.8, on.mean()
    assert np.percentile(d[on], 95) <= 0.8, np.percentile(d[on], 95)
    assert d[on].max() <= 1.5, d[on].max()
    # it drove through every standstill of the plan to the plan's end
    v = np.asarray(plan.v_mps)
    starts = np.flatnonzero((v[1:] < 0.05) & (v[:-1] >= 0.05)) + 1
    assert len(starts) >= 1
    for k in list(starts) + [len(v) - 1]:
        reach = np.min(np.hypot(xy[:, 0] - px[k], xy[:, 1] - py[k]))
        assert reach <= 2.0, (k, reach)


def test_long_demo_msdv_table(demo):
    out, proc = demo
    summary = json.loads((out / 'demo_summary.json').read_text())
    rows = {r['axis']: r for r in summary['msdv_table']}
    for axis in ('x', 'y', 'total'):
        r = rows[axis]
        for case in ('generated', 'test-track', 'on-road'):
            assert r[case] is not None and math.isfinite(r[case]) and r[case] > 0, (axis, r)
        # the simulated car drives the plan: its exposure is the plan's within a factor 2 (its
        # speed controller smooths the plan's longitudinal jerks: MSDV_x about 0.6 of it)
        assert 0.5 < r['test-track'] / r['generated'] < 2.0, (axis, r)
    assert 'MSDV_total (x, y)' in proc.stdout
