"""The convex local corridor: its half-planes, their weights, and the slots left unused."""

import numpy as np

from mpc_planner_node.corridor import SLOTS, UNUSED_BACK_M, Corridor
from road2track_core.area import Area, paper_rectangle

L_AREA = Area([(0, 0), (126, 0), (126, 50), (50, 50), (50, 120), (0, 120)], name='L')


def _rows(c, p):
    hp = c.halfplanes(np.asarray(p, dtype=float)).reshape(6, SLOTS, -1)
    return {k: hp[i] for i, k in enumerate(('nx', 'ny', 'c', 'h', 'w', 's'))}


def test_on_the_papers_rectangle_the_corridor_is_the_rectangle_with_the_papers_weights():
    area = paper_rectangle()
    c = Corridor(area.segments, area.principal_axis(), 0.05, 0.25)
    rng = np.random.default_rng(4)
    p = np.column_stack([rng.uniform(1, 174, 50), rng.uniform(1, 69, 50)])
    r = _rows(c, p)
    for k in range(len(p)):
        got = sorted((round(r['nx'][j, k], 9) + 0.0, round(r['ny'][j, k], 9) + 0.0,
                      round(r['c'][j, k], 6) + 0.0, round(r['h'][j, k], 6), round(r['w'][j, k], 9))
                     for j in range(SLOTS))
        # n . x >= c: x >= 0, y >= 0, -x >= -175, -y >= -70
        assert got == sorted([(1.0, 0.0, 0.0, 87.5, 0.05), (0.0, 1.0, 0.0, 35.0, 0.25),
                              (-1.0, 0.0, -175.0, 87.5, 0.05), (0.0, -1.0, -70.0, 35.0, 0.25)])
        assert r['s'][:, k].tolist() == [1.0] * SLOTS


def test_each_half_plane_holds_the_point_and_keeps_its_edge_out_on_a_non_convex_area():
    c = Corridor(L_AREA.segments, L_AREA.principal_axis(), 0.05, 0.25)
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 126, (400, 2))
    pts = pts[L_AREA.edge_distance(pts[:, 0], pts[:, 1]) > 0.5][:120]
    r = _rows(c, pts)
    used = r['w'] > 0
    val = r['nx'] * pts[:, 0] + r['ny'] * pts[:, 1] - r['c']
    assert np.all(val[used] > 0)                           # the point is inside its corridor
    d = L_AREA.edge_distance(pts[:, 0], pts[:, 1])
    assert np.allclose(val[0], d, atol=1e-6)               # slot 0: the nearest edge
    # near the reflex corner (50, 50) the first half-plane is tangent to the vertex
    r = _rows(c, [[47.0, 46.0]])
    n = np.array([r['nx'][0, 0], r['ny'][0, 0]])
    assert np.allclose(n, np.array([-3.0, -4.0]) / 5.0)
    assert abs(r['c'][0, 0] - n @ [50, 50]) < 1e-6
    # an unused slot repeats the first half-plane far behind it, with no weight
    far = r['w'][:, 0] == 0
    if far.any():
        j = int(np.argmax(far))
        assert abs(r['c'][j, 0] - (r['c'][0, 0] - UNUSED_BACK_M)) < 1e-6 and r['s'][j, 0] == 0


def test_almost_parallel_half_planes_count_once_in_the_weights():
    ring = [(60 + 60 * np.cos(t), 60 + 60 * np.sin(t))
            for t in np.linspace(0, 2 * np.pi, 64, endpoint=False)]
    area = Area(ring, name='skid pad')
    c = Corridor(area.segments, area.principal_axis(), 0.05, 0.25)
    rng = np.random.default_rng(6)
    ang, rad = rng.uniform(0, 2 * np.pi, 60), rng.uniform(0, 58, 60)
    r = _rows(c, np.column_stack([60 + rad * np.cos(ang), 60 + rad * np.sin(ang)]))
    cos45 = np.cos(np.radians(45.0))
    for k in range(60):
        n = np.column_stack([r['nx'][:, k], r['ny'][:, k]])
        used = r['w'][:, k] > 0
        counted = r['s'][:, k] > 0
        assert counted[0]
        for j in range(1, SLOTS):
            earlier = [i for i in range(j) if counted[i]]
            near = any(n[j] @ n[i] > cos45 for i in earlier)
            assert counted[j] == (used[j] and not near), (k, j)
