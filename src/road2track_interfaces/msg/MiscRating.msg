# One MISC rating (Motion Illness Symptoms Classification, 0-10).
uint8 SOURCE_PROMPT=0       # answer to the minute prompt
uint8 SOURCE_SELF_REPORT=1  # reported between prompts
uint8 SOURCE_KEYPAD=2       # entered on the CAN keypad
uint8 SOURCE_SERVICE=3      # entered programmatically
uint8 SOURCE_CARRIED=4      # carried forward by the series rules (never entered)
std_msgs/Header header
uint8 value                 # 0-10
uint8 source
float64 run_time_s          # time since the run started [s]
uint32 minute_index         # minute of the run the rating belongs to (0 = start)
string channel              # where it was entered: keyboard, keypad, service
SessionInfo session
