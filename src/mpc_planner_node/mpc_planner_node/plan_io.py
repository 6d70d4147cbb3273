"""The track plan, its canonical hash, and its files (MCAP and CSV).

A :class:`TrackPlan` is a constant-rate sequence of points (``t, X, Y, psi, v, ax, ay,
curvature, stop``; SI units, track frame: origin at the lower-left corner, X along the long
side).

**SHA-256.** :attr:`TrackPlan.sha256` is the hex SHA-256 of the canonical byte form of the
points: for each point in order, the eight numbers ``t_s, x_m, y_m, psi_rad, v_mps, ax_mps2,
ay_mps2, curvature_1pm`` as IEEE-754 float64 little-endian (``-0.0`` written as ``+0.0``),
then ``stop`` as one byte (0 or 1): 65 bytes per point, no header.  Anyone holding the points
(e.g. from a received ``Plan`` message) recomputes it with :func:`points_sha256`; ``plan_id``
and ``ts_s`` are not part of it.

**MCAP** (:func:`save_plan`): one ``road2track_interfaces/msg/Plan`` message on topic ``plan``
and a metadata record ``road2track.plan`` with ``plan_id``, ``sha256``, ``ts_s``, ``n_points``,
``duration_s``, ``created_utc``, ``config`` (the planner YAML), ``references`` (JSON list) and
``stats`` (JSON).  **CSV** (:func:`save_plan_csv`): ``#``-comment lines with the same metadata,
then the columns ``t, X, Y, psi, v, ax, ay, curvature, stop`` and any extra columns, written with
17 significant digits so that the hash survives the round trip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import datetime as _dt
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from mpc_planner_node.model import Error

PLAN_TOPIC = 'plan'
PLAN_TYPE = 'road2track_interfaces/msg/Plan'
METADATA_NAME = 'road2track.plan'
FLOAT_FIELDS = ('t_s', 'x_m', 'y_m', 'psi_rad', 'v_mps', 'ax_mps2', 'ay_mps2', 'curvature_1pm')
CSV_COLUMNS = ('t', 'X', 'Y', 'psi', 'v', 'ax', 'ay', 'curvature', 'stop')
_CSV_TO_FIELD = dict(zip(CSV_COLUMNS, FLOAT_FIELDS + ('stop',), strict=True))


class PlanFileError(Error, ValueError):
    """A plan file is malformed, inconsistent or fails its hash check."""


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


@dataclass(frozen=True)
class TrackPlan:
    """A plan on a constant time grid (see the module docstring).

    :param extras: additional per-point columns for the CSV (e.g. the reference), not hashed.
    :raises PlanFileError: arrays of different lengths, non-finite values, or a time grid that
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

    def __post_init__(self) -> None:
        n = len(np.asarray(self.t_s))
        if n < 1:
            raise PlanFileError('a plan needs at least one point')
        for f in FLOAT_FIELDS:
            arr = np.asarray(getattr(self, f), dtype=float).copy()
            if arr.shape != (n,):
                raise PlanFileError(f'plan {f}: expected {n} values, got shape {arr.shape}')
            if not np.all(np.isfinite(arr)):
                raise PlanFileError(f'plan {f}: non-finite value at index '
                                    f'{int(np.argmax(~np.isfinite(arr)))}')
            arr.setflags(write=False)
            object.__setattr__(self, f, arr)
        stop = np.asarray(self.stop).astype(bool).copy()
        if stop.shape != (n,):
            raise PlanFileError(f'plan stop: expected {n} values, got shape {stop.shape}')
        stop.setflags(write=False)
        object.__setattr__(self, 'stop', stop)
        if not (isinstance(self.ts_s, (int, float)) and self.ts_s > 0):
            raise PlanFileError(f'plan ts_s: expected > 0 s, got {self.ts_s!r}')
        object.__setattr__(self, 'ts_s', float(self.ts_s))
        grid = self.t_s[0] + np.arange(n) * self.ts_s
        if n > 1 and np.max(np.abs(self.t_s - grid)) > 1e-6:
            i = int(np.argmax(np.abs(self.t_s - grid)))
            raise PlanFileError(f'plan t_s: expected a constant {self.ts_s:g} s grid, point {i} '
                                f'is at {self.t_s[i]:.6f} s instead of {grid[i]:.6f} s')
        extras = {}
        for k, v in dict(self.extras).items():
            arr = np.asarray(v, dtype=float)
            if arr.shape != (n,):
                raise PlanFileError(f'plan extra column {k!r}: expected {n} values')
            extras[str(k)] = arr
        object.__setattr__(self, 'extras', extras)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last point [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def sha256(self) -> str:
        """Hex SHA-256 over the canonical point data (module docstring)."""
        return points_sha256(*(getattr(self, f) for f in FLOAT_FIELDS), self.stop)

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
        'ts_s': plan.ts_s,
        'points': [plan.point(i) for i in range(len(plan))],
    }


def plan_from_points(points: list[Any], ts_s: float, plan_id: str = 'plan',
                     sha256: str | None = None) -> TrackPlan:
    """Build a plan from ``PlanPoint``-like objects or dicts; check ``sha256`` if given.

    :raises PlanFileError: the points do not hash to ``sha256``.
    """
    def get(p: Any, f: str) -> Any:
        return p[f] if isinstance(p, dict) else getattr(p, f)

    cols = {f: np.array([get(p, f) for p in points], dtype=float) for f in FLOAT_FIELDS}
    stop = np.array([bool(get(p, 'stop')) for p in points], dtype=bool)
    plan = TrackPlan(**cols, stop=stop, ts_s=ts_s, plan_id=plan_id)
    if sha256 and plan.sha256 != sha256:
        raise PlanFileError(f'plan {plan_id!r}: the points hash to {plan.sha256}, the file says '
                            f'{sha256}; the plan was altered or corrupted')
    return plan


def _meta(plan: TrackPlan, config_yaml: str, references: list[str] | None,
          stats: dict | None) -> dict[str, str]:
    return {
        'plan_id': plan.plan_id, 'sha256': plan.sha256, 'ts_s': repr(plan.ts_s),
        'n_points': str(len(plan)), 'duration_s': f'{plan.duration_s:.3f}',
        'created_utc': _dt.datetime.now(_dt.UTC).isoformat(timespec='seconds'),
        'config': config_yaml, 'references': json.dumps(list(references or [])),
        'stats': json.dumps(stats or {}),
    }


#: QoS the planner offers the plan with (road2track_ros.qos.LATCHED), as written to plan files.
PLAN_QOS = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
            'durability': 'transient_local'}


def save_plan(plan: TrackPlan, path: str | os.PathLike, config_yaml: str = '',
              references: list[str] | None = None, stats: dict | None = None) -> Path:
    """Write ``plan`` as a suite MCAP file (module docstring) and return the path.

    The plan channel carries rosbag2's ``offered_qos_profiles`` metadata with the planner's
    latched QoS (reliable, transient local, depth 1), so a replayed plan is latched again.
    """
    from road2track_ros.mcap_io import Writer, qos_profiles_yaml

    path = Path(path)
    with Writer(path, metadata={METADATA_NAME: _meta(plan, config_yaml, references,
                                                      stats)}) as w:
        w.channel(PLAN_TOPIC, PLAN_TYPE, qos_profiles_yaml([PLAN_QOS]))
        w.write(PLAN_TOPIC, PLAN_TYPE, plan_to_msg_dict(plan), log_time_ns=0)
    return path


def save_plan_csv(plan: TrackPlan, path: str | os.PathLike, config_yaml: str = '',
                  references: list[str] | None = None, stats: dict | None = None) -> Path:
    """Write ``plan`` as CSV (module docstring) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = _meta(plan, config_yaml, references, stats)
    extra_names = list(plan.extras)
    cols = [plan.t_s, plan.x_m, plan.y_m, plan.psi_rad, plan.v_mps, plan.ax_mps2, plan.ay_mps2,
            plan.curvature_1pm, plan.stop.astype(int)] + [plan.extras[k] for k in extra_names]
    with open(path, 'w') as f:
        for key in ('plan_id', 'sha256', 'ts_s', 'n_points', 'duration_s', 'created_utc',
                    'references'):
            f.write(f'# {key}: {meta[key]}\n')
        f.write(','.join(list(CSV_COLUMNS) + extra_names) + '\n')
        for row in zip(*cols, strict=True):
            f.write(','.join(repr(int(v)) if i == 8 else repr(float(v))
                             for i, v in enumerate(row)) + '\n')
    return path


def _load_csv(path: Path) -> TrackPlan:
    meta: dict[str, str] = {}
    header = None
    rows = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            if line.startswith('#'):
                if ':' in line:
                    k, v = line[1:].split(':', 1)
                    meta[k.strip()] = v.strip()
                continue
            if header is None:
                header = [h.strip() for h in line.split(',')]
                continue
            rows.append(line.split(','))
    if header is None or not rows:
        raise PlanFileError(f'{path}: expected a header row and plan rows')
    missing = [c for c in CSV_COLUMNS[:7] if c not in header]
    if missing:
        raise PlanFileError(f'{path}: missing column(s) {missing}; the header is {header}')
    try:
        data = np.array([[float(v) for v in r] for r in rows])
    except ValueError as e:
        raise PlanFileError(f'{path}: a value is not a number: {e}') from e
    if data.shape[1] != len(header):
        raise PlanFileError(f'{path}: {data.shape[1]} values per row, {len(header)} columns')
    col = {h: data[:, i] for i, h in enumerate(header)}
    t = col['t']
    ts = float(meta.get('ts_s', np.median(np.diff(t)) if len(t) > 1 else 0.1))
    if 'curvature' in col:
        curv = col['curvature']
    else:
        curv = np.divide(col['ay'], col['v'] ** 2, out=np.zeros_like(t), where=col['v'] > 0.1)
    stop = col['stop'] > 0.5 if 'stop' in col else col['v'] <= 1e-3
    extras = {h: col[h] for h in header if h not in CSV_COLUMNS}
    plan = TrackPlan(t_s=t, x_m=col['X'], y_m=col['Y'], psi_rad=col['psi'], v_mps=col['v'],
                     ax_mps2=col['ax'], ay_mps2=col['ay'], curvature_1pm=curv, stop=stop,
                     ts_s=ts, plan_id=meta.get('plan_id', path.stem), extras=extras)
    want = meta.get('sha256')
    if want and plan.sha256 != want:
        raise PlanFileError(f'{path}: the points hash to {plan.sha256}, the file says {want}; '
                            'the plan was altered or corrupted')
    return plan


def _load_mcap(path: Path) -> TrackPlan:
    from road2track_ros.mcap_io import read_messages

    msgs = [m for topic, m, _ in read_messages(path) if topic.lstrip('/') == PLAN_TOPIC]
    if not msgs:
        raise PlanFileError(f'{path}: no message on topic {PLAN_TOPIC!r}')
    m = msgs[-1]
    return plan_from_points(list(m.points), ts_s=m.ts_s, plan_id=m.plan_id,
                            sha256=m.sha256 or None)


def load_plan(path: str | os.PathLike) -> TrackPlan:
    """Read a plan MCAP or CSV (by suffix) and check its SHA-256 where the file carries one.

    :raises FileNotFoundError: no such file.
    :raises PlanFileError: malformed file or hash mismatch.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'no such plan file: {path}')
    if path.suffix.lower() == '.mcap':
        return _load_mcap(path)
    return _load_csv(path)


def read_plan_metadata(path: str | os.PathLike) -> dict[str, str]:
    """Return the ``road2track.plan`` metadata record of a plan MCAP ({} if none)."""
    from road2track_ros.mcap_io import read_metadata

    return read_metadata(path).get(METADATA_NAME, {})
