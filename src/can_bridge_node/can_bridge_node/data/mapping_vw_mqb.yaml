# Vehicle state from a VW MQB car's powertrain CAN (e.g. the paper's VW e-Golf), using the
# production DBC of the opendbc package (opendbc/dbc/vw_mqb.dbc).
#
# Protection: VW's AUTOSAR E2E profile 2 — CRC8H2F over bytes 1..7 followed by a per-message
# data id byte selected by the 4-bit counter (values as in opendbc's
# car/volkswagen/mqbcan.py VOLKSWAGEN_MQB_MEB_CONSTANTS).
# Signs: ESP_Gierrate and LWI_Lenkradwinkel are magnitudes with a separate sign bit
# (ESP_VZ_Gierrate / LWI_VZ_Lenkradwinkel = 1 means negative = clockwise / right, as in
# openpilot's VW carstate).  Check on the car: in a steady left turn yaw_rate_radps > 0 and
# ay_mps2 > 0 (road2track can decode prints this consistency check).
description: VW MQB (opendbc vw_mqb.dbc) ESP_02, ESP_21, LWI_01
dbc: opendbc:vw_mqb.dbc
trigger: ESP_02
messages:
  ESP_02:
    period_s: 0.02
    timeout_s: 0.2
    protection: {counter: COUNTER, crc: CHECKSUM, algorithm: crc8_h2f, data_id: 0xAA}
  ESP_21:
    period_s: 0.02
    timeout_s: 0.2
    protection:
      counter: COUNTER
      crc: CHECKSUM
      algorithm: crc8_h2f
      data_ids: [0xB4, 0xEF, 0xF8, 0x49, 0x1E, 0xE5, 0xC2, 0xC0,
                 0x97, 0x19, 0x3C, 0xC9, 0xF1, 0x98, 0xD6, 0x61]
  LWI_01:
    period_s: 0.01
    timeout_s: 0.2
    protection: {counter: COUNTER, crc: CHECKSUM, algorithm: crc8_h2f, data_id: 0x86}
fields:
  ax_mps2:        {message: ESP_02, signal: ESP_Laengsbeschl}           # DBC unit m/s^2
  ay_mps2:        {message: ESP_02, signal: ESP_Querbeschleunigung}     # DBC unit g -> m/s^2
  yaw_rate_radps: {message: ESP_02, signal: ESP_Gierrate,               # deg/s -> rad/s
                   sign_signal: ESP_VZ_Gierrate, negative_when: 1}
  speed_mps:      {message: ESP_21, signal: ESP_v_Signal}               # km/h -> m/s
  # steering-wheel angle (deg) -> road-wheel angle (rad): 1 / steering ratio (VW MQB ~15.6)
  steering_angle_rad: {message: LWI_01, signal: LWI_Lenkradwinkel, scale: 0.0641,
                       sign_signal: LWI_VZ_Lenkradwinkel, negative_when: 1}
