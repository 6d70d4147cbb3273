"""The test area: a polygon with no-go zones, in a local metric frame (no ROS).

An :class:`Area` is the drivable boundary (the outer ring) and its no-go zones (the holes),
in the plan's **track frame**: metres, x east / y north for a geographic area (REP 103 ENU), or
the surveyor's local x / y for a metric one.  Every package that needs the area (the planner's
constraints, the plan file, the bridge's geofence, the simulated vehicle, the figures) holds this
one type.

**Inputs** (:func:`load_area`):

* GeoJSON (RFC 7946): a ``Polygon``, a ``Feature`` of one, or a ``FeatureCollection`` of exactly
  one polygon feature; WGS84 longitude / latitude.  The rings are projected into the track frame
  through pyproj: an ENU tangent plane (``frame='enu'``, the default) or UTM (``frame='utm'``,
  the zone of the origin), at the origin the plan records (:attr:`Area.origin_lonlat`: the
  south-west corner of the ring's bounding box), shifted so that the area's bounding box starts at
  ``(0, 0)`` (:attr:`Area.offset_m`).
* YAML, for a site without a survey: ``outer: [[x, y], ...]`` and optionally
  ``holes: [[[x, y], ...], ...]``, ``name:`` (metres, local frame).
* The default is the paper's 175 m x 70 m rectangle, :func:`paper_rectangle`.

**Hash.** :attr:`Area.sha256` is the SHA-256 of the canonical JSON of the rings (rounded to
1 mm), the frame and the origin: two files describing the same area (ring start or orientation
aside) hash alike.  A bridge configured for one area refuses a plan made for another by it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from road2track_core.errors import AreaError

__all__ = ['Area', 'AreaError', 'PAPER_LENGTH_M', 'PAPER_WIDTH_M', 'area_from_geojson',
           'area_from_mapping', 'load_area', 'paper_rectangle', 'rectangle',
           'regular_polygon']

PAPER_LENGTH_M = 175.0
PAPER_WIDTH_M = 70.0
FRAMES = ('local', 'enu', 'utm')


def _ring(points: Any, where: str) -> tuple[tuple[float, float], ...]:
    """Return ``points`` as a ring of finite ``(x, y)`` without the closing repeat."""
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as e:
        raise AreaError(f'{where}: expected a list of [x, y] pairs: {e}') from e
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise AreaError(f'{where}: expected a list of [x, y] pairs, got shape {arr.shape}')
    arr = arr[:, :2]
    if not np.all(np.isfinite(arr)):
        raise AreaError(f'{where}: a coordinate is not a finite number')
    if len(arr) > 1 and np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]
    if len(np.unique(arr, axis=0)) < 3:
        raise AreaError(f'{where}: a ring needs at least 3 distinct points, got {len(arr)}')
    return tuple((float(x), float(y)) for x, y in arr)


def _signed_area(ring: tuple[tuple[float, float], ...]) -> float:
    a = np.asarray(ring)
    x, y = a[:, 0], a[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _oriented(ring: tuple[tuple[float, float], ...], ccw: bool) -> tuple[tuple[float, float], ...]:
    return ring if (_signed_area(ring) > 0) == ccw else tuple(reversed(ring))


@dataclass(frozen=True)
class Area:
    """A drivable polygon with no-go zones in the track frame (see the module docstring).

    The outer ring is stored counter-clockwise, the holes clockwise, so the drivable side of
    every edge is on its left.  Construction checks the geometry (:meth:`_check`).

    :param outer: the drivable boundary ``((x, y), ...)`` [m].
    :param holes: the no-go zones, each a ring [m].
    :param frame: ``'local'`` (metric survey or the default), ``'enu'`` or ``'utm'``.
    :param origin_lonlat: the geographic origin of the frame (WGS84 degrees), None if local.
    :param offset_m: what was subtracted from the projected coordinates [m].
    :param name: a label for figures and messages.
    :param source: where the area was read from (for messages; not hashed).
    :raises AreaError: fewer than 3 points, an invalid or self-intersecting ring, a hole outside
        the boundary or overlapping another, an unknown frame.
    """

    outer: tuple[tuple[float, float], ...]
    holes: tuple[tuple[tuple[float, float], ...], ...] = ()
    frame: str = 'local'
    origin_lonlat: tuple[float, float] | None = None
    offset_m: tuple[float, float] = (0.0, 0.0)
    name: str = ''
    source: str = field(default='', compare=False)

    def __post_init__(self) -> None:
        where = self.source or 'area'
        if self.frame not in FRAMES:
            raise AreaError(f'{where}: frame: expected one of {FRAMES}, got {self.frame!r}')
        outer = _oriented(_ring(self.outer, f'{where}: outer ring'), ccw=True)
        holes = tuple(_oriented(_ring(h, f'{where}: hole {i + 1}'), ccw=False)
                      for i, h in enumerate(self.holes))
        object.__setattr__(self, 'outer', outer)
        object.__setattr__(self, 'holes', holes)
        object.__setattr__(self, 'offset_m', tuple(float(v) for v in self.offset_m))
        if self.origin_lonlat is not None:
            object.__setattr__(self, 'origin_lonlat',
                               tuple(float(v) for v in self.origin_lonlat))
        self._check(where)

    def _check(self, where: str) -> None:
        """Refuse invalid geometry with one line naming the ring and the place."""
        from shapely import Polygon
        from shapely.validation import explain_validity

        outer = Polygon(self.outer)
        if not outer.is_valid:
            raise AreaError(f'{where}: the outer ring is not a valid polygon: '
                            f'{explain_validity(outer)}')
        for i, h in enumerate(self.holes):
            hole = Polygon(h)
            if not hole.is_valid:
                raise AreaError(f'{where}: hole {i + 1} is not a valid polygon: '
                                f'{explain_validity(hole)}')
            if not outer.contains(hole):
                raise AreaError(f'{where}: hole {i + 1} is not inside the outer ring (a no-go '
                                'zone must lie within the drivable boundary)')
        if not self.polygon.is_valid:
            raise AreaError(f'{where}: the no-go zones overlap or touch each other: '
                            f'{explain_validity(self.polygon)}')

    @cached_property
    def polygon(self) -> Any:
        """The area as a shapely ``Polygon`` (outer ring with holes)."""
        from shapely import Polygon

        return Polygon(self.outer, self.holes)

    @property
    def geographic(self) -> bool:
        """True when the area came from WGS84 coordinates (the plan then has lon/lat)."""
        return self.origin_lonlat is not None

    @property
    def area_m2(self) -> float:
        """The drivable surface [m^2] (holes excluded)."""
        return float(self.polygon.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` [m]."""
        return tuple(float(v) for v in self.polygon.bounds)

    @cached_property
    def segments(self) -> np.ndarray:
        """Every edge, outer ring and holes, as rows ``[x0, y0, x1, y1]`` (free side left)."""
        rows = []
        for ring in (self.outer, *self.holes):
            a = np.asarray(ring)
            rows.append(np.hstack([a, np.roll(a, -1, axis=0)]))
        segs = np.vstack(rows)
        segs.setflags(write=False)
        return segs

    @cached_property
    def sha256(self) -> str:
        """The hex SHA-256 of the canonical geometry (module docstring)."""
        text = json.dumps(self._canonical(), sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()

    def _canonical(self) -> dict[str, Any]:
        def canon(ring: tuple[tuple[float, float], ...]) -> list[list[float]]:
            pts = [[round(x, 3) + 0.0, round(y, 3) + 0.0] for x, y in ring]
            i = min(range(len(pts)), key=lambda k: pts[k])
            return pts[i:] + pts[:i]

        origin = None if self.origin_lonlat is None else [round(v, 9) for v in self.origin_lonlat]
        return {'outer': canon(self.outer), 'holes': sorted(canon(h) for h in self.holes),
                'frame': self.frame, 'origin_lonlat': origin,
                'offset_m': [round(v, 3) + 0.0 for v in self.offset_m]}

    def edge_distance(self, x: Any, y: Any) -> np.ndarray:
        """Return the signed distance [m] of points to the nearest edge, holes included.

        Positive inside the drivable area, negative outside it or inside a no-go zone.
        """
        import shapely

        x = np.atleast_1d(np.asarray(x, dtype=float))
        y = np.atleast_1d(np.asarray(y, dtype=float))
        pts = shapely.points(x, y)
        d = shapely.distance(self.polygon.boundary, pts)
        inside = shapely.contains_xy(self.polygon, x, y)
        return np.where(inside, d, -d)

    def contains(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        """True when ``(x, y)`` is in the drivable area at least ``margin_m`` from every edge."""
        return bool(self.edge_distance(x, y)[0] >= margin_m)

    def inscribed_circle(self) -> tuple[float, float, float]:
        """``(x, y, r)`` [m] of the largest circle inside the area that avoids every no-go zone.

        The pole of inaccessibility (``shapely.ops.polylabel``, to 5 cm), which shapely 2.0,
        Ubuntu 24.04's, has as well as 2.1 (whose ``maximum_inscribed_circle`` 2.0 lacks).
        """
        from shapely.ops import polylabel

        centre = polylabel(self.polygon, tolerance=0.05)
        return (float(centre.x), float(centre.y),
                float(self.polygon.boundary.distance(centre)))

    def inscribed_radius(self) -> float:
        """The radius [m] of the largest circle inside the area that avoids every no-go zone."""
        return self.inscribed_circle()[2]

    def principal_axis(self) -> tuple[float, float]:
        """The unit direction of the long side of the area's minimum rotated rectangle."""
        import shapely

        rect = np.asarray(shapely.minimum_rotated_rectangle(self.polygon).exterior.coords)
        e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
        e = e1 if np.hypot(*e1) >= np.hypot(*e2) else e2
        e = e / np.hypot(*e)
        if e[0] < -1e-12 or (abs(e[0]) <= 1e-12 and e[1] < 0):
            e = -e
        return float(e[0]), float(e[1])

    def to_lonlat(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return WGS84 ``(lon, lat)`` [deg] of track-frame points.

        :raises AreaError: the area is not geographic.
        """
        if self.origin_lonlat is None:
            raise AreaError(f'{self.source or "area"}: a local area has no lon/lat')
        tr = _transformer(self.frame, self.origin_lonlat)
        e = np.asarray(x, dtype=float) + self.offset_m[0]
        n = np.asarray(y, dtype=float) + self.offset_m[1]
        return tr.transform(e, n, direction='INVERSE')

    def to_dict(self) -> dict[str, Any]:
        """Return the area as a JSON-able mapping (:func:`area_from_mapping` reads it back)."""
        d: dict[str, Any] = {'outer': [list(p) for p in self.outer],
                             'holes': [[list(p) for p in h] for h in self.holes],
                             'frame': self.frame, 'offset_m': list(self.offset_m),
                             'name': self.name, 'sha256': self.sha256}
        if self.origin_lonlat is not None:
            d['origin_lonlat'] = list(self.origin_lonlat)
        return d

    def to_json(self) -> str:
        """Return :meth:`to_dict` as compact JSON (the plan file's ``area`` record)."""
        return json.dumps(self.to_dict(), separators=(',', ':'))

    def outlines(self, margin_m: float = 0.0) -> dict[str, list[np.ndarray]]:
        """Return closed rings to draw: ``edge`` (outer), ``nogo`` (holes), ``margin``.

        ``margin`` is the boundary of the drivable area shrunk by ``margin_m`` (every ring of
        it, holes grown); each ring is an ``n x 2`` array whose last point repeats the first.
        """
        def closed(ring: Any) -> np.ndarray:
            a = np.asarray(ring, dtype=float)
            return np.vstack([a, a[:1]])

        out: dict[str, list[np.ndarray]] = {'edge': [closed(self.outer)],
                                            'nogo': [closed(h) for h in self.holes],
                                            'margin': []}
        if margin_m > 0:
            inner = self.polygon.buffer(-margin_m, join_style='mitre')
            for poly in getattr(inner, 'geoms', [inner]):
                if poly.is_empty:
                    continue
                out['margin'].append(np.asarray(poly.exterior.coords))
                out['margin'] += [np.asarray(r.coords) for r in poly.interiors]
        return out

    def describe(self) -> str:
        """Return a one-line summary (size, holes, frame, hash prefix)."""
        x0, y0, x1, y1 = self.bounds
        holes = f', {len(self.holes)} no-go zone(s)' if self.holes else ''
        name = f'{self.name}: ' if self.name else ''
        return (f'{name}{self.area_m2:,.0f} m^2 in {x1 - x0:.0f} m x {y1 - y0:.0f} m{holes}, '
                f'frame {self.frame}, sha256 {self.sha256[:12]}')

    def is_axis_aligned_rectangle(self) -> bool:
        """True for a rectangle with edges along x and y and no no-go zone."""
        if self.holes or len(self.outer) != 4:
            return False
        a = np.asarray(self.outer)
        d = np.roll(a, -1, axis=0) - a
        return bool(np.all(np.min(np.abs(d), axis=1) <= 1e-9))

    def is_paper_rectangle(self) -> bool:
        """True for the paper's 175 m x 70 m rectangle at the origin (the default area)."""
        return self == paper_rectangle()


def rectangle(length_x_m: float, width_y_m: float, name: str = '') -> Area:
    """Return the axis-aligned rectangle ``[0, length_x_m] x [0, width_y_m]``."""
    return Area(((0.0, 0.0), (length_x_m, 0.0), (length_x_m, width_y_m), (0.0, width_y_m)),
                name=name)


def paper_rectangle() -> Area:
    """Return the paper's test area: the 175 m x 70 m rectangle at the origin."""
    return rectangle(PAPER_LENGTH_M, PAPER_WIDTH_M, name='paper track')


def lonlat_of(frame: str, origin_lonlat: tuple[float, float], east_m: Any, north_m: Any
              ) -> tuple[np.ndarray, np.ndarray]:
    """Return WGS84 ``(lon, lat)`` of frame coordinates at ``origin_lonlat`` (no offset).

    The inverse of what :func:`area_from_geojson` does before its offset, e.g. to survey a
    metric shape onto the globe.
    """
    return _transformer(frame, origin_lonlat).transform(east_m, north_m, direction='INVERSE')


def _transformer(frame: str, origin: tuple[float, float]) -> Any:
    """Return a pyproj transformer WGS84 lon/lat -> the frame's easting/northing [m]."""
    from pyproj import CRS, Transformer

    lon0, lat0 = origin
    if frame == 'utm':
        zone = int((lon0 + 180.0) // 6.0) % 60 + 1
        crs = CRS.from_epsg((32600 if lat0 >= 0 else 32700) + zone)
        return Transformer.from_crs('EPSG:4326', crs, always_xy=True)
    pipeline = ('+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad '
                '+step +proj=cart +ellps=WGS84 '
                f'+step +proj=topocentric +ellps=WGS84 +lon_0={lon0!r} +lat_0={lat0!r} +h_0=0')
    return Transformer.from_pipeline(pipeline)


def _geojson_polygon(obj: Any, where: str) -> list[Any]:
    """Return the coordinate rings of the one polygon in a GeoJSON object."""
    if not isinstance(obj, dict):
        raise AreaError(f'{where}: expected a GeoJSON object, got {type(obj).__name__}')
    kind = obj.get('type')
    if kind == 'FeatureCollection':
        feats = obj.get('features')
        if not isinstance(feats, list) or len(feats) != 1:
            n = len(feats) if isinstance(feats, list) else 'no'
            raise AreaError(f'{where}: expected a FeatureCollection of exactly one polygon '
                            f'feature, got {n} features')
        return _geojson_polygon(feats[0], f'{where}: feature 1')
    if kind == 'Feature':
        return _geojson_polygon(obj.get('geometry'), f'{where}: geometry')
    if kind == 'MultiPolygon' and len(obj.get('coordinates') or []) == 1:
        return obj['coordinates'][0]
    if kind != 'Polygon':
        raise AreaError(f'{where}: expected a GeoJSON Polygon (RFC 7946), got type {kind!r}')
    rings = obj.get('coordinates')
    if not isinstance(rings, list) or not rings:
        raise AreaError(f'{where}: a Polygon needs "coordinates": a list of rings')
    return rings


def area_from_geojson(obj: Any, frame: str = 'enu', name: str = '', source: str = '') -> Area:
    """Return the area of a GeoJSON Polygon / Feature / one-feature FeatureCollection (WGS84).

    The rings are projected into ``frame`` (``'enu'`` or ``'utm'``) at the south-west corner
    of their bounding box (module docstring).

    :raises AreaError: not one polygon, coordinates outside WGS84, bad rings (named).
    """
    where = source or 'GeoJSON area'
    if frame not in ('enu', 'utm'):
        raise AreaError(f'{where}: frame: expected enu or utm for a GeoJSON area, got {frame!r}')
    rings = [np.asarray(_ring(r, f'{where}: ring {i + 1}'))
             for i, r in enumerate(_geojson_polygon(obj, where))]
    allp = np.vstack(rings)
    if np.any(np.abs(allp[:, 0]) > 180) or np.any(np.abs(allp[:, 1]) > 90):
        raise AreaError(f'{where}: coordinates must be WGS84 longitude, latitude in degrees '
                        f'(|lon| <= 180, |lat| <= 90); got e.g. {allp[0].tolist()}')
    origin = (float(allp[:, 0].min()), float(allp[:, 1].min()))
    tr = _transformer(frame, origin)
    proj = [np.column_stack(tr.transform(r[:, 0], r[:, 1])) for r in rings]
    off = np.vstack(proj).min(axis=0)
    feat = obj
    if obj.get('type') == 'FeatureCollection':
        feat = obj['features'][0]
    props = feat.get('properties') if isinstance(feat, dict) else None
    if not name and isinstance(props, dict):
        name = str(props.get('name', ''))
    local = [tuple(map(tuple, p - off)) for p in proj]
    return Area(local[0], tuple(local[1:]), frame=frame, origin_lonlat=origin,
                offset_m=(float(off[0]), float(off[1])), name=name, source=source)


def area_from_mapping(data: Any, source: str = '') -> Area:
    """Return the area of a mapping: a local YAML polygon or :meth:`Area.to_dict`'s record.

    Keys: ``outer`` (required), ``holes``, ``name``, and for a plan's record ``frame``,
    ``origin_lonlat``, ``offset_m``, ``sha256`` (checked against the geometry).

    :raises AreaError: a missing or unknown key, bad rings, a hash that does not match.
    """
    where = source or 'area'
    if not isinstance(data, dict):
        raise AreaError(f'{where}: expected a mapping with "outer" (and "holes"), got '
                        f'{type(data).__name__}')
    known = {'outer', 'holes', 'name', 'frame', 'origin_lonlat', 'offset_m', 'sha256'}
    unknown = sorted(set(data) - known)
    if unknown:
        raise AreaError(f'{where}: unknown key(s) {unknown}; expected some of {sorted(known)}')
    if 'outer' not in data:
        raise AreaError(f'{where}: missing key "outer" (the boundary, [[x, y], ...] in m)')
    holes = data.get('holes') or []
    if not isinstance(holes, list):
        raise AreaError(f'{where}: holes: expected a list of rings')
    origin = data.get('origin_lonlat')
    area = Area(data['outer'], tuple(holes), frame=str(data.get('frame', 'local')),
                origin_lonlat=None if origin is None else tuple(origin),
                offset_m=tuple(data.get('offset_m', (0.0, 0.0))),
                name=str(data.get('name', '')), source=source)
    claim = data.get('sha256')
    if claim and claim != area.sha256:
        raise AreaError(f'{where}: the geometry hashes to {area.sha256[:16]}..., the record says '
                        f'{str(claim)[:16]}...; the area was altered')
    return area


def load_area(path: str | os.PathLike, frame: str = 'enu') -> Area:
    """Read an area file: GeoJSON (``.geojson``, ``.json``) or a local YAML polygon.

    :param frame: the metric frame of a GeoJSON area (``'enu'`` or ``'utm'``).
    :raises FileNotFoundError: the file does not exist.
    :raises AreaError: the file is malformed or the geometry is invalid (named in the message).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'area file not found: {path}')
    text = path.read_text(errors='replace')
    if path.suffix.lower() in ('.geojson', '.json'):
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as e:
            raise AreaError(f'{path}: not valid JSON (line {e.lineno}): {e.msg}') from e
        return area_from_geojson(obj, frame=frame, source=str(path))
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise AreaError(f'{path}: not valid YAML: {str(e).splitlines()[0]}') from e
    if isinstance(data, dict) and data.get('type') in ('Polygon', 'Feature', 'FeatureCollection'):
        return area_from_geojson(data, frame=frame, source=str(path))
    return area_from_mapping(data, source=str(path))


def regular_polygon(radius_m: float, n: int = 72, centre: tuple[float, float] | None = None,
                    name: str = '') -> Area:
    """Return a circle of ``radius_m`` as an ``n``-gon (a skid pad), by default at ``(r, r)``."""
    cx, cy = centre if centre is not None else (radius_m, radius_m)
    ang = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return Area(tuple(zip(cx + radius_m * np.cos(ang), cy + radius_m * np.sin(ang),
                          strict=True)), name=name)
