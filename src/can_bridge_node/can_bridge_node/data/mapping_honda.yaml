# Vehicle state from a Honda's powertrain CAN (Nidec, e.g. Civic 2016-2018), using opendbc's
# honda_civic_touring_2016_can_generated.dbc (generated from opendbc's templates; other Hondas:
# --dbc opendbc:<model>_generated.dbc with the same messages).
#
# Protection: Honda's 4-bit checksum (low nibble of the last byte) and 2-bit counter, as opendbc
# checks them. WHEEL_SPEEDS has a checksum but no counter.
# Honda DBCs carry no yaw rate: yaw_rate_radps is not on this bus (NaN in every state).
# KINEMATICS' LAT_ACCEL cannot represent real values in opendbc's DBC (10 bits, offset -512), so
# the accelerations come from VEHICLE_DYNAMICS.
#
# UNCONFIRMED on a car here (check with `road2track can decode` on a log with turns and braking):
#  - VEHICLE_DYNAMICS.LAT_ACCEL left positive and LONG_ACCEL forward positive;
#  - STEERING_SENSORS.STEER_ANGLE left positive (openpilot takes it so); the steering ratio.
description: Honda Nidec (opendbc honda_civic_touring_2016_can_generated.dbc)
dbc: opendbc:honda_civic_touring_2016_can_generated.dbc
trigger: VEHICLE_DYNAMICS
messages:
  VEHICLE_DYNAMICS:
    period_s: 0.02
    timeout_s: 0.2
    protection: {counter: COUNTER, crc: CHECKSUM, algorithm: honda}
  WHEEL_SPEEDS:
    period_s: 0.02
    timeout_s: 0.2
    protection: {counter: null, crc: CHECKSUM, algorithm: honda}
  STEERING_SENSORS:
    period_s: 0.01
    timeout_s: 0.2
    protection: {counter: COUNTER, crc: CHECKSUM, algorithm: honda}
fields:
  ax_mps2:        {message: VEHICLE_DYNAMICS, signal: LONG_ACCEL}    # m/s2
  ay_mps2:        {message: VEHICLE_DYNAMICS, signal: LAT_ACCEL}     # m/s2
  yaw_rate_radps: null                                               # not in Honda DBCs
  speed_mps:      {message: WHEEL_SPEEDS,                            # mean of 4 wheels, kph
                   signal: [WHEEL_SPEED_FL, WHEEL_SPEED_FR, WHEEL_SPEED_RL, WHEEL_SPEED_RR]}
  # steering-wheel angle (deg) -> road-wheel angle (rad): scale = 1 / steering ratio (Civic
  # 15.38 in openpilot)
  steering_angle_rad: {message: STEERING_SENSORS, signal: STEER_ANGLE, scale: 0.065}
