# Request to end the run and stop the vehicle.
uint8 SOURCE_MISC=0         # MISC reached the stop level
uint8 SOURCE_STOP_KEY=1     # experimenter's stop key / participant asked
uint8 SOURCE_BRIDGE=2       # bus or plan lost
uint8 SOURCE_OPERATOR=3     # any other operator request
std_msgs/Header header
uint8 source
string reason
SessionInfo session
