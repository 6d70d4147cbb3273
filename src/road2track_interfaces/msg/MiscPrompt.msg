# The minute prompt (beep) asking the participant for a MISC rating.
std_msgs/Header header
uint32 minute_index
float64 run_time_s
float64 window_s            # a rating within this window after the prompt answers it [s]
SessionInfo session
