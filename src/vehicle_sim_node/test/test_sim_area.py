"""The simulated vehicle on a test area: the plan's own area, its edges, leaving it."""

from dataclasses import replace
import math

import pytest

from road2track_core.area import Area, paper_rectangle
from road2track_core.can.codec import suite_codec
from road2track_core.io.plan_files import save_plan
from road2track_core.testing import circle_plan
from vehicle_sim_node.sim import ConfigError, SimSettings, VehicleSim, area_of

C = suite_codec()


def _feeder():
    import importlib.util
    from pathlib import Path

    here = Path(__file__).with_name('test_sim.py')
    spec = importlib.util.spec_from_file_location('sim_tests', here)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.Feeder


Feeder = _feeder()

# the circle plan: radius 15 m around (60, 40)
ISLAND = Area([(0, 0), (150, 0), (150, 90), (0, 90)], [[(72, 36), (80, 36), (80, 44), (72, 44)]],
              name='island')
CLEAR = Area([(0, 0), (150, 0), (150, 90), (0, 90)], [[(55, 35), (65, 35), (65, 45), (55, 45)]],
             name='clear island')


def make(plan, area):
    sim = VehicleSim(SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0]),
                                 psi0_rad=float(plan.psi_rad[0]), area=area))
    f = Feeder(sim, plan)
    f.points(0, len(plan))
    return sim, f


def test_follows_around_a_no_go_zone_and_records_its_edge_distance():
    plan = circle_plan(n=600, v_mps=4.0, radius_m=15.0)
    sim, f = make(plan, CLEAR)
    xs = f.run(20.0)
    assert sim.left_area is None and not sim.fault
    d = CLEAR.edge_distance(xs[:, 0], xs[:, 1])
    assert sim.min_edge_m == pytest.approx(d.min(), abs=1e-6)
    # the circle passes 15 - 5 sqrt(2) = 7.9 m from the island's corners (less the tracking error)
    assert 7.0 < sim.min_edge_m < 8.0


def test_entering_a_no_go_zone_stops_the_vehicle_with_a_follower_fault():
    plan = circle_plan(n=600, v_mps=4.0, radius_m=15.0)
    sim, f = make(plan, ISLAND)
    xs = f.run(30.0)
    assert sim.left_area is not None
    t, x, y = sim.left_area
    assert 72 - 0.5 <= x <= 80 and 36 <= y <= 44   # where it entered the island
    assert sim.fault and xs[-1, 2] < 0.05
    assert sim.min_edge_m < 0
    speed = [C.decode(fid, d)[1] for fid, d in sim.frames() if fid == 0x302][0]
    assert speed['FollowerFault'] == 1 and speed['Standstill'] == 1


def test_a_start_outside_the_area_or_in_a_no_go_zone_is_refused():
    with pytest.raises(ConfigError, match='outside the area'):
        SimSettings(x0_m=200.0, y0_m=10.0)
    with pytest.raises(ConfigError, match='island'):
        SimSettings(x0_m=76.0, y0_m=40.0, area=ISLAND)
    assert SimSettings().area.is_paper_rectangle()


def test_area_of_reads_the_plans_own_area_and_area_files(tmp_path):
    plan = circle_plan(n=100)
    with_area = save_plan(replace(plan, area=ISLAND), tmp_path / 'island.mcap')
    assert area_of(with_area).sha256 == ISLAND.sha256
    assert area_of(save_plan(plan, tmp_path / 'paper.mcap')).is_paper_rectangle()
    assert area_of('').sha256 == paper_rectangle().sha256
    (tmp_path / 'l.yaml').write_text('outer: [[0, 0], [126, 0], [126, 50], [50, 50], '
                                     '[50, 120], [0, 120]]\n')
    assert math.isclose(area_of(tmp_path / 'l.yaml').area_m2, 126 * 50 + 50 * 70)
    for bad, match in ((tmp_path / 'none.geojson', 'not found'),
                       (tmp_path / 'none.mcap', 'no such plan file')):
        with pytest.raises(ConfigError, match=match):
            area_of(bad)
