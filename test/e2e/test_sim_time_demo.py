"""The demo in simulated time (--speed 8) drives the same run as in real time (issue 18).

One plan, driven twice with every node: once on the wall clock, once at 8x on ``/clock``. The
driven path agrees within 0.5 m (each position of the fast run to the nearest of the real-time
run's path) and the MSDV table's test-track column within 2 % for MSDV_y; MSDV_x and MSDV_total
within 5 % (the real-time run's recording ends a shutdown later, and under load that tail
holds more of the Wf response to the final stop: one CI run had MSDV_x 14 % apart).
Both recordings end ``demo.SETTLE_S`` of drive time after the car stood at the plan's end (on
simulated time the clock is stopped first): before that, the fast run's clock ran on while the
nodes shut down, its recording held up to 18 s more of the Wf response to the final stop, and
MSDV_x differed by 6.3 % (seed 1; 0.2-1.2 % on every axis of seeds 1 and 3 since, also at
``--speed 0``).
"""

from pathlib import Path

import numpy as np
import pytest

from road2track_ros import bag, mcap_io

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION_S = 40.0


def _path(run: Path) -> np.ndarray:
    xy = []
    for f in bag.mcap_files(run):
        for _topic, m, _ns in mcap_io.read_messages(f, topics=['/vehicle/state']):
            if m.has_pose:
                xy.append((m.x_m, m.y_m))
    return np.array(xy)


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    from road2track.demo import DemoSettings, run_demo

    out = {}
    for label, speed in (('real', None), ('fast', 8.0)):
        d = tmp_path_factory.mktemp(f'demo_{label}')
        out[label] = run_demo(DemoSettings(out_dir=d, duration_s=DURATION_S, seed=3,
                                           speed=speed), progress=lambda s: None)
    return out


def test_both_runs_reach_the_end_of_the_plan(runs):
    for label, r in runs.items():
        assert r.drive['finished'], (label, r.drive)
        assert not r.drive['aborts'], (label, r.drive['aborts'])


def test_msdv_table_of_a_fast_run_matches_real_time(runs):
    real = runs['real'].table.set_index('axis')['test-track']
    fast = runs['fast'].table.set_index('axis')['test-track']
    for axis, tol in (('y', 0.02), ('x', 0.05), ('total', 0.05)):
        a, b = float(real[axis]), float(fast[axis])
        assert abs(b - a) <= tol * abs(a), (axis, a, b)


def test_path_of_a_fast_run_matches_real_time(runs):
    real, fast = _path(runs['real'].run), _path(runs['fast'].run)
    assert len(real) > 100 and len(fast) > 100
    d = np.min(np.hypot(fast[:, None, 0] - real[None, ::5, 0],
                        fast[:, None, 1] - real[None, ::5, 1]), axis=1)
    assert d.max() <= 0.5, d.max()
