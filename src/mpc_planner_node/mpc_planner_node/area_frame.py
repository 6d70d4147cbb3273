"""The area's own frame: the rigid motion that puts a test area into its canonical pose.

The vehicle model is invariant under rotations and translations, the paper's formulation is
not: its position bounds and adaptive weights are those of an axis-aligned rectangle.  So the
planner plans in the area's own frame (:func:`mpc_planner_node.planner.plan_reference`):

* **canonical pose**: the long side of the area's minimum-area bounding rectangle
  (``shapely.minimum_rotated_rectangle``) along x, the bounding box starting at ``(0, 0)``.
  A rectangle turned by any angle becomes the axis-aligned rectangle, which takes the paper's
  box bounds and weights exactly;
* **identity** when the area is already in that pose's orientation: its axis-aligned bounding
  box is a minimum-area rectangle (within 1e-9) that is at least as long along x as along y
  (the paper's rectangle, an axis-aligned L, a U, a rectangle with a no-go island), or the
  orientation is ill-defined (a nearly square minimum rectangle, aspect <= 1.05, that the
  bounding box exceeds by at most 1 %: a skid pad's polygon).  Plans on such areas stay bit for
  bit what they were (no translation either);
* ``canonical = R(-angle) p + offset``; back: ``p = R(angle) (canonical - offset)``, heading
  ``psi + angle``.  Speeds, accelerations, curvature and steering are body-frame: unchanged.

Coordinates of the canonical area within 1 micrometre of its bounding box are put onto it, so
that a rectangle that went through a WGS84 survey (1e-7 m of projection noise) is an exact
axis-aligned rectangle there (:meth:`road2track_core.area.Area.is_axis_aligned_rectangle`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from road2track_core.area import Area
from road2track_core.vehicle import IPSI, IX, IY

__all__ = ['AreaFrame', 'canonical_transform']

#: relative excess of the bounding box's area over the minimum rectangle's still "axis-aligned"
AXIS_ALIGNED_REL = 1e-9
#: a minimum rectangle this close to a square has no meaningful long axis ...
ROUND_ASPECT = 1.05
#: ... when the bounding box exceeds it by at most this much (relative area)
ROUND_REL = 0.01
#: canonical coordinates this close to the bounding box are put onto it [m]
SNAP_M = 1e-6


def _cos_sin(angle: float) -> tuple[float, float]:
    """``(cos, sin)`` of ``angle``, exact at multiples of 90 degrees."""
    quarter = angle / (0.5 * math.pi)
    if quarter == round(quarter):
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(quarter)) % 4]
    return math.cos(angle), math.sin(angle)


def canonical_transform(area: Area) -> tuple[float, tuple[float, float]]:
    """Return ``(angle [rad], offset (x, y) [m])`` of the area's canonical pose (module doc).

    ``(0.0, (0.0, 0.0))`` exactly for an area already in the canonical orientation.
    """
    import shapely

    rect = np.asarray(shapely.minimum_rotated_rectangle(area.polygon).exterior.coords)
    e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
    l1, l2 = float(np.hypot(*e1)), float(np.hypot(*e2))
    long_edge = e1 if l1 >= l2 else e2
    long_m, short_m = max(l1, l2), min(l1, l2)
    x0, y0, x1, y1 = area.bounds
    w, h = x1 - x0, y1 - y0
    a_min, a_box = long_m * short_m, w * h
    if a_box <= a_min * (1.0 + AXIS_ALIGNED_REL):
        if w >= h:
            return 0.0, (0.0, 0.0)
        angle = 0.5 * math.pi                 # long side along y: a quarter turn
    elif long_m <= ROUND_ASPECT * short_m and a_box <= a_min * (1.0 + ROUND_REL):
        return 0.0, (0.0, 0.0)
    else:
        angle = math.atan2(float(long_edge[1]), float(long_edge[0]))
        if angle <= -0.5 * math.pi:           # the long axis, not its direction: (-90, 90]
            angle += math.pi
        elif angle > 0.5 * math.pi:
            angle -= math.pi
    c, s = _cos_sin(angle)
    ring = np.asarray(area.outer)
    xr = c * ring[:, 0] + s * ring[:, 1]      # R(-angle) p
    yr = -s * ring[:, 0] + c * ring[:, 1]
    return angle, (-float(xr.min()), -float(yr.min()))


@dataclass(frozen=True)
class AreaFrame:
    """The rigid motion into an area's canonical pose: ``R(-angle) p + offset``.

    Build it with :meth:`of`; the default is the identity.
    """

    angle_rad: float = 0.0
    offset_m: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def of(cls, area: Area) -> AreaFrame:
        """Return the frame of ``area`` (:func:`canonical_transform`)."""
        angle, offset = canonical_transform(area)
        return cls(angle, offset)

    @property
    def is_identity(self) -> bool:
        """True when the canonical pose is the area's own (nothing is transformed)."""
        return self.angle_rad == 0.0 and self.offset_m == (0.0, 0.0)

    def to_canonical(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return the canonical coordinates of points ``(x, y)`` of the area's frame."""
        c, s = _cos_sin(self.angle_rad)
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return c * x + s * y + self.offset_m[0], -s * x + c * y + self.offset_m[1]

    def from_canonical(self, xc: Any, yc: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return the area-frame coordinates of canonical points (the inverse motion)."""
        c, s = _cos_sin(self.angle_rad)
        u = np.asarray(xc, dtype=float) - self.offset_m[0]
        v = np.asarray(yc, dtype=float) - self.offset_m[1]
        return c * u - s * v, s * u + c * v

    def psi_to_canonical(self, psi: Any) -> np.ndarray:
        """Return canonical headings [rad] of area-frame ones, wrapped to ``[-pi, pi]``."""
        p = np.asarray(psi, dtype=float) - self.angle_rad
        return np.arctan2(np.sin(p), np.cos(p))

    def psi_from_canonical(self, psi_c: Any) -> np.ndarray:
        """Return area-frame headings [rad] of canonical ones, wrapped to ``[-pi, pi]``."""
        p = np.asarray(psi_c, dtype=float) + self.angle_rad
        return np.arctan2(np.sin(p), np.cos(p))

    def area(self, area: Area) -> Area:
        """Return ``area`` in its canonical pose (local frame, same name and source)."""
        if self.is_identity:
            return area
        rings = [self._ring(r) for r in (area.outer, *area.holes)]
        allp = np.vstack(rings)
        hi = allp.max(axis=0)
        snapped = []
        for r in rings:
            for j, top in ((0, hi[0]), (1, hi[1])):
                r[np.abs(r[:, j]) <= SNAP_M, j] = 0.0
                r[np.abs(r[:, j] - top) <= SNAP_M, j] = top
            snapped.append(tuple(map(tuple, r)))
        return Area(snapped[0], tuple(snapped[1:]), name=area.name, source=area.source)

    def _ring(self, ring: Any) -> np.ndarray:
        a = np.asarray(ring, dtype=float)
        return np.column_stack(self.to_canonical(a[:, 0], a[:, 1]))

    def pose_to_canonical(self, state: Any) -> tuple[float, ...]:
        """Return a state ``[X, Y, vx, vy, psi, ...]`` with position and heading canonical."""
        out = [float(v) for v in state]
        if self.is_identity:
            return tuple(out)
        x, y = self.to_canonical(out[IX], out[IY])
        out[IX], out[IY] = float(x), float(y)
        out[IPSI] = float(self.psi_to_canonical(out[IPSI]))
        return tuple(out)

    def pose_from_canonical(self, state: Any) -> tuple[float, ...]:
        """Return a canonical state ``[X, Y, vx, vy, psi, ...]`` in the area's frame."""
        out = [float(v) for v in state]
        if self.is_identity:
            return tuple(out)
        x, y = self.from_canonical(out[IX], out[IY])
        out[IX], out[IY] = float(x), float(y)
        out[IPSI] = float(self.psi_from_canonical(out[IPSI]))
        return tuple(out)

    def states_from_canonical(self, states: np.ndarray) -> np.ndarray:
        """Return canonical plan states (``n x 8``) in the area's frame.

        The heading gets ``+ angle`` without wrapping (it stays continuous, as the states'
        heading is); the plan wraps it.
        """
        out = np.array(states, dtype=float, copy=True)
        if self.is_identity:
            return out
        out[:, IX], out[:, IY] = self.from_canonical(out[:, IX], out[:, IY])
        out[:, IPSI] += self.angle_rad
        return out
