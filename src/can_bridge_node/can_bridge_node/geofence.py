"""The bridge's geofence on a test area: outer ring, no-go zones and margin (no ROS).

A :class:`Geofence` answers, for one :class:`road2track_core.area.Area` and a margin, whether a
point may be streamed (at least ``margin_m`` inside the outer ring and outside every no-go
zone) and whether a reported vehicle position is acceptable (at most a tolerance outside the
drivable area).  The answer is exact (the signed distance to the nearest edge, holes included,
:meth:`Area.edge_distance`); a prepared shapely polygon that lies inside the admitted region
answers most points in about 2 µs first, so the checks cost little at the streaming and state
rates.  Without an area (:class:`~can_bridge_node.safety.SafetyLimits` ``area=None``) the bridge
keeps its axis-aligned box check.
"""

from __future__ import annotations

import math
from typing import Any

import shapely

from road2track_core.area import Area

#: segments per quarter circle of the fast regions' rounded corners
QUAD_SEGS = 16
#: a chord of such an arc of radius r lies at least r * CHORD from its centre
CHORD = math.cos(math.pi / (4 * QUAD_SEGS))


def _fast_region(area: Area, clearance_m: float) -> Any:
    """A prepared polygon inside ``{p: edge distance(p) >= clearance_m}`` (None if empty).

    shapely approximates the rounded corners of a buffer by chords between points on the exact
    arc, so the buffer is taken a little wider inward (and not outward at all): every point of
    the polygon returned has at least ``clearance_m`` to every edge.
    """
    if clearance_m > 0:
        region = area.polygon.buffer(-clearance_m / CHORD, quad_segs=QUAD_SEGS)
    elif clearance_m < 0:
        region = area.polygon.buffer(-clearance_m, quad_segs=QUAD_SEGS)
    else:
        region = area.polygon
    if region.is_empty:
        return None
    shapely.prepare(region)
    return region


class Geofence:
    """Where on ``area`` a point may be streamed and the vehicle may be (module docstring).

    :param area: the test area.
    :param margin_m: distance every streamed point keeps from every edge [m].
    :param tol_m: round-off admitted on the margin (solver, frame quantisation) [m].
    """

    def __init__(self, area: Area, margin_m: float, tol_m: float) -> None:
        self.area = area
        self.margin_m = float(margin_m)
        self._need = self.margin_m - float(tol_m)
        self._fast = _fast_region(area, self._need)
        self._pose_fast: dict[float, Any] = {}

    def clearance(self, x: float, y: float) -> float:
        """Signed distance [m] of ``(x, y)`` to the nearest edge (negative: not drivable)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return -math.inf
        return float(self.area.edge_distance(x, y)[0])

    def admits(self, x: float, y: float) -> bool:
        """True when ``(x, y)`` keeps the margin inside the outer ring and out of the holes."""
        if self._fast is not None and shapely.contains_xy(self._fast, x, y):
            return True
        return self.clearance(x, y) >= self._need

    def pose_ok(self, x: float, y: float, tol_m: float) -> bool:
        """True when a vehicle at ``(x, y)`` is at most ``tol_m`` outside the drivable area."""
        fast = self._pose_fast.get(tol_m)
        if fast is None:
            fast = self._pose_fast[tol_m] = _fast_region(self.area, -tol_m)
        if shapely.contains_xy(fast, x, y):
            return True
        return self.clearance(x, y) >= -tol_m

    def where(self, x: float, y: float) -> str:
        """Say where ``(x, y)`` is: outside the area, in no-go zone k, or how near an edge."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return 'not a finite position'
        if not shapely.contains_xy(shapely.Polygon(self.area.outer), x, y):
            return f'outside the area by {-self.clearance(x, y):.3f} m'
        for k, hole in enumerate(self.area.holes, 1):
            if shapely.intersects_xy(shapely.Polygon(hole), x, y):
                return f'inside no-go zone {k}'
        return f'{self.clearance(x, y):.3f} m from the nearest edge'

    def describe(self) -> str:
        """Name the area for messages: its name (if any) and its hash prefix."""
        name = f'{self.area.name} ' if self.area.name else ''
        return f'area {name}{self.area.sha256[:12]}'
