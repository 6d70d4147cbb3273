# The vehicle bus decoded into SI units (50 Hz). header.stamp is the CAN frame's time stamp.
# Body axes per REP 103: x forward, y left, z up. Rates are counter-clockwise positive.
std_msgs/Header header
float64 ax_mps2             # longitudinal acceleration [m/s^2]
float64 ay_mps2             # lateral acceleration [m/s^2]
float64 az_mps2             # vertical acceleration [m/s^2] (NaN where the vehicle does not report it)
float64 roll_rate_radps     # [rad/s] (NaN where not reported)
float64 pitch_rate_radps    # [rad/s] (NaN where not reported)
float64 yaw_rate_radps      # [rad/s]
float64 speed_mps           # [m/s]
float64 steering_angle_rad  # road-wheel steering angle [rad] (NaN where not reported)
bool has_pose               # true where x_m, y_m, heading_rad are valid
float64 x_m                 # position in the track frame [m]
float64 y_m
float64 heading_rad
uint32 sequence             # the bus' alive counter or frame sequence the state came from
