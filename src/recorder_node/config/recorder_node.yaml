# recorder_node parameters (ROS params-file format); all read-only, set at start-up:
#   recorder_node --ros-args --params-file recorder_node.yaml -p output.path:=/data/P33_track
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    output.path: ""                   # bag directory; empty: recordings/road2track_<UTC start>
    topics: [""]                      # names or re:<regex>; empty: every topic
    exclude_topics: [""]
    include_hidden_topics: false
    discovery.interval_s: 1.0         # new topics and nodes looked for this often [s]
    qos.depth: 10000                  # subscription depth [messages]
    storage.compression: zstd         # zstd | lz4 | none
    storage.chunk_interval_s: 0.5     # chunk written + fsync-ed this often: the most a crash loses [s]
    storage.chunk_size_bytes: 4194304
    storage.fsync: true
    storage.max_bag_size_bytes: 0     # split beyond this size; 0 = never
    storage.max_bag_duration_s: 0.0   # split after this long [s]; 0 = never
    queue.warn_messages: 20000        # back-pressure reported from here
    queue.max_messages: 2000000       # beyond: dropped, counted, reported
    session.participant_id: ""        # the session topic fills what is empty
    session.condition: ""             # on-road | test-track | generated
    session.session_number: 0
    session.run_id: ""
    session.planned_duration_s: 0.0
    parameters.collect: true          # other nodes' parameters into road2track.parameters
    diagnostics.period_s: 1.0
    status.log_period_s: 0.0          # one status line in the log this often; 0 = never
