"""The track plan: one type, its canonical hash and its message form (no ROS).

A :class:`TrackPlan` is a constant-rate sequence of points (``t, X, Y, psi, v, ax, ay,
curvature, stop``; SI units, track frame: origin at the lower-left corner, X along the long
side).  Every package that holds a plan holds this type: the planner writes it, the bridge
streams it, the report reads the generated case from it.

**Columns.** :data:`COLUMNS` is the one list of the point columns: the ``PlanPoint`` field name
and the CSV column name of each, in order.  :data:`POINT_FIELDS` and the plan files'
``CSV_COLUMNS`` (:mod:`road2track_core.io.plan_files`) are read from it.

**SHA-256.** :attr:`TrackPlan.sha256` is the hex SHA-256 of the canonical byte form of the
points: for each point in order, the eight numbers ``t_s, x_m, y_m, psi_rad, v_mps, ax_mps2,
ay_mps2, curvature_1pm`` as IEEE-754 float64 little-endian (``-0.0`` written as ``+0.0``),
then ``stop`` as one byte (0 or 1): 65 bytes per point, no header.  Anyone holding the points
(e.g. from a received ``Plan`` message) recomputes it with :func:`points_sha256`; ``plan_id``
and ``ts_s`` are not part of it.  :attr:`TrackPlan.declared_sha256` is what the plan's source
claimed (a message's ``sha256`` field, a file's metadata); :meth:`TrackPlan.verified` checks
the claim.

**Area.** :attr:`TrackPlan.area` is the test area the plan was made for.

**Files.** The plan file format, both forms (CSV and MCAP) with their metadata record, is
:mod:`road2track_core.io.plan_files`, and only there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import hashlib
import re
from typing import Any

import numpy as np

from road2track_core.area import Area, paper_rectangle
from road2track_core.errors import PlanError

#: The point columns, in order: ``(PlanPoint field, CSV column)``.
COLUMNS = (('t_s', 't'), ('x_m', 'X'), ('y_m', 'Y'), ('psi_rad', 'psi'), ('v_mps', 'v'),
           ('ax_mps2', 'ax'), ('ay_mps2', 'ay'), ('curvature_1pm', 'curvature'),
           ('stop', 'stop'))
#: The ``PlanPoint`` field names (the last, ``stop``, is a bool; the others float64).
POINT_FIELDS = tuple(f for f, _ in COLUMNS)
#: The float columns, in hash order.
FLOAT_FIELDS = POINT_FIELDS[:-1]
_HEX64 = re.compile(r'^[0-9a-f]{64}$')


def points_sha256(t_s, x_m, y_m, psi_rad, v_mps, ax_mps2, ay_mps2, curvature_1pm, stop) -> str:
    """Return the hex SHA-256 of the canonical point bytes (module docstring)."""
    cols = [np.asarray(a, dtype='<f8') + 0.0 for a in
            (t_s, x_m, y_m, psi_rad, v_mps, ax_mps2, ay_mps2, curvature_1pm)]
    n = len(cols[0])
    rec = np.zeros(n, dtype=[(f, '<f8') for f in FLOAT_FIELDS] + [('stop', 'u1')])
    for f, c in zip(FLOAT_FIELDS, cols, strict=True):
        rec[f] = c
    rec['stop'] = np.asarray(stop, dtype=bool).astype('u1')
    return hashlib.sha256(rec.tobytes()).hexdigest()


def parse_sha256(value: str | None, where: str) -> str:
    """Return ``value`` as 64 lower-case hex digits, or '' for '' / None.

    :param where: what the value is, for the error message (e.g. ``plan.expected_sha256``).
    :raises PlanError: anything else.
    """
    v = (value or '').strip().lower()
    if v and not _HEX64.match(v):
        raise PlanError(f'{where}: expected 64 hex digits (a SHA-256), got {value!r}')
    return v


@dataclass(frozen=True)
class TrackPlan:
    """A plan on a constant time grid (see the module docstring).

    :param extras: additional per-point columns for the CSV (e.g. the reference), not hashed.
    :param declared_sha256: the SHA-256 the plan's source declared ('' = none); not checked
        here (:meth:`verified` does).
    :param source: where the plan was read from (a file, a topic), for messages; not hashed.
    :param area: the test area the plan was made for (:mod:`road2track_core.area`); not in the
        point hash, it has its own (``area_sha256`` in the file's metadata).
    :raises PlanError: arrays of different lengths, non-finite values, or a time grid that
        is not ``t_s[0] + i * ts_s``.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    psi_rad: np.ndarray
    v_mps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    curvature_1pm: np.ndarray
    stop: np.ndarray
    ts_s: float
    plan_id: str = 'plan'
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    declared_sha256: str = ''
    source: str = ''
    area: Area | None = None

    def __post_init__(self) -> None:
        n = len(np.asarray(self.t_s))
        if n < 1:
            raise PlanError(f'plan {self.plan_id!r} has no points; a plan needs at least one')
        for f in FLOAT_FIELDS:
            arr = np.asarray(getattr(self, f), dtype=float).copy()
            if arr.shape != (n,):
                raise PlanError(f'plan {f}: expected {n} values, got shape {arr.shape}')
            if not np.all(np.isfinite(arr)):
                raise PlanError(f'plan {f}: non-finite value at index '
                                f'{int(np.argmax(~np.isfinite(arr)))}')
            arr.setflags(write=False)
            object.__setattr__(self, f, arr)
        stop = np.asarray(self.stop).astype(bool).copy()
        if stop.shape != (n,):
            raise PlanError(f'plan stop: expected {n} values, got shape {stop.shape}')
        stop.setflags(write=False)
        object.__setattr__(self, 'stop', stop)
        ts = self.ts_s
        if isinstance(ts, bool) or not isinstance(ts, (int, float, np.floating)) or not ts > 0:
            raise PlanError(f'plan ts_s: expected > 0 s, got {self.ts_s!r}')
        object.__setattr__(self, 'ts_s', float(ts))
        grid = self.t_s[0] + np.arange(n) * self.ts_s
        if n > 1 and np.max(np.abs(self.t_s - grid)) > 1e-6:
            i = int(np.argmax(np.abs(self.t_s - grid)))
            raise PlanError(f'plan t_s: expected a constant {self.ts_s:g} s grid, point {i} '
                            f'is at {self.t_s[i]:.6f} s instead of {grid[i]:.6f} s')
        extras = {}
        for k, v in dict(self.extras).items():
            arr = np.asarray(v, dtype=float)
            if arr.shape != (n,):
                raise PlanError(f'plan extra column {k!r}: expected {n} values')
            extras[str(k)] = arr
        object.__setattr__(self, 'extras', extras)
        object.__setattr__(self, 'plan_id', str(self.plan_id))
        declared = str(self.declared_sha256 or '').strip().lower()
        object.__setattr__(self, 'declared_sha256', declared)
        object.__setattr__(self, 'source', str(self.source))

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last point [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    @cached_property
    def sha256(self) -> str:
        """Hex SHA-256 over the canonical point data (module docstring; computed once)."""
        return points_sha256(*(getattr(self, f) for f in FLOAT_FIELDS), self.stop)

    @property
    def hash32(self) -> int:
        """The first 32 bits of :attr:`sha256` (the bridge sends them in its heartbeat)."""
        return int(self.sha256[:8], 16)

    @property
    def test_area(self) -> Area:
        """The area the plan was made for: :attr:`area`, or the paper's rectangle if none."""
        return self.area if self.area is not None else paper_rectangle()

    @property
    def area_sha256(self) -> str:
        """The SHA-256 of :attr:`area` as the plan's file and message carry it ('': none)."""
        return self.area.sha256 if self.area is not None else ''

    @property
    def yaw_rate_rps(self) -> np.ndarray:
        """The yaw rate of the plan ``v * curvature`` [rad/s]."""
        return self.v_mps * self.curvature_1pm

    def verified(self) -> TrackPlan:
        """Return the plan if its points hash to :attr:`declared_sha256` (or none is declared).

        :raises PlanError: the declared hash differs from the points' hash.
        """
        if self.declared_sha256 and self.declared_sha256 != self.sha256:
            where = self.source or f'plan {self.plan_id!r}'
            raise PlanError(f'{where}: the points hash to {self.sha256}, the file says '
                            f'{self.declared_sha256}; the plan was altered or corrupted')
        return self

    def point(self, i: int) -> dict[str, Any]:
        """Return point ``i`` as a ``PlanPoint`` field dict."""
        d = {f: float(getattr(self, f)[i]) for f in FLOAT_FIELDS}
        d['stop'] = bool(self.stop[i])
        return d


def plan_to_msg_dict(plan: TrackPlan, stamp_s: float = 0.0) -> dict[str, Any]:
    """Return ``plan`` as a ``road2track_interfaces/msg/Plan`` field dict (for MCAP or rclpy)."""
    ns = int(round(stamp_s * 1e9))
    return {
        'header': {'stamp': {'sec': ns // 1_000_000_000, 'nanosec': ns % 1_000_000_000},
                   'frame_id': 'track'},
        'plan_id': plan.plan_id,
        'sha256': plan.sha256,
        'area_sha256': plan.area_sha256,  # '': the paper's rectangle
        'ts_s': plan.ts_s,
        'points': [plan.point(i) for i in range(len(plan))],
    }


def plan_from_points(points: list[Any], ts_s: float, plan_id: str = 'plan',
                     declared_sha256: str = '', source: str = '') -> TrackPlan:
    """Build a plan from ``PlanPoint``-like objects or dicts (the hash claim is not checked).

    A ``Plan`` message ``m`` (rclpy or decoded from MCAP) becomes a plan with
    ``plan_from_points(m.points, m.ts_s, m.plan_id, m.sha256)``; call :meth:`TrackPlan.verified`
    to refuse one whose points do not hash to its ``sha256``.

    :raises PlanError: no points, non-finite values, a broken time grid.
    """
    def get(p: Any, f: str) -> Any:
        return p[f] if isinstance(p, dict) else getattr(p, f)

    points = list(points)
    cols = {f: np.array([get(p, f) for p in points], dtype=float) for f in FLOAT_FIELDS}
    stop = np.array([bool(get(p, 'stop')) for p in points], dtype=bool)
    return TrackPlan(**cols, stop=stop, ts_s=ts_s, plan_id=plan_id,
                     declared_sha256=declared_sha256, source=source)
