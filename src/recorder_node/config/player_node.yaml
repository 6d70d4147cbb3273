# player_node parameters (ROS params-file format); all read-only:
#   player_node --ros-args --params-file player_node.yaml -p bag.path:=run.mcap
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    bag.path: ""                      # required (or bag.paths)
    bag.paths: [""]                   # several files played as one recording (split files)
    rate: 1.0                         # 2 = twice as fast; 0 = as fast as possible
    topics: [""]                      # empty: every topic but /rosout and /parameter_events
    exclude_topics: [""]
    start_delay_s: 2.0                # subscribers are discovered before the first message [s]
    can.interface: ""                 # socketcan | virtual | remote; empty: no CAN replay
    can.channel: vcan0
    can.remote_url: ws://127.0.0.1:54701/
    can.topics: ["can/rx"]
    can.only_rx: true
    can.time_source: log              # log (recorder receive time) | stamp (bus time)
    clock.publish: false              # /clock at the recorded time (road2track replay: on)
    clock.period_s: 0.01              # recorded time between two /clock messages at most [s]
    can.publish_bus_topics: false
