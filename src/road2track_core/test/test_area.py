"""The test-area type: GeoJSON / YAML input, projection, hash, distances and refusals."""

import json
import math

import numpy as np
import pytest

from road2track_core.area import (
    Area,
    area_from_geojson,
    area_from_mapping,
    load_area,
    lonlat_of,
    paper_rectangle,
    regular_polygon,
)
from road2track_core.errors import AreaError

ORIGIN = (11.58, 48.15)  # somewhere in Bavaria


def geo_polygon(local_rings, theta_deg=0.0, origin=ORIGIN):
    """Return a GeoJSON Polygon of metric rings rotated by ``theta_deg`` and put at ``origin``."""
    th = math.radians(theta_deg)
    rings = []
    for ring in local_rings:
        a = np.asarray(ring, dtype=float)
        e = a[:, 0] * math.cos(th) - a[:, 1] * math.sin(th)
        n = a[:, 0] * math.sin(th) + a[:, 1] * math.cos(th)
        lon, lat = lonlat_of('enu', origin, e, n)
        pts = [[float(x), float(y)] for x, y in zip(lon, lat, strict=True)]
        rings.append(pts + [pts[0]])
    return {'type': 'Polygon', 'coordinates': rings}


RECT = [(0, 0), (175, 0), (175, 70), (0, 70)]


@pytest.mark.parametrize('frame', ['enu', 'utm'])
def test_rotated_geographic_rectangle_keeps_its_shape(frame):
    area = area_from_geojson(geo_polygon([RECT], 37.0), frame=frame)
    seg = area.segments
    lengths = np.sort(np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))
    # UTM's scale factor (0.9996 near the central meridian) shows; the tangent plane is exact
    tol = 0.1 if frame == 'utm' else 0.01
    assert lengths == pytest.approx([70, 70, 175, 175], abs=tol)
    assert area.area_m2 == pytest.approx(175 * 70, rel=2e-3)
    ax, ay = area.principal_axis()
    # UTM grid north differs from true north by the meridian convergence (~1.9 deg here)
    assert math.degrees(math.atan2(ay, ax)) == pytest.approx(37.0, abs=0.05 if frame == 'enu'
                                                            else 2.5)
    x0, y0, _, _ = area.bounds
    assert (x0, y0) == pytest.approx((0, 0), abs=1e-6)
    lon, lat = area.to_lonlat([p[0] for p in area.outer], [p[1] for p in area.outer])
    ring = np.asarray(geo_polygon([RECT], 37.0)['coordinates'][0][:4])
    got = np.column_stack([lon, lat])
    assert all(np.min(np.abs(got - r).sum(axis=1)) < 1e-9 for r in ring)


def test_feature_collection_and_holes(tmp_path):
    outer = [(0, 0), (150, 0), (150, 90), (0, 90)]
    hole = [(50, 35), (100, 35), (100, 55), (50, 55)]
    poly = geo_polygon([outer, hole])
    fc = {'type': 'FeatureCollection',
          'features': [{'type': 'Feature', 'properties': {'name': 'vda'}, 'geometry': poly}]}
    f = tmp_path / 'vda.geojson'
    f.write_text(json.dumps(fc))
    area = load_area(f)
    assert area.name == 'vda' and area.geographic and len(area.holes) == 1
    assert area.area_m2 == pytest.approx(150 * 90 - 50 * 20, rel=1e-3)
    d = area.edge_distance([75, 10, 75], [45, 10, 33])
    assert d[0] < 0                     # inside the no-go zone
    assert d[1] == pytest.approx(10, abs=0.05)
    assert d[2] == pytest.approx(2, abs=0.05)   # 2 m below the island


def test_yaml_polygon_and_round_trip(tmp_path):
    f = tmp_path / 'l.yaml'
    f.write_text('name: L\nouter: [[0, 0], [140, 0], [140, 50], [50, 50], [50, 140], '
                 '[0, 140]]\n')
    area = load_area(f)
    assert area.area_m2 == pytest.approx(140 * 50 + 50 * 90)
    again = area_from_mapping(json.loads(area.to_json()))
    assert again.sha256 == area.sha256
    # the same ring, started elsewhere and clockwise, is the same area
    turned = Area(tuple(reversed(area.outer[2:] + area.outer[:2])))
    assert turned.sha256 == area.sha256
    assert Area(area.outer[:-1] + ((0, 139),)).sha256 != area.sha256


def test_hash_record_must_match():
    d = paper_rectangle().to_dict()
    d['outer'][1] = [176, 0]
    with pytest.raises(AreaError, match='altered'):
        area_from_mapping(d)


def test_circle_distances():
    pad = regular_polygon(60.0, n=96)
    d = pad.edge_distance([60, 60, 115], [60, 2, 60])
    assert d[0] == pytest.approx(60, abs=0.05)
    assert d[1] == pytest.approx(2, abs=0.05)
    assert pad.inscribed_radius() == pytest.approx(60, abs=0.1)


@pytest.mark.parametrize('obj, match', [
    ({'type': 'Polygon', 'coordinates': [[[0, 0], [1e-3, 1e-3], [1e-3, 0], [0, 1e-3], [0, 0]]]},
     'Self-intersection'),
    ({'type': 'Point', 'coordinates': [0, 0]}, 'Polygon'),
    ({'type': 'FeatureCollection', 'features': []}, 'exactly one'),
    ({'type': 'Polygon', 'coordinates': [[[0, 0], [1e-3, 0], [0, 0]]]}, 'at least 3'),
    ({'type': 'Polygon', 'coordinates': [[[500, 0], [501, 0], [501, 1], [500, 0]]]}, 'WGS84'),
    ({'type': 'Polygon', 'coordinates': [[[0, 0], [2e-3, 0], [2e-3, 1e-3], [0, 1e-3]],
                                         [[3e-3, 0], [4e-3, 0], [4e-3, 1e-3]]]},
     'hole 1 is not inside'),
])
def test_bad_geojson_is_one_clear_line(obj, match):
    with pytest.raises(AreaError, match=match) as e:
        area_from_geojson(obj)
    assert '\n' not in str(e.value)


def test_bad_files(tmp_path):
    f = tmp_path / 'a.geojson'
    f.write_text('{"type": "Polygon", ')
    with pytest.raises(AreaError, match='line 1'):
        load_area(f)
    y = tmp_path / 'a.yaml'
    y.write_text('holes: []\n')
    with pytest.raises(AreaError, match='outer'):
        load_area(y)
    y.write_text('outer: [[0, 0], [10, 0], [10, 10], [0, 10]]\nholes: [[[2, 2], [4, 2], [4, 4], '
                 '[2, 4]], [[3, 3], [5, 3], [5, 5], [3, 5]]]\n')
    with pytest.raises(AreaError, match='overlap'):
        load_area(y)
    with pytest.raises(FileNotFoundError):
        load_area(tmp_path / 'missing.geojson')


def test_outlines_for_the_figures():
    outer = [(0, 0), (150, 0), (150, 90), (0, 90)]
    hole = [(50, 35), (100, 35), (100, 55), (50, 55)]
    rings = Area(outer, [hole]).outlines(margin_m=1.0)
    assert len(rings['edge']) == 1 and len(rings['nogo']) == 1
    assert np.array_equal(rings['edge'][0][0], rings['edge'][0][-1])  # closed
    # the margin: the boundary shrunk by 1 m and the island grown by 1 m
    margin = sorted(rings['margin'], key=lambda r: -np.ptp(r[:, 0]))
    assert np.ptp(margin[0][:, 0]) == pytest.approx(148) and np.ptp(margin[1][:, 0]) == \
        pytest.approx(52)
