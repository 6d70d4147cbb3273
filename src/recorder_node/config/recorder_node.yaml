# recorder parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   recorder_node --ros-args --params-file recorder_node.yaml -p output.path:=/data/P33_track
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # rosbag2 bag directory to write (metadata.yaml and <bag>_0.mcap, <bag>_1.mcap, ...
    # splits); empty = recordings/road2track_<UTC start> below the working directory. A path
    # ending in .mcap writes a loose MCAP file (splits run_000.mcap, ...)
    output.path: ""
    # Topics to record (names or re:<regex>); empty = every topic.
    topics: [""]
    # Topics never recorded (names or re:<regex>).
    exclude_topics: [""]
    # Also record hidden topics (a name part starting with _).
    include_hidden_topics: false
    # How often new topics and nodes are looked for [s].
    #   range 0.05 to 60
    discovery.interval_s: 1.0
    # Subscription queue depth (at least the publisher's) [messages]; deep, so that a moment
    # without CPU does not overflow it (DDS keeps the queue in its own threads).
    #   range 1 to 1000000
    qos.depth: 10000
    # Chunk compression: zstd, lz4 or none.
    storage.compression: "zstd"
    # The open chunk is written and fsync-ed at least this often; the most a crash or power
    # loss can lose [s].
    #   range 0.05 to 1
    storage.chunk_interval_s: 0.5
    # A chunk is also written when it grows beyond this [bytes].
    #   range 4096 to 1073741824
    storage.chunk_size_bytes: 4194304
    # fsync every chunk (only a throw-away disk may turn it off).
    storage.fsync: true
    # Split to a new file beyond this size [bytes] (0 = never, else at least 65536).
    #   range 0 to 1125899906842624
    storage.max_bag_size_bytes: 0
    # Split to a new file after this long [s] (0 = never, else at least 1).
    #   range 0 to 10000000
    storage.max_bag_duration_s: 0.0
    # Report back-pressure when this many messages wait to be written [messages].
    #   range 1 to 100000000
    queue.warn_messages: 20000
    # Beyond this many waiting messages new ones are dropped (counted and reported) rather
    # than exhausting the memory [messages] (at least queue.warn_messages).
    #   range 1 to 100000000
    queue.max_messages: 2000000
    # Participant id for the session metadata (the session topic, if published, is used where
    # this is empty).
    session.participant_id: ""
    # Condition: on-road, test-track or generated.
    session.condition: ""
    # Session number of the participant (0 = unknown).
    #   range 0 to 100000
    session.session_number: 0
    # Run id for the session metadata.
    session.run_id: ""
    # Planned ride length [s] (0 = unknown).
    #   range 0 to 1000000
    session.planned_duration_s: 0.0
    # Ask every other node for its parameters once and write them into the
    # road2track.parameters metadata.
    parameters.collect: true
    # Status on /diagnostics this often [s].
    #   range 0.1 to 60
    diagnostics.period_s: 1.0
    # Log a one-line status this often [s]; 0 = never.
    #   range 0 to 3600
    status.log_period_s: 0.0
