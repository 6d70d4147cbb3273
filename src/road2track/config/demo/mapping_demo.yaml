# The suite mapping (can_bridge_node/data/mapping_road2track.yaml) with the message timeouts
# relaxed from 0.25 s to 1.0 s for the demo only: the demo runs every node on one PC that may
# be busy with other work, where a 0.25 s stall of the simulated vehicle is not a lost bus.
# Never use this on the test vehicle.
description: road2track simulated vehicle bus, 50 Hz
dbc: road2track.dbc
trigger: VEH_Accel          # one VehicleState per accepted VEH_Accel frame (sent last in a cycle)
messages:
  VEH_Accel: {period_s: 0.02, timeout_s: 1.0,
              protection: {counter: Counter, crc: CRC, algorithm: crc8_h2f, data_id: 0x00}}
  VEH_Rates: {period_s: 0.02, timeout_s: 1.0,
              protection: {counter: Counter, crc: CRC, algorithm: crc8_h2f, data_id: 0x01}}
  VEH_Speed: {period_s: 0.02, timeout_s: 1.0,
              protection: {counter: Counter, crc: CRC, algorithm: crc8_h2f, data_id: 0x02}}
  VEH_Pose:  {period_s: 0.02, timeout_s: 1.0,
              protection: {counter: Counter, crc: CRC, algorithm: crc8_h2f, data_id: 0x03}}
fields:
  ax_mps2:            {message: VEH_Accel, signal: AccelX}
  ay_mps2:            {message: VEH_Accel, signal: AccelY}
  az_mps2:            {message: VEH_Accel, signal: AccelZ}
  roll_rate_radps:    {message: VEH_Rates, signal: RollRate}
  pitch_rate_radps:   {message: VEH_Rates, signal: PitchRate}
  yaw_rate_radps:     {message: VEH_Rates, signal: YawRate}
  speed_mps:          {message: VEH_Speed, signal: Speed}
  steering_angle_rad: {message: VEH_Speed, signal: SteeringAngle}
  x_m:                {message: VEH_Pose, signal: PosX}
  y_m:                {message: VEH_Pose, signal: PosY}
  heading_rad:        {message: VEH_Pose, signal: Heading}
  # path-follower feedback (not VehicleState fields; used for streaming progress)
  follow_index:       {message: VEH_Speed, signal: FollowIndex}
  engaged:            {message: VEH_Speed, signal: Engaged}
  stop_active:        {message: VEH_Speed, signal: StopActive}
  follower_fault:     {message: VEH_Speed, signal: FollowerFault}
keypad:
  message: R2T_Keypad
  signal: MiscValue
  protection: {counter: Counter, crc: CRC, algorithm: crc8_h2f, data_id: 0x20}
