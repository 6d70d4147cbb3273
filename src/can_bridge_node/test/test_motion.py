"""The vehicle state as Odometry and Imu fields (can_bridge_node.motion, no ROS)."""

import math

import numpy as np
import pytest

from can_bridge_node.errors import ConfigError
from can_bridge_node.motion import (
    STANDARD_GRAVITY,
    UNMEASURED_VARIANCE,
    SensorNoise,
    imu_fields,
    odometry_fields,
    yaw_quaternion,
)

NAN = math.nan
SUITE = {'ax_mps2': 0.8, 'ay_mps2': -1.5, 'az_mps2': 0.1, 'roll_rate_radps': 0.01,
         'pitch_rate_radps': -0.02, 'yaw_rate_radps': 0.3, 'speed_mps': 6.0, 'x_m': 40.0,
         'y_m': 20.0, 'heading_rad': 2.5, 'steering_angle_rad': NAN}
#: a car that reports no pose, no vertical acceleration and no roll / pitch rate (VW MQB)
MQB = {'ax_mps2': 0.8, 'ay_mps2': -1.5, 'az_mps2': NAN, 'roll_rate_radps': NAN,
       'pitch_rate_radps': NAN, 'yaw_rate_radps': 0.3, 'speed_mps': 6.0}


def _rotate(q, v):
    """Rotate vector ``v`` by unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, float)
    return 2 * u.dot(v) * u + (w * w - u.dot(u)) * v + 2 * w * np.cross(u, v)


@pytest.mark.parametrize('yaw', [0.0, 0.4, -2.0, math.pi, 3.0 * math.pi / 2, 7.0])
def test_yaw_quaternion_turns_x_forward_counter_clockwise(yaw):
    q = yaw_quaternion(yaw)
    assert sum(c * c for c in q) == pytest.approx(1.0)
    fwd = _rotate(q, [1.0, 0.0, 0.0])       # base_link x in the track frame
    assert fwd == pytest.approx([math.cos(yaw), math.sin(yaw), 0.0], abs=1e-12)
    assert _rotate(q, [0.0, 0.0, 1.0]) == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)


def test_imu_is_specific_force_with_stated_covariances():
    noise = SensorNoise(accel_mps2=0.07, rate_radps=0.003)
    f = imu_fields(SUITE, noise)
    assert f['linear_acceleration'] == pytest.approx((0.8, -1.5, 0.1 + STANDARD_GRAVITY))
    assert f['angular_velocity'] == pytest.approx((0.01, -0.02, 0.3))
    assert np.reshape(f['linear_acceleration_covariance'], (3, 3)) == pytest.approx(
        np.diag([0.07 ** 2] * 3))
    assert np.reshape(f['angular_velocity_covariance'], (3, 3)) == pytest.approx(
        np.diag([0.003 ** 2] * 3))
    assert f['orientation_covariance'][0] == -1.0       # no orientation estimate
    # at rest on a level track an accelerometer reads +g up
    rest = imu_fields({k: 0.0 for k in SUITE}, noise)
    assert rest['linear_acceleration'] == pytest.approx((0.0, 0.0, STANDARD_GRAVITY))


def test_what_the_car_does_not_measure_is_marked_unmeasured():
    f = imu_fields(MQB, SensorNoise())
    assert f['linear_acceleration'] == pytest.approx((0.8, -1.5, STANDARD_GRAVITY))
    assert f['angular_velocity'] == pytest.approx((0.0, 0.0, 0.3))
    assert np.diag(np.reshape(f['linear_acceleration_covariance'], (3, 3)))[2] == \
        UNMEASURED_VARIANCE
    rates = np.diag(np.reshape(f['angular_velocity_covariance'], (3, 3)))
    assert rates == pytest.approx([UNMEASURED_VARIANCE] * 2 + [0.002 ** 2])
    assert all(not math.isnan(v) for v in f['linear_acceleration'] + f['angular_velocity'])


def test_odometry_pose_in_track_frame_twist_in_base_link():
    noise = SensorNoise(position_m=0.05, heading_rad=0.01, speed_mps=0.02, rate_radps=0.004)
    f = odometry_fields(SUITE, noise)
    assert f['position'] == (40.0, 20.0, 0.0)
    q = f['orientation']
    assert 2 * math.atan2(q[2], q[3]) == pytest.approx(2.5)
    assert f['linear'] == (6.0, 0.0, 0.0) and f['angular'] == pytest.approx((0.01, -0.02, 0.3))
    u = UNMEASURED_VARIANCE
    assert np.reshape(f['pose_covariance'], (6, 6)) == pytest.approx(
        np.diag([0.05 ** 2, 0.05 ** 2, u, u, u, 0.01 ** 2]))
    assert np.reshape(f['twist_covariance'], (6, 6)) == pytest.approx(
        np.diag([0.02 ** 2, u, u] + [0.004 ** 2] * 3))
    mqb = odometry_fields({**MQB, 'x_m': 1.0, 'y_m': 2.0, 'heading_rad': 0.0}, noise)
    assert np.diag(np.reshape(mqb['twist_covariance'], (6, 6)))[3:5] == pytest.approx([u, u])


def test_noise_outside_its_parameter_range_is_refused():
    with pytest.raises(ConfigError, match=r'accel_mps2 \(parameter noise.accel_mps2\)'):
        SensorNoise(accel_mps2=0.0)
