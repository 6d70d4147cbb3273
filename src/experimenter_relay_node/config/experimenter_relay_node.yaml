# experimenter_relay parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   experimenter_relay_node --ros-args --params-file experimenter_relay_node.yaml
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # DDS domain id of the experimenter domain (the laptop running road2track watch); must
    # differ from the vehicle domain (ROS_DOMAIN_ID).
    #   range 0 to 101
    experimenter.domain_id: 73
    # Accept MISC ratings (0-10) from the experimenter domain on misc/input and hand them to
    # the MISC logger (misc/submit). Off: the relay subscribes to nothing there.
    misc_input.enabled: false
    # Vehicle-graph topics to relay (a subset of the relayable status topics).
    topics: ["msdv/state", "misc/rating", "misc/prompt", "misc/ndrt", "session", "abort", "/diagnostics", "vehicle/state"]
