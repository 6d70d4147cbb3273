"""The area's canonical frame: the identity where the area is already so oriented, a turned
rectangle back onto the axis-aligned one, and the round trip of points and headings."""

import math

import numpy as np
import pytest

from mpc_planner_node.area_frame import AreaFrame, canonical_transform
from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.planner import planning_config
from road2track_core.area import Area, paper_rectangle, rectangle, regular_polygon

L_AREA = Area([(0, 0), (126, 0), (126, 50), (50, 50), (50, 120), (0, 120)], name='L')
ISLAND = Area([(0, 0), (150, 0), (150, 90), (0, 90)],
              [[(50, 35), (100, 35), (100, 55), (50, 55)]], name='island')


def turned(ring, deg, shift=(0.0, 0.0), holes=()):
    th = math.radians(deg)
    c, s = math.cos(th), math.sin(th)

    def move(r):
        return [(c * x - s * y + shift[0], s * x + c * y + shift[1]) for x, y in r]
    return Area(move(ring), [move(h) for h in holes])


def same_vertices(a, b, tol=1e-3):
    pa, pb = np.asarray(a.outer), np.asarray(b.outer)
    assert len(pa) == len(pb)
    d = np.hypot(pa[:, None, 0] - pb[None, :, 0], pa[:, None, 1] - pb[None, :, 1])
    assert d.min(axis=1).max() <= tol and d.min(axis=0).max() <= tol, d.min(axis=1)


@pytest.mark.parametrize('area', [paper_rectangle(), rectangle(150, 80), L_AREA, ISLAND,
                                  regular_polygon(60.0, 64, name='skid pad')],
                         ids=['paper', 'rectangle', 'L', 'island', 'skid pad'])
def test_an_area_already_in_the_canonical_orientation_is_the_identity(area):
    assert canonical_transform(area) == (0.0, (0.0, 0.0))
    f = AreaFrame.of(area)
    assert f.is_identity and f.area(area) is area
    x0 = (15.0, 65.0, 2.0, 0.0, 0.3, 0.0, 0.0, 0.0)
    assert f.pose_to_canonical(x0) == x0
    cfg = PlannerConfig.from_dict({'track': {'polygon': area.to_dict()}})
    assert planning_config(cfg, f) is cfg


PAPER_RING = [(0, 0), (175, 0), (175, 70), (0, 70)]


@pytest.mark.parametrize('deg, shift', [(37.0, (0, 0)), (127.0, (40, -30)), (90.0, (5, 5)),
                                        (-90.0, (0, 0)), (217.0, (12, 3)), (-143.0, (0, 0))])
def test_a_turned_rectangle_maps_onto_the_axis_aligned_one(deg, shift):
    area = turned(PAPER_RING, deg, shift)
    f = AreaFrame.of(area)
    assert not f.is_identity
    canon = f.area(area)
    same_vertices(canon, paper_rectangle())
    assert canon.is_axis_aligned_rectangle()
    assert canon.bounds[:2] == (0.0, 0.0)
    assert abs(math.remainder(f.angle_rad - math.radians(deg), math.pi)) < 1e-9


def test_a_rectangle_with_its_long_side_vertical_turns_a_quarter():
    area = rectangle(70.0, 175.0)
    f = AreaFrame.of(area)
    assert f.angle_rad == pytest.approx(math.pi / 2, abs=1e-12)
    canon = f.area(area)
    same_vertices(canon, paper_rectangle(), tol=1e-9)   # a quarter turn is exact
    assert canon.is_axis_aligned_rectangle()


def test_holes_move_with_the_area():
    area = turned([(0, 0), (150, 0), (150, 90), (0, 90)], 37.0, (3, 4),
                  holes=[[(50, 35), (100, 35), (100, 55), (50, 55)]])
    canon = AreaFrame.of(area).area(area)
    assert canon.area_m2 == pytest.approx(ISLAND.area_m2, rel=1e-9)
    hole = np.asarray(canon.holes[0])
    assert sorted(map(tuple, np.round(hole, 6))) == sorted(ISLAND.holes[0])


@pytest.mark.parametrize('deg', [37.0, 127.0, 90.0, -61.0])
def test_points_and_headings_round_trip(deg):
    area = turned(PAPER_RING, deg, (20, -7))
    f = AreaFrame.of(area)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-50, 200, 100), rng.uniform(-50, 200, 100)
    xc, yc = f.to_canonical(x, y)
    xb, yb = f.from_canonical(xc, yc)
    assert np.allclose(xb, x, atol=1e-9) and np.allclose(yb, y, atol=1e-9)
    # distances are kept (a rigid motion) and inside stays inside
    assert np.allclose(np.hypot(np.diff(xc), np.diff(yc)), np.hypot(np.diff(x), np.diff(y)))
    canon = f.area(area)
    assert np.allclose(canon.edge_distance(xc, yc), area.edge_distance(x, y), atol=1e-6)
    psi = rng.uniform(-math.pi, math.pi, 100)
    back = f.psi_from_canonical(f.psi_to_canonical(psi))
    assert np.allclose(np.angle(np.exp(1j * (back - psi))), 0.0, atol=1e-12)
    # a heading along the long edge is 0 or pi in the canonical frame
    assert abs(math.sin(float(f.psi_to_canonical(math.radians(deg))))) < 1e-9
    state = (x[0], y[0], 3.0, 0.1, psi[0], 0.2, 0.05, -0.5)
    there = f.pose_to_canonical(state)
    assert there[2:4] == state[2:4] and there[5:] == state[5:]   # body-frame values kept
    assert np.allclose(f.pose_from_canonical(there), state, atol=1e-9)
    states = np.array([there, there])
    states[1, 4] += 2 * math.pi                # continuous heading: no wrap on the way back
    out = f.states_from_canonical(states)
    assert out[1, 4] - out[0, 4] == pytest.approx(2 * math.pi)
    assert np.allclose(out[0, :2], state[:2], atol=1e-9)


def test_the_planning_config_carries_the_canonical_area_and_start():
    area = turned(PAPER_RING, 37.0, (10, 10))
    cfg = PlannerConfig.from_dict({'track': {'polygon': area.to_dict()},
                                   'mpc': {'x_init': [60, 60, 3, 0, 0.5, 0, 0, 0]}})
    f = AreaFrame.of(cfg.track.shape)
    p = planning_config(cfg, f)
    assert p.track.shape.is_axis_aligned_rectangle()
    assert p.track.margin_m == cfg.track.margin_m and p.weights == cfg.weights
    x, y = f.to_canonical(60, 60)
    assert p.mpc.x_init[:2] == pytest.approx((float(x), float(y)))
    assert p.mpc.x_init[4] == pytest.approx(0.5 - f.angle_rad)
    # the default start is placed in the canonical frame: the turned area's start, turned
    d = PlannerConfig.from_dict({'track': {'polygon': area.to_dict()}})
    start = planning_config(d, AreaFrame.of(d.track.shape)).mpc.x_init
    assert start[:2] == pytest.approx((160.0, 5.0), abs=1e-6) or \
        start[:2] == pytest.approx((15.0, 65.0), abs=1e-6)
    assert abs(math.sin(start[4])) < 1e-9
