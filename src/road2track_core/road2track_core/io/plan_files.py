"""Plan files: the plan MCAP (via :mod:`road2track_core.io.mcap_io`) and the plan CSV (no rclpy).

The plan type, its hash and its CSV form are :mod:`road2track_core.plan`; this module adds the
MCAP form, which needs the suite's MCAP reader and writer: one
``road2track_interfaces/msg/Plan`` message on topic ``plan`` and a metadata record
``road2track.plan`` with ``plan_id``, ``sha256``, ``ts_s``, ``n_points``, ``duration_s``,
``created_utc``, ``config`` (the planner YAML), ``references`` (JSON list), ``stats``
(JSON) and, for a plan made on a test area, ``area`` (JSON) and ``area_sha256``.
:func:`load_plan` reads either form, by suffix.
"""

from __future__ import annotations

from dataclasses import replace
import os
from pathlib import Path

from road2track_core.errors import PlanError
from road2track_core.io.mcap_io import Writer, qos_profiles_yaml, read_messages, read_metadata
from road2track_core.plan import (
    TrackPlan,
    area_from_metadata,
    load_plan_csv,
    plan_from_points,
    plan_metadata,
    plan_to_msg_dict,
)

PLAN_TOPIC = 'plan'
PLAN_TYPE = 'road2track_interfaces/msg/Plan'
METADATA_NAME = 'road2track.plan'

#: QoS the planner offers the plan with (road2track_ros.qos.LATCHED), as written to plan files.
PLAN_QOS = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
            'durability': 'transient_local'}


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
    from road2track_core.io.files import FileCheckError, iter_text_lines

    try:  # text first: a line that is not UTF-8 is named with the file and the line
        for _ in iter_text_lines(path, what='plan'):
            pass
    except FileCheckError as e:
        raise PlanError(str(e)) from None
    return load_plan_csv(path)


def read_plan_metadata(path: str | os.PathLike) -> dict[str, str]:
    """Return the ``road2track.plan`` metadata record of a plan MCAP ({} if none)."""
    return read_metadata(path).get(METADATA_NAME, {})
