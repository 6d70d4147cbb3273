# player parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   player_node --ros-args --params-file player_node.yaml -p bag.path:=run.mcap
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # Recording to play: a rosbag2 bag directory or an MCAP file (this or bag.paths is
    # required).
    bag.path: ""
    # Several files played one after the other as one recording, e.g. the split files
    # run_000.mcap, run_001.mcap, ... of one run.
    bag.paths: [""]
    # Time scale: 2.0 plays twice as fast; 0 = as fast as possible.
    #   range 0 to 1000
    rate: 1.0
    # Topics to publish (names or re:<regex>); empty = every recorded topic except /rosout
    # and /parameter_events.
    topics: [""]
    # Topics never published (names or re:<regex>).
    exclude_topics: [""]
    # Wait this long after creating the publishers, so that subscribers are discovered before
    # the first message [s].
    #   range 0 to 60
    start_delay_s: 2.0
    # Replay the recorded CAN frames onto this bus: socketcan, virtual or remote; empty = no
    # CAN replay.
    can.interface: ""
    # Bus channel (socketcan: vcan0, can0; virtual: any name).
    can.channel: "vcan0"
    # python-can-remote server (remote bus).
    can.remote_url: "ws://127.0.0.1:54701/"
    # Recorded CanFrame topics whose frames go onto the bus.
    can.topics: ["can/rx"]
    # Send only frames the suite had received (what the vehicle sent), not the suite's own.
    can.only_rx: true
    # Frame timing from the recorder's receive time (log, in step with the topics) or the
    # frame's own stamp (stamp).
    can.time_source: "log"
    # Publish /clock (rosgraph_msgs/Clock) at the recorded time, so nodes with use_sim_time
    # run on the recording's time (road2track replay sets it unless --no-clock).
    clock.publish: false
    # Recorded time between two /clock messages at most [s].
    #   range 0.001 to 1
    clock.period_s: 0.01
    # Also publish the recorded bus-derived topics (vehicle/state, can/rx, can/tx,
    # misc/keypad) while replaying onto a bus.
    can.publish_bus_topics: false
