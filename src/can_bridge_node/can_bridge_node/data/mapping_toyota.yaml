# Vehicle state from a Toyota's powertrain CAN (TSS-P/TSS2 era, e.g. RAV4, Corolla, Prius), using
# opendbc's toyota_nodsu_pt_generated.dbc (opendbc generates it from its templates; other
# Toyotas: --dbc opendbc:toyota_new_mc_pt_generated.dbc, toyota_tnga_k_pt_generated.dbc, ...).
#
# Protection: KINEMATICS carries neither counter nor checksum. SPEED and STEER_TORQUE_SENSOR
# carry Toyota's checksum (length + id bytes + data bytes, in the last byte), as opendbc checks.
# The DBC's ranges are placeholders ([0|65535] on 10-bit signals): never enforced. Plausibility
# (SI, per field; the defaults |a| <= 15 m/s^2, |r| <= 3 rad/s, 0..70 m/s) rejects nonsense.
#
# UNCONFIRMED on a car here (check with `road2track can decode` on a log with left and right
# turns: the sign check must say OK, and a_x < 0 while braking):
#  - the signs of KINEMATICS.YAW_RATE and ACCEL_Y against REP 103 (left positive);
#  - ACCEL_X forward positive;
#  - STEER_ANGLE_SENSOR.STEER_ANGLE left positive (openpilot takes it so); the steering ratio.
description: Toyota (opendbc toyota_nodsu_pt_generated.dbc) KINEMATICS, SPEED, STEER_ANGLE_SENSOR
dbc: opendbc:toyota_nodsu_pt_generated.dbc
trigger: KINEMATICS
messages:
  KINEMATICS: {period_s: 0.02, timeout_s: 0.2, protection: none}
  SPEED:
    period_s: 0.02
    timeout_s: 0.2
    protection: {counter: null, crc: CHECKSUM, algorithm: toyota}
  STEER_ANGLE_SENSOR: {period_s: 0.02, timeout_s: 0.2, protection: none}
fields:
  ax_mps2:        {message: KINEMATICS, signal: ACCEL_X}             # m/s^2
  ay_mps2:        {message: KINEMATICS, signal: ACCEL_Y}             # m/s^2
  yaw_rate_radps: {message: KINEMATICS, signal: YAW_RATE}            # deg/s -> rad/s
  speed_mps:      {message: SPEED, signal: SPEED}                    # km/h -> m/s
  # steering-wheel angle (deg) -> road-wheel angle (rad): scale = 1 / steering ratio (~15;
  # set your car's)
  steering_angle_rad: {message: STEER_ANGLE_SENSOR, signal: STEER_ANGLE, scale: 0.0667}
# The DBC's VSC1S07 is on 0x320, the experimenter keypad's id. UNCONFIRMED that this car's bus
# carries it: declared absent so the keypad works; `road2track can decode` reports frames on
# 0x320 in a log, and the bridge raises a fault (and uses no keypad frame) if it sees them.
absent_messages: [VSC1S07]
