"""A 25-min closed-loop demo (1500 s of simulated time) with every node, in CI (issue 18).

``run_demo`` with ``speed=0`` (as fast as the lock-step allows) drives the full length of a
study run end to end: bus, simulated vehicle, bridge, planner, MSDV monitor, MISC logger with
the scripted participant, recorder, all on ``/clock``. The plan comes from the plan cache
(``road2track.demo.default_plan_cache()``), or is made here once (about 30 s): planning is
not part of the closed loop. The test checks the outcome, not the speed; it prints the factor
achieved (``benchmarks/bench_sim_time.py`` measures it with the CPU per simulated second):

- the run reaches the end of the plan, no abort, every node exits cleanly, the scripted
  participant rated every minute;
- the recording is readable and holds every 50 Hz bus state of the drive, on simulated time,
  none dropped;
- the driven path stays on the plan (as ``test_sim_time_long.py``), through every standstill
  of the plan to its end, and the car stands still as long as the plan's standstills;
- MSDV of the run vs the plan: the test-track column within 15 % of the generated one for
  MSDV_x, MSDV_y and MSDV_total (x, y) (measured: -7 %, -2 %, -4 %; the follower smooths the
  plan's longitudinal jerks), and the MSDV monitor's live MSDV_total within 1 % of the
  recording's offline value.
"""

import math

import numpy as np
import pytest

from road2track_core import io as mcap_io
from road2track_core.io import bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION_S = 1500.0
NODES = ('sim_clock', 'recorder', 'can_bridge_node', 'mpc_planner', 'msdv_monitor',
         'misc_logger', 'vehicle_sim_node', 'scripted_participant')


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    from road2track.demo import DemoSettings, default_plan_cache, run_demo

    out = tmp_path_factory.mktemp('demo_25min')
    lines = []
    res = run_demo(DemoSettings(out_dir=out, duration_s=DURATION_S, seed=1, speed=0.0,
                                extra_time_s=120.0, plan_cache=default_plan_cache()),
                   progress=lines.append)
    d = res.drive
    print(f'\n{DURATION_S:.0f} s demo: planning {d["planning_s"]:.0f} s '
          f'({"cached" if d["plan_cached"] else "planned"}), drive {d["driven_wall_s"]:.0f} s '
          f'wall, {d["speed_achieved"]:.2f}x real time, demo {d["total_s"]:.0f} s in all')
    return res, lines


@pytest.fixture(scope='module')
def truth(demo):
    """(stamp [s], speed, x, y) of the simulated vehicle's noise-free state (sim/truth)."""
    res, _ = demo
    return np.array([(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.speed_mps,
                      m.x_m, m.y_m) for f in bag.mcap_files(res.run)
                     for _t, m, _ns in mcap_io.read_messages(f, topics=['/sim/truth'])])


def test_the_25_min_demo_reaches_the_end_of_the_plan_with_every_node(demo):
    res, lines = demo
    drive = res.drive
    assert drive['finished'] and not drive['aborts'], drive
    assert DURATION_S <= drive['driven_s'] <= DURATION_S + 60, drive
    assert any('simulated time, as fast as the nodes allow' in s for s in lines)
    for name in NODES:
        assert drive['exit_codes'].get(name) == 0, (name, drive['exit_codes'])
    # the MISC logger prompts every minute and the scripted participant answers each
    assert len(drive['misc_ratings']) >= 0.9 * DURATION_S / 60, drive['misc_ratings']


def test_the_recording_holds_every_bus_state_on_simulated_time(demo):
    res, _ = demo
    files = bag.mcap_files(res.run)
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for f in files
                       for _t, m, _ns in mcap_io.read_messages(f, topics=['/vehicle/state'])])
    assert len(stamps) >= 0.98 * 50 * DURATION_S, len(stamps)
    span = stamps.max() - stamps.min()
    # simulated, not wall, seconds (the drive takes a few minutes of wall time), and one state
    # per 20 ms of it: the clock ran before the drive too (while the nodes came up)
    assert DURATION_S <= span <= 0.02 * len(stamps) + 1.0, (span, len(stamps))
    dt = np.diff(stamps)
    assert np.median(dt) == pytest.approx(0.02, abs=1e-4)     # the 50 Hz bus, in /clock time
    assert dt.min() > 0 and dt.max() < 0.1, (dt.min(), dt.max())
    end = mcap_io.read_metadata(files[-1])['road2track.recorder.end']
    assert end['dropped'] == '0' and end['final'] == 'true', end


def test_the_25_min_drive_follows_the_plan_through_every_standstill(demo, truth,
                                                                  distance_to_polyline):
    from road2track_core.io import load_plan

    res, _ = demo
    plan = load_plan(res.plan)
    px, py, v = np.asarray(plan.x_m), np.asarray(plan.y_m), np.asarray(plan.v_mps)
    # sim/truth is a 10 Hz timer on the node clock: it fires once per /clock step (0.5 s)
    assert len(truth) >= 0.9 * DURATION_S / 0.5, len(truth)
    moving = np.flatnonzero(truth[:, 1] >= 0.1)
    drive = truth[moving[0]:moving[-1] + 1]   # from pulling away to the final stop
    # on the plan: up to the closest approach to its last point; after it the car brakes from
    # the plan's last speed (the plan ends as the road does, here still moving), past the end
    end = int(np.argmin(np.hypot(drive[:, 2] - px[-1], drive[:, 3] - py[-1])))
    d = distance_to_polyline(drive[:end + 1, 2:], px, py)
    assert np.percentile(d, 95) <= 0.8, np.percentile(d, 95)
    assert d.max() <= 1.5, d.max()
    past = float(np.hypot(drive[-1, 2] - px[-1], drive[-1, 3] - py[-1]))
    assert past <= v[-1] ** 2 / (2 * 2.0) + 1.0, (past, v[-1])   # braking at >= 2 m/s^2
    starts = np.flatnonzero((v[1:] < 0.05) & (v[:-1] >= 0.05)) + 1
    assert len(starts) >= 5, len(starts)
    for k in list(starts) + [len(v) - 1]:
        reach = np.min(np.hypot(drive[:, 2] - px[k], drive[:, 3] - py[k]))
        assert reach <= 2.0, (k, reach)
    # it held every standstill for its duration: as long at a standstill as the plan
    step = np.median(np.diff(drive[:, 0]))
    stood = np.count_nonzero(drive[:, 1] < 0.05) * step
    planned = np.count_nonzero(v < 0.05) * float(plan.ts_s)
    assert abs(stood - planned) <= 0.1 * planned, (stood, planned)


def test_the_msdv_of_the_run_matches_the_plan(demo):
    res, _ = demo
    rows = res.table.set_index('axis')
    for axis in ('x', 'y', 'total'):
        gen, track = float(rows.loc[axis, 'generated']), float(rows.loc[axis, 'test-track'])
        assert math.isfinite(gen) and gen > 0, (axis, gen)
        assert abs(track - gen) <= 0.15 * gen, (axis, track, gen)
    live = res.drive['msdv_total_live']
    offline = float(rows.loc['total', 'test-track'])
    assert live is not None and abs(live - offline) <= 0.01 * offline, (live, offline)
