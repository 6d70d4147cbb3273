# One raw CAN (FD) frame, for recording and replay. header.stamp is the frame's bus time stamp.
std_msgs/Header header      # frame_id: the channel, e.g. can0
uint32 id
bool is_extended_id
bool is_fd
bool is_error_frame
bool is_remote_frame
bool is_rx                  # true if received, false if sent by the suite
uint8 dlc
uint8[] data
