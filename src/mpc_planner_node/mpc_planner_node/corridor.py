"""The convex local corridor of a polygonal test area, per predicted point (no ROS, no CasADi).

The paper's position constraints are the rectangle's edges; a polygon with no-go zones is not
convex, so a QP cannot hold it.  At every MPC step the planner takes the previous (shifted) RTI
iterate and, at each predicted point ``p``, picks up to :data:`SLOTS` half-planes
``n . x >= n . q`` from the nearest boundary points ``q`` (outer ring and holes alike):

1. the nearest edge of all: ``q`` its closest point to ``p``, ``n = (p - q) / |p - q|``
   (flipped if ``p`` is outside the drivable area; the edge's own inward normal when ``p``
   is on it);
2. then, repeatedly, the nearest edge that the half-planes chosen so far do not already cut
   off (an edge lies beyond a half-plane when both its ends do).

Each half-plane contains ``p`` and leaves every point of its edge on or beyond its line (the
projection property), so their intersection is a convex set around ``p`` that no chosen edge
enters; within the distance of the nearest edge not chosen it lies wholly inside the area.  The
QP constrains stage ``k`` with ``n . p_k >= n . q + margin``: linear, so the problem stays a QP,
and on a convex polygon with at most :data:`SLOTS` edges (the paper's rectangle) the corridor is
exactly the polygon.

Each half-plane also carries what the adaptive weights need (and whether it counts in them:
one of several almost parallel half-planes, the nearest segments of a curved edge, counts
once, :data:`SAME_DIRECTION_DEG`) (see :mod:`mpc_planner_node.ocp`):
the local half-width ``h`` (half the free length of the ray from the edge along its inward
normal, at the nearest point: on the paper's rectangle 87.5 m and 35 m, the normalisation
``X_c``, ``Y_c`` of the paper) and the
position weight ``w = w_X (n . a)^2 + w_Y (n . b)^2`` (``a``, ``b``: the area's long and short
axes), so on the rectangle the weights are the paper's.
"""

from __future__ import annotations

import numpy as np

__all__ = ['SLOTS', 'HP_ROWS', 'Corridor']

#: Half-planes per predicted point.
SLOTS = 4
#: Rows of the per-stage parameter: ``[n_x (SLOTS), n_y, c, h, w, s]``.
HP_ROWS = 6 * SLOTS
#: A half-plane whose normal is within this angle of an earlier one's constrains, but does not
#: count again in the adaptive weights (``s = 0``): on a curved edge the nearest few segments
#: are almost parallel, and each would otherwise repeat the edge's pull and its damping.
SAME_DIRECTION_DEG = 45.0
#: An unused slot repeats the first half-plane this far [m] behind it: its row never binds,
#: its weights vanish, and the QP sees no huge numbers (a -1e6 bound made HPIPM return NaN).
UNUSED_BACK_M = 1000.0


#: Candidate edges per point (the nearest ones) the greedy choice looks at.
CANDIDATES = 12
#: Samples per edge of the precomputed local half-width.
WIDTH_SAMPLES = 17


class Corridor:
    """Half-plane corridors of one area (see the module docstring).

    The local half-width ``h`` of each edge is precomputed at :data:`WIDTH_SAMPLES` points
    along it (the ray along the edge's inward normal) and looked up at the nearest point, so a
    step costs one point-to-edge distance matrix and a few operations on the nearest
    :data:`CANDIDATES` edges of each point.

    :param segments: the area's edges, rows ``[x0, y0, x1, y1]`` with the free side on the
        left (:attr:`road2track_core.area.Area.segments`).
    :param axis: the unit long axis of the area (:meth:`road2track_core.area.Area.principal_axis`).
    :param w_long: ``w_c,X`` of the paper, the weight across the short sides.
    :param w_short: ``w_c,Y``, the weight across the long sides.
    """

    def __init__(self, segments: np.ndarray, axis: tuple[float, float], w_long: float,
                 w_short: float) -> None:
        s = np.asarray(segments, dtype=float)
        self.a = s[:, :2]
        self.d = s[:, 2:] - s[:, :2]
        self.b = s[:, 2:]
        self.len2 = np.maximum(np.einsum('ij,ij->i', self.d, self.d), 1e-18)
        nrm = np.sqrt(self.len2)
        self.left = np.column_stack([-self.d[:, 1], self.d[:, 0]]) / nrm[:, None]
        self.axis = np.asarray(axis, dtype=float)
        self.w_long, self.w_short = float(w_long), float(w_short)
        span = np.ptp(np.vstack([self.a, self.b]), axis=0)
        self.far = float(np.hypot(*span))
        self.width = self._widths()

    def _widths(self) -> np.ndarray:
        """Return the half free length along the inward normal, ``E x WIDTH_SAMPLES`` [m]."""
        ne = len(self.a)
        t = np.linspace(0.0, 1.0, WIDTH_SAMPLES)
        # sample just inside the ends, so a ray from a corner does not graze the next edge
        t = np.clip(t, 1e-3, 1 - 1e-3)
        q = self.a[:, None, :] + t[None, :, None] * self.d[:, None, :]
        n = np.repeat(self.left, WIDTH_SAMPLES, axis=0)
        own = np.repeat(np.arange(ne), WIDTH_SAMPLES)
        return 0.5 * self._ray(q.reshape(-1, 2), n, own).reshape(ne, WIDTH_SAMPLES)

    def inside(self, p: np.ndarray) -> np.ndarray:
        """Even-odd test of points ``p`` (M x 2) against every ring: True in the drivable area."""
        ay, by = self.a[:, 1], self.b[:, 1]
        px, py = p[:, :1], p[:, 1:2]
        cross = (ay > py) != (by > py)
        with np.errstate(divide='ignore', invalid='ignore'):
            xint = self.a[:, 0] + (py - ay) * self.d[:, 0] / (by - ay)
        return (np.count_nonzero(cross & (px < xint), axis=1) % 2) == 1

    def _nearest(self, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """Return, per point, the nearest :data:`CANDIDATES` edges sorted by distance.

        ``(edge index, projection parameter, closest point, distance)``, each ``M x C``.
        """
        rel = p[:, None, :] - self.a[None, :, :]
        t = np.clip(np.einsum('mek,ek->me', rel, self.d) / self.len2, 0.0, 1.0)
        v = rel - t[..., None] * self.d[None]
        dist2 = np.einsum('mek,mek->me', v, v)
        ne = dist2.shape[1]
        if ne > CANDIDATES:
            idx = np.argpartition(dist2, CANDIDATES - 1, axis=1)[:, :CANDIDATES]
        else:
            idx = np.broadcast_to(np.arange(ne), dist2.shape)
        rows = np.arange(len(p))[:, None]
        order = np.argsort(dist2[rows, idx], axis=1)
        idx = idx[rows, order]
        tt = t[rows, idx]
        q = self.a[idx] + tt[..., None] * self.d[idx]
        return idx, tt, q, np.sqrt(dist2[rows, idx])

    def halfplanes(self, p: np.ndarray) -> np.ndarray:
        """Return the corridor parameters of the points ``p`` (M x 2): shape ``(HP_ROWS, M)``.

        Every candidate's half-plane and which candidates lie beyond it are computed at once;
        the greedy choice then only walks the ``M x C`` masks (:meth:`_choose`).
        """
        p = np.asarray(p, dtype=float)
        m = len(p)
        idx, tt, q, dist = self._nearest(p)
        sign = np.where(self.inside(p), 1.0, -1.0)
        far = dist > 1e-9
        scale = np.where(far, sign[:, None] / np.where(far, dist, 1.0), 0.0)
        nx = np.where(far, (p[:, None, 0] - q[..., 0]) * scale, self.left[idx, 0])
        ny = np.where(far, (p[:, None, 1] - q[..., 1]) * scale, self.left[idx, 1])
        c = nx * q[..., 0] + ny * q[..., 1] + 1e-9
        # beyond[m, i, k]: candidate k's edge lies wholly beyond candidate i's half-plane
        ea, eb = self.a[idx], self.b[idx]                              # M x C x 2
        n3x, n3y, c3 = nx[:, :, None], ny[:, :, None], c[:, :, None]
        beyond = ((n3x * ea[:, None, :, 0] + n3y * ea[:, None, :, 1] <= c3)
                  & (n3x * eb[:, None, :, 0] + n3y * eb[:, None, :, 1] <= c3))
        cols, ok = self._choose(beyond)
        rows = np.arange(m)[:, None]
        nxs, nys, cs = nx[rows, cols], ny[rows, cols], c[rows, cols] - 1e-9
        e = idx[rows, cols]
        h = self.width[e, np.rint(tt[rows, cols] * (WIDTH_SAMPLES - 1)).astype(int)]
        ax_, ay_ = self.axis
        w = (self.w_long * (nxs * ax_ + nys * ay_) ** 2
             + self.w_short * (nys * ax_ - nxs * ay_) ** 2)
        share = self._shares(nxs, nys, ok)
        out = np.stack([nxs, nys, cs, h, w, share])                     # 6 x M x SLOTS
        unused = np.stack([nxs[:, 0], nys[:, 0], cs[:, 0] - UNUSED_BACK_M, np.ones(m),
                           np.zeros(m), np.zeros(m)])
        out = np.where(ok[None], out, unused[..., None])
        return out.transpose(0, 2, 1).reshape(HP_ROWS, m)

    @staticmethod
    def _choose(beyond: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the chosen candidate per slot (``M x SLOTS``) and whether the slot is used.

        Slot ``j`` takes the nearest candidate that no earlier choice cuts off (``beyond``).
        """
        m, nc = beyond.shape[:2]
        avail = np.ones((m, nc), dtype=bool)
        rows = np.arange(m)
        cols = np.zeros((m, SLOTS), dtype=int)
        ok = np.zeros((m, SLOTS), dtype=bool)
        for j in range(SLOTS):
            col = np.argmax(avail, axis=1)
            ok[:, j] = avail[rows, col]
            if not ok[:, j].any():
                break
            cols[:, j] = col
            avail &= ~beyond[rows, col]
            avail[rows, col] = False
        return cols, ok

    @staticmethod
    def _shares(nx: np.ndarray, ny: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """Return per slot 1 if it counts in the adaptive weights, else 0 (``M x SLOTS``).

        A used slot counts unless its normal is within :data:`SAME_DIRECTION_DEG` of an
        earlier slot's that counts.
        """
        cos_same = np.cos(np.radians(SAME_DIRECTION_DEG))
        share = ok.astype(float)
        for j in range(1, SLOTS):
            dots = nx[:, :j] * nx[:, j:j + 1] + ny[:, :j] * ny[:, j:j + 1]
            same = ((dots > cos_same) & (share[:, :j] > 0)).any(axis=1)
            share[same, j] = 0.0
        return share

    def _ray(self, q: np.ndarray, n: np.ndarray, own: np.ndarray) -> np.ndarray:
        """Return the free length [m] of the rays ``q + s n`` (s > 0) to the next edge."""
        rel = self.a[None, :, :] - q[:, None, :]
        den = n[:, None, 0] * self.d[None, :, 1] - n[:, None, 1] * self.d[None, :, 0]
        with np.errstate(divide='ignore', invalid='ignore'):
            s = (rel[..., 0] * self.d[None, :, 1] - rel[..., 1] * self.d[None, :, 0]) / den
            u = (rel[..., 0] * n[:, None, 1] - rel[..., 1] * n[:, None, 0]) / den
        hit = (np.abs(den) > 1e-12) & (u >= 0) & (u <= 1) & (s > 1e-6)
        hit[np.arange(len(q)), own] = False
        s = np.where(hit, s, np.inf)
        length = s.min(axis=1)
        return np.where(np.isfinite(length), length, self.far)
