# can_bridge_node parameters (ROS params file). Every parameter is read-only: set it at
# start-up (--params-file this.yaml or --ros-args -p name:=value).
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # CAN backend: socketcan (can0 on the car, vcan0 in tests), virtual, or remote (python-can-remote server on loopback)
    bus.interface: 'remote'
    # SocketCAN / virtual channel name (unused for remote)
    bus.channel: 'vcan0'
    # nominal CAN bit rate [bit/s] (SocketCAN: set by the system with ip link; recorded and sent in the remote bus request)
    bus.bitrate: 500000
    # use CAN FD frames
    bus.fd: false
    # python-can-remote server URL (bus.interface remote); start the server with: road2track can serve
    bus.remote_url: 'ws://127.0.0.1:54701/'
    # YAML mapping from DBC signals to the vehicle state: a bundled name (mapping_road2track.yaml, mapping_vw_mqb.yaml) or a path
    mapping.file: 'mapping_road2track.yaml'
    # DBC overriding the mapping's dbc entry (path, bundled name or opendbc:NAME.dbc); empty: the mapping's
    mapping.dbc: ''
    # SHA-256 (64 hex digits) of the only plan the bridge streams; any other plan on the plan topic is rejected and reported
    plan.expected_sha256: ''
    # plan file (MCAP or CSV) whose SHA-256 is the expected one (alternative to plan.expected_sha256)
    plan.expected_file: ''
    # with no expected plan, stream any self-consistent plan (simulation and demo only; never on the test vehicle)
    plan.allow_unverified: false
    # plan time streamed ahead of the vehicle progress [s]
    stream.lookahead_s: 8.0
    # rate of path streaming and command frames [Hz]
    stream.rate_hz: 20.0
    # new plan points sent per cycle at most
    stream.max_new_points_per_tick: 40
    # window points re-sent per cycle (round robin)
    stream.refresh_points_per_tick: 4
    # heartbeat frame rate [Hz]
    stream.heartbeat_rate_hz: 10.0
    # largest speed ever sent [m/s] (paper: 11.1)
    safety.max_speed_mps: 11.1
    # largest |longitudinal acceleration| of a streamed plan point [m/s^2]
    safety.max_abs_ax_mps2: 4.1
    # largest |lateral acceleration| of a streamed plan point [m/s^2]
    safety.max_abs_ay_mps2: 4.5
    # track bound, X minimum [m] (track frame)
    safety.x_min_m: 0.0
    # track bound, X maximum [m]
    safety.x_max_m: 175.0
    # track bound, Y minimum [m]
    safety.y_min_m: 0.0
    # track bound, Y maximum [m]
    safety.y_max_m: 70.0
    # distance every streamed point keeps inside the bounds [m]
    safety.margin_m: 0.0
    # a reported vehicle position this far outside the track bounds stops the vehicle [m] (buses that report a pose)
    safety.pose_tolerance_m: 1.0
    # engage only while the planner publishes plan/target (planner/start); its silence after engaging stops the vehicle
    engage.require_planner_target: true
    # engage only while the MISC logger (the participant stop rule, MISC >= 6) beats on misc/heartbeat; its silence after engaging stops the vehicle
    engage.require_misc_logger: true
    # misc/heartbeat silence that counts as the MISC logger lost [s] (it beats every 0.2 s)
    engage.misc_timeout_s: 2.0
    # plan/target silence that counts as plan lost [s]
    engage.target_timeout_s: 0.5
    # no frame at all for this long: bus silent [s]
    supervision.bus_silence_s: 0.25
    # first reconnect delay [s] (doubles)
    supervision.reconnect_min_s: 0.1
    # largest reconnect delay [s]
    supervision.reconnect_max_s: 2.0
    # publish every received / sent frame on can/rx, can/tx
    publish.frames: true
    # also publish every state as vehicle/odometry (nav_msgs/Odometry, where the bus reports a pose) and vehicle/imu (sensor_msgs/Imu)
    publish.odometry_imu: true
    # 1-sigma noise of the car's sensors, stated in the vehicle/imu and vehicle/odometry covariances (defaults: the simulated vehicle's)
    noise.accel_mps2: 0.05
    noise.rate_radps: 0.002
    noise.speed_mps: 0.01
    noise.position_m: 0.02
    noise.heading_rad: 0.002
    # periodic /diagnostics rate [Hz] (faults are also published at once)
    publish.diagnostics_rate_hz: 1.0
    # configure and activate at start (false: the managed node waits for
    # ros2 lifecycle set /can_bridge_node configure, then activate)
    lifecycle.autostart: true
