# experimenter_relay_node parameters (all read-only: set them at start-up).
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    experimenter.domain_id: 73      # ROS_DOMAIN_ID of the experimenter's laptop (road2track watch)
    misc_input.enabled: false       # accept MISC 0-10 from the laptop on misc/input
    topics: ["msdv/state", "misc/rating", "misc/prompt", "misc/ndrt", "session", "abort", "vehicle/state", "/diagnostics"]
