"""The vehicle state as the standard motion messages' fields (no ROS).

The bridge publishes every vehicle state also as ``nav_msgs/Odometry`` (``vehicle/odometry``)
and ``sensor_msgs/Imu`` (``vehicle/imu``), so RViz, Foxglove, robot_localization or any logger
read the drive without the suite's message. This module computes their fields from a decoded
state (``DecodedState.values``: VehicleState field -> value, NaN where the car reports none):

- **Odometry** (only where the bus reports a pose): ``header.frame_id`` ``track`` (the track
  frame, REP 103: x along the track's length, y across it, z up, yaw counter-clockwise from +x),
  ``child_frame_id`` ``base_link``; the pose is the car's position and heading in the track
  frame (z 0, level track), the twist is in ``base_link`` (REP 105 / nav_msgs): forward speed
  and yaw rate (roll and pitch rates where reported).
- **Imu** in ``base_link`` (REP 145): specific force and angular rate, no orientation
  (``orientation_covariance[0] = -1``, as sensor_msgs/Imu asks of an IMU without one). The
  suite's vehicle accelerations are gravity-free on a level track (a car at rest reports
  ``az_mps2`` 0), so the specific force is ``(ax, ay, az + g)``: +9.80665 m/s^2 up at rest.

Covariances are diagonal, from the 1-sigma noise of the car's sensors (the ``noise.*``
parameters; their defaults are the simulated vehicle's). A component the car does not
measure (no vertical acceleration, no roll rate, the lateral speed, z of a level track's pose)
is 0 (``az``: +g) with variance :data:`UNMEASURED_VARIANCE`, so a filter ignores it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math

from can_bridge_node.errors import ConfigError
from road2track_core import Param, check_fields

#: Standard gravity [m/s^2] (the specific force of a car at rest on a level track).
STANDARD_GRAVITY = 9.80665
#: Variance of a component the car does not measure.
UNMEASURED_VARIANCE = 1e6
#: frames (REP 103 / 105): the track frame of the pose, and the car's body
TRACK_FRAME, BODY_FRAME = 'track', 'base_link'

#: The ``noise.*`` parameters: 1 sigma of the car's sensors, stated in the covariances.
NOISE_PARAMS = (
    Param('noise.accel_mps2', 0.05, 'accelerometer noise, 1 sigma [m/s^2] (the vehicle/imu '
          'linear_acceleration_covariance)', True, 1e-6, 10.0, field='accel_mps2'),
    Param('noise.rate_radps', 0.002, 'gyro noise, 1 sigma [rad/s] (vehicle/imu and '
          'vehicle/odometry angular covariances)', True, 1e-7, 1.0, field='rate_radps'),
    Param('noise.speed_mps', 0.01, 'speed noise, 1 sigma [m/s] (vehicle/odometry twist '
          'covariance)', True, 1e-6, 10.0, field='speed_mps'),
    Param('noise.position_m', 0.02, 'position noise, 1 sigma [m] (vehicle/odometry pose '
          'covariance; buses that report a pose)', True, 1e-6, 100.0, field='position_m'),
    Param('noise.heading_rad', 0.002, 'heading noise, 1 sigma [rad] (vehicle/odometry pose '
          'covariance)', True, 1e-7, 3.2, field='heading_rad'),
)


@dataclass(frozen=True)
class SensorNoise:
    """1-sigma noise of the car's sensors (defaults: the simulated vehicle's ``noise.*``)."""

    accel_mps2: float = 0.05
    rate_radps: float = 0.002
    speed_mps: float = 0.01
    position_m: float = 0.02
    heading_rad: float = 0.002

    def __post_init__(self) -> None:
        check_fields(self, NOISE_PARAMS, ConfigError)


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """Return ``(x, y, z, w)`` of a rotation by ``yaw_rad`` about z (counter-clockwise)."""
    return 0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)


def _measured(value: float) -> bool:
    return not math.isnan(value)


def _diagonal(variances: list[float]) -> list[float]:
    n = len(variances)
    out = [0.0] * (n * n)
    for i, v in enumerate(variances):
        out[i * n + i] = v
    return out


def _value(values: Mapping[str, float], key: str) -> float:
    return float(values.get(key, math.nan))


def odometry_fields(values: Mapping[str, float], noise: SensorNoise) -> dict:
    """Return the pose, twist and covariances of ``nav_msgs/Odometry`` for a state with a pose.

    :returns: ``position`` (x, y, z), ``orientation`` (x, y, z, w), ``pose_covariance`` (36,
        row-major x y z roll pitch yaw), ``linear`` and ``angular`` twist (base_link) and
        ``twist_covariance`` (36).
    """
    u = UNMEASURED_VARIANCE
    rates = {k: _value(values, f'{k}_rate_radps') for k in ('roll', 'pitch', 'yaw')}
    rate_var = [noise.rate_radps ** 2 if _measured(v) else u for v in rates.values()]
    speed = _value(values, 'speed_mps')
    return {
        'position': (_value(values, 'x_m'), _value(values, 'y_m'), 0.0),
        'orientation': yaw_quaternion(_value(values, 'heading_rad')),
        'pose_covariance': _diagonal([noise.position_m ** 2, noise.position_m ** 2, u, u, u,
                                      noise.heading_rad ** 2]),
        'linear': (speed if _measured(speed) else 0.0, 0.0, 0.0),
        'angular': tuple(v if _measured(v) else 0.0 for v in rates.values()),
        'twist_covariance': _diagonal([noise.speed_mps ** 2 if _measured(speed) else u, u, u,
                                       *rate_var]),
    }


def imu_fields(values: Mapping[str, float], noise: SensorNoise) -> dict:
    """Return the specific force, angular rate and covariances of ``sensor_msgs/Imu``.

    :returns: ``linear_acceleration`` and ``angular_velocity`` (x, y, z in base_link), their
        covariances (9, row-major) and ``orientation_covariance`` (-1 first: no orientation).
    """
    u = UNMEASURED_VARIANCE
    acc = [_value(values, f'a{k}_mps2') for k in 'xyz']
    rate = [_value(values, f'{k}_rate_radps') for k in ('roll', 'pitch', 'yaw')]
    force = [a if _measured(a) else 0.0 for a in acc]
    force[2] += STANDARD_GRAVITY     # the reaction to gravity: +g up at rest on a level track
    return {
        'linear_acceleration': tuple(force),
        'linear_acceleration_covariance': _diagonal(
            [noise.accel_mps2 ** 2 if _measured(a) else u for a in acc]),
        'angular_velocity': tuple(r if _measured(r) else 0.0 for r in rate),
        'angular_velocity_covariance': _diagonal(
            [noise.rate_radps ** 2 if _measured(r) else u for r in rate]),
        'orientation_covariance': [-1.0] + [0.0] * 8,
    }
