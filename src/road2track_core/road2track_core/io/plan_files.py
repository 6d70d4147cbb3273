"""The plan file format, in one place: the plan CSV and the plan MCAP (no rclpy).

The plan type and its hash are :mod:`road2track_core.plan`; this module reads and writes its
files. Both forms carry the same metadata record (:func:`plan_metadata`): ``plan_id``,
``sha256``, ``ts_s``, ``n_points``, ``duration_s``, ``created_utc``, ``config`` (the planner
YAML), ``references`` (JSON list), ``stats`` (JSON) and, for a plan made on a test area,
``area`` (JSON, :meth:`road2track_core.area.Area.to_dict`) and ``area_sha256``.

**MCAP** (:func:`save_plan`): one ``road2track_interfaces/msg/Plan`` message on topic ``plan``
and the metadata record ``road2track.plan``.

**CSV** (:func:`save_plan_csv`, :func:`load_plan_csv`): ``#``-comment lines with the metadata
(not ``config`` and ``stats``), then the columns ``t, X, Y, psi, v, ax, ay, curvature, stop``
and any extra columns (``lon``, ``lat`` in WGS84 degrees when the plan's area is geographic, so
the path opens in any GIS), written with 17 significant digits so that the hash survives the
round trip.

:func:`load_plan` reads either form, by suffix.
"""

from __future__ import annotations

from dataclasses import replace
import datetime as _dt
import json
import os
from pathlib import Path

import numpy as np

from road2track_core.area import Area, area_from_mapping
from road2track_core.errors import AreaError, PlanError
from road2track_core.io.files import FileCheckError, iter_text_lines
from road2track_core.io.mcap_reader import read_messages, read_metadata
from road2track_core.io.mcap_writer import Writer, qos_profiles_yaml
from road2track_core.plan import (
    COLUMNS,
    FLOAT_FIELDS,
    TrackPlan,
    plan_from_points,
    plan_to_msg_dict,
)

PLAN_TOPIC = 'plan'
PLAN_TYPE = 'road2track_interfaces/msg/Plan'
METADATA_NAME = 'road2track.plan'

#: QoS the planner offers the plan with (road2track_ros.qos.LATCHED), as written to plan files.
PLAN_QOS = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
            'durability': 'transient_local'}
#: The CSV header of the point columns.
CSV_COLUMNS = tuple(c for _, c in COLUMNS)
#: The CSV columns a plan file must have (curvature and stop can be derived).
CSV_REQUIRED = CSV_COLUMNS[:7]
#: The metadata keys of a plan file, in the order the CSV writes them (``config`` and
#: ``stats`` are in the MCAP record only).
METADATA_KEYS = ('plan_id', 'sha256', 'ts_s', 'n_points', 'duration_s', 'created_utc',
                 'config', 'references', 'stats', 'area', 'area_sha256')
_CSV_METADATA = ('plan_id', 'sha256', 'ts_s', 'n_points', 'duration_s', 'created_utc',
                 'references', 'area_sha256', 'area')


def plan_metadata(plan: TrackPlan, config_yaml: str = '', references: list[str] | None = None,
                  stats: dict | None = None) -> dict[str, str]:
    """Return the metadata record of a plan file (:data:`METADATA_KEYS`, all strings)."""
    return {
        'plan_id': plan.plan_id, 'sha256': plan.sha256, 'ts_s': repr(plan.ts_s),
        'n_points': str(len(plan)), 'duration_s': f'{plan.duration_s:.3f}',
        'created_utc': _dt.datetime.now(_dt.UTC).isoformat(timespec='seconds'),
        'config': config_yaml, 'references': json.dumps(list(references or [])),
        'stats': json.dumps(stats or {}),
        'area': plan.area.to_json() if plan.area is not None else '',
        'area_sha256': plan.area_sha256,
    }


def area_from_metadata(meta: dict[str, str], where: str) -> Area | None:
    """Return the area a plan file's metadata carries (None if it has none).

    :raises PlanError: the record is not valid JSON, its geometry is invalid, or it does not
        hash to ``area_sha256``.
    """
    text = (meta.get('area') or '').strip()
    if not text:
        return None
    try:
        area = area_from_mapping(json.loads(text), source=f'{where}: area')
    except (json.JSONDecodeError, AreaError) as e:
        raise PlanError(f'{where}: the plan\'s area record is unreadable: {e}') from e
    claim = (meta.get('area_sha256') or '').strip()
    if claim and claim != area.sha256:
        raise PlanError(f'{where}: the area hashes to {area.sha256}, the file says {claim}; '
                        'the plan was altered or corrupted')
    return area


def save_plan(plan: TrackPlan, path: str | os.PathLike, config_yaml: str = '',
              references: list[str] | None = None, stats: dict | None = None) -> Path:
    """Write ``plan`` as a suite MCAP file (module docstring) and return the path.

    The plan channel carries rosbag2's ``offered_qos_profiles`` metadata with the planner's
    latched QoS (reliable, transient local, depth 1), so a replayed plan is latched again.
    """
    path = Path(path)
    meta = plan_metadata(plan, config_yaml, references, stats)
    with Writer(path, metadata={METADATA_NAME: meta}) as w:
        w.channel(PLAN_TOPIC, PLAN_TYPE, qos_profiles_yaml([PLAN_QOS]))
        w.write(PLAN_TOPIC, PLAN_TYPE, plan_to_msg_dict(plan), log_time_ns=0)
    return path


def _load_mcap(path: Path) -> TrackPlan:
    # a plan is written whole (atomically): one cut short is refused, never half driven
    msgs = [m for topic, m, _ in read_messages(path, on_damage=None)
            if topic.lstrip('/') == PLAN_TOPIC]
    if not msgs:
        raise PlanError(f'{path}: no message on topic {PLAN_TOPIC!r}')
    m = msgs[-1]
    plan = plan_from_points(m.points, ts_s=m.ts_s, plan_id=m.plan_id,
                            declared_sha256=m.sha256, source=str(path)).verified()
    area = area_from_metadata(read_plan_metadata(path), str(path))
    return plan if area is None else replace(plan, area=area)


def load_plan(path: str | os.PathLike) -> TrackPlan:
    """Read a plan MCAP or CSV (by suffix) and check its SHA-256 where the file carries one.

    :raises FileNotFoundError: no such file.
    :raises PlanError: malformed file or hash mismatch.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'no such plan file: {path}')
    if path.suffix.lower() == '.mcap':
        return _load_mcap(path)
    try:  # text first: a line that is not UTF-8 is named with the file and the line
        for _ in iter_text_lines(path, what='plan'):
            pass
    except FileCheckError as e:
        raise PlanError(str(e)) from None
    return load_plan_csv(path)


def read_plan_metadata(path: str | os.PathLike) -> dict[str, str]:
    """Return the ``road2track.plan`` metadata record of a plan MCAP ({} if none)."""
    return read_metadata(path).get(METADATA_NAME, {})


def save_plan_csv(plan: TrackPlan, path: str | os.PathLike, config_yaml: str = '',
                  references: list[str] | None = None, stats: dict | None = None) -> Path:
    """Write ``plan`` as CSV (module docstring) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = plan_metadata(plan, config_yaml, references, stats)
    extras = dict(plan.extras)
    if plan.area is not None and plan.area.geographic:
        lon, lat = plan.area.to_lonlat(plan.x_m, plan.y_m)
        extras.update(lon=np.asarray(lon), lat=np.asarray(lat))
    extra_names = list(extras)
    cols = [getattr(plan, f) for f in FLOAT_FIELDS] + [plan.stop.astype(int)]
    cols += [extras[k] for k in extra_names]
    i_stop = len(FLOAT_FIELDS)
    with open(path, 'w') as f:
        for key in _CSV_METADATA:
            if meta[key] or key not in ('area', 'area_sha256'):
                f.write(f'# {key}: {meta[key]}\n')
        f.write(','.join(list(CSV_COLUMNS) + extra_names) + '\n')
        for row in zip(*cols, strict=True):
            f.write(','.join(repr(int(v)) if i == i_stop else repr(float(v))
                             for i, v in enumerate(row)) + '\n')
    return path


def _read_csv(path: Path) -> tuple[dict[str, str], list[str], list[list[str]]]:
    meta: dict[str, str] = {}
    header = None
    rows = []
    with open(path, encoding='utf-8-sig') as f:  # a byte order mark (Excel) is not text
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
        raise PlanError(f'{path}: expected a header row and plan rows')
    return meta, header, rows


def load_plan_csv(path: str | os.PathLike) -> TrackPlan:
    """Read a plan CSV and check its SHA-256 where the file carries one.

    A file without ``curvature`` gets ``ay / v^2`` (0 below 0.1 m/s), without ``stop`` gets
    ``v <= 1 mm/s``; without a ``ts_s`` comment the median time step.

    :raises PlanError: malformed file or hash mismatch.
    """
    path = Path(path)
    meta, header, rows = _read_csv(path)
    missing = [c for c in CSV_REQUIRED if c not in header]
    if missing:
        raise PlanError(f'{path}: missing column(s) {missing}; the header is {header}')
    try:
        data = np.array([[float(v) for v in r] for r in rows])
    except ValueError as e:
        raise PlanError(f'{path}: a value is not a number: {e}') from e
    if data.shape[1] != len(header):
        raise PlanError(f'{path}: {data.shape[1]} values per row, {len(header)} columns')
    col = {h: data[:, i] for i, h in enumerate(header)}
    t = col['t']
    ts = float(meta.get('ts_s', np.median(np.diff(t)) if len(t) > 1 else 0.1))
    if 'curvature' not in col:
        col['curvature'] = np.divide(col['ay'], col['v'] ** 2, out=np.zeros_like(t),
                                     where=col['v'] > 0.1)
    col['stop'] = col['stop'] > 0.5 if 'stop' in col else col['v'] <= 1e-3
    extras = {h: col[h] for h in header if h not in CSV_COLUMNS + ('lon', 'lat')}
    plan = TrackPlan(**{f: col[c] for f, c in COLUMNS}, ts_s=ts,
                     plan_id=meta.get('plan_id', path.stem), extras=extras,
                     declared_sha256=meta.get('sha256', ''), source=str(path),
                     area=area_from_metadata(meta, str(path)))
    return plan.verified()
