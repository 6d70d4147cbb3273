"""What ``road2track foxglove`` shows, as plain data: topics, the area's outline, the car.

No rclpy and no foxglove-sdk here (a notebook imports it): the command
(:mod:`road2track.commands.foxglove`) maps these rows and shapes onto ROS subscriptions and
Foxglove channels.

**Forwarded topics** (:data:`FORWARDED`): each ROS topic is served under its own absolute name
with its ROS 2 type as the schema (``ros2msg``) and its CDR bytes as the message, exactly as a
recording stores them, so the shipped layout (``share/road2track/foxglove/``) opens a recording
and the live connection alike.

**The 3D scene** (:data:`SCENE_TOPIC`, live only: a recording has no such topic): one
``foxglove.SceneUpdate`` with the area's outline (:func:`area_outline`), the plan path and the
car (:func:`car_pose`), all in the track frame :data:`TRACK_FRAME`.  The outline is whatever
the plan's configuration gives: a polygon (``track.polygon`` / ``track.outline`` as
``[[x, y], ...]``) or the rectangle ``track.length_x_m`` x ``track.width_y_m``; without a plan
file, the paper's 175 m x 70 m rectangle (:data:`DEFAULT_AREA`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import math
from typing import Any

from road2track.errors import Error
from road2track_core import ConfigError

#: The track frame (plan, path and vehicle pose; REP 103: x along the long side, z up).
TRACK_FRAME = 'track'
#: The paper's test area: 175 m x 70 m, origin at the lower-left corner [m].
DEFAULT_SIZE_M = (175.0, 70.0)
#: The live-only scene topic (foxglove.SceneUpdate): outline, plan path, car.
SCENE_TOPIC = '/foxglove/track'
#: Keys of the plan configuration's ``track`` section that may hold a polygon.
POLYGON_KEYS = ('polygon', 'outline')

#: ``(topic, ROS type, QoS name of road2track_ros.qos)`` of every forwarded topic. Topics are
#: relative (pushed into ``--namespace``) unless they start with ``/``.
FORWARDED: tuple[tuple[str, str, str], ...] = (
    ('msdv/state', 'road2track_interfaces/msg/MsdvState', 'STATUS'),
    ('misc/rating', 'road2track_interfaces/msg/MiscRating', 'EVENTS'),
    ('misc/prompt', 'road2track_interfaces/msg/MiscPrompt', 'EVENTS'),
    ('misc/ndrt', 'road2track_interfaces/msg/NdrtCount', 'EVENTS'),
    ('session', 'road2track_interfaces/msg/SessionInfo', 'LATCHED'),
    ('abort', 'road2track_interfaces/msg/Abort', 'EVENTS'),
    ('vehicle/state', 'road2track_interfaces/msg/VehicleState', 'STREAM'),
    ('plan/path', 'nav_msgs/msg/Path', 'LATCHED'),
    ('plan/target', 'road2track_interfaces/msg/PlanTarget', 'STREAM'),
    ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'STATUS'),
)
#: Optional standard messages, forwarded where ``road2track_ros.names`` defines them:
#: ``(attribute of road2track_ros.names, ROS type, QoS name)``.
OPTIONAL: tuple[tuple[str, str, str], ...] = (
    ('VEHICLE_ODOMETRY', 'nav_msgs/msg/Odometry', 'STREAM'),
    ('VEHICLE_IMU', 'sensor_msgs/msg/Imu', 'STREAM'),
)


class AreaError(Error, ConfigError):
    """The plan's configuration names an outline that is not a polygon."""


def absolute(namespace: str, topic: str) -> str:
    """Return ``topic`` resolved in ``namespace`` ('' = root) as an absolute name."""
    if topic.startswith('/'):
        return topic
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{topic}'


def forwarded_topics(names_module: Any, namespace: str = '') -> list[tuple[str, str, str]]:
    """Return :data:`FORWARDED` plus the :data:`OPTIONAL` rows ``names_module`` defines.

    :param names_module: ``road2track_ros.names`` (or any object with its attributes).
    :returns: ``(absolute topic, ROS type, QoS name)`` rows, no topic twice.
    """
    rows = list(FORWARDED)
    for attr, ros_type, qos_name in OPTIONAL:
        name = getattr(names_module, attr, None)
        if isinstance(name, str) and name:
            rows.append((name, ros_type, qos_name))
    out, seen = [], set()
    for topic, ros_type, qos_name in rows:
        full = absolute(namespace, topic)
        if full not in seen:
            seen.add(full)
            out.append((full, ros_type, qos_name))
    return out


def rectangle(length_x_m: float, width_y_m: float) -> list[tuple[float, float]]:
    """Return the counter-clockwise corners of ``[0, length] x [0, width]``."""
    return [(0.0, 0.0), (length_x_m, 0.0), (length_x_m, width_y_m), (0.0, width_y_m)]


#: :data:`DEFAULT_SIZE_M` as an outline.
DEFAULT_AREA = tuple(rectangle(*DEFAULT_SIZE_M))


def _polygon(value: Any, where: str) -> list[tuple[float, float]]:
    """Return ``value`` as a list of at least 3 finite ``(x, y)`` points."""
    try:
        pts = [(float(p[0]), float(p[1])) for p in value]
        ok = all(len(p) == 2 for p in value)
    except (TypeError, ValueError, IndexError, KeyError):
        pts, ok = [], False
    if not ok or len(pts) < 3 or not all(math.isfinite(c) for p in pts for c in p):
        raise AreaError(f'{where}: expected a polygon [[x, y], ...] of at least 3 finite '
                        f'points in metres, got {str(value)[:80]}')
    if len(pts) > 3 and pts[0] == pts[-1]:
        pts.pop()   # a closed ring: the line loop closes it itself
    return pts


def area_outline(config: Mapping[str, Any] | None) -> list[tuple[float, float]]:
    """Return the area's outline from a plan configuration (the planner YAML, parsed).

    A polygon under ``track.polygon`` / ``track.outline`` wins; else the rectangle
    ``track.length_x_m`` x ``track.width_y_m`` (each defaulting to the paper's); without a
    ``track`` section, :data:`DEFAULT_AREA`.

    :raises AreaError: a polygon key that holds no polygon, or a non-positive rectangle.
    """
    track = (config or {}).get('track') if isinstance(config, Mapping) else None
    if not isinstance(track, Mapping):
        return list(DEFAULT_AREA)
    for key in POLYGON_KEYS:
        if track.get(key) is not None:
            return _polygon(track[key], f'track.{key}')
    size = []
    for key, default in zip(('length_x_m', 'width_y_m'), DEFAULT_SIZE_M, strict=True):
        v = track.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < math.inf:
            raise AreaError(f'track.{key}: expected a positive number of metres, got {v!r}')
        size.append(float(v))
    return rectangle(*size)


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """Return the unit quaternion ``(x, y, z, w)`` of a rotation by ``yaw_rad`` about +z."""
    return 0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Return the yaw [rad] (rotation about +z, counter-clockwise) of a quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def car_pose(state: Mapping[str, Any]) -> tuple[float, float, float] | None:
    """Return ``(x_m, y_m, heading_rad)`` of a vehicle state, or None without a valid pose.

    :param state: fields of ``road2track_interfaces/msg/VehicleState`` (``has_pose``, ``x_m``,
        ``y_m``, ``heading_rad``).
    """
    if not state.get('has_pose'):
        return None
    pose = tuple(float(state.get(k, math.nan)) for k in ('x_m', 'y_m', 'heading_rad'))
    return pose if all(math.isfinite(v) for v in pose) else None


def path_points(xy: Iterable[tuple[float, float]], max_points: int = 5000
                ) -> list[tuple[float, float]]:
    """Return at most ``max_points`` of the path ``xy`` (evenly thinned, the last kept)."""
    pts = [(float(x), float(y)) for x, y in xy]
    if len(pts) <= max_points:
        return pts
    step = math.ceil(len(pts) / max_points)
    return pts[::step] + ([pts[-1]] if (len(pts) - 1) % step else [])
