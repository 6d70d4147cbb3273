# An NDRT event counted by the participant (unexpected event in the video).
std_msgs/Header header
uint32 count                # total counted so far in this run
float64 run_time_s
SessionInfo session
