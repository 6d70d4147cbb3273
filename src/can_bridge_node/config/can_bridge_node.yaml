# can_bridge_node parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   can_bridge_node --ros-args --params-file can_bridge_node.yaml -p plan.expected_file:=plan.mcap
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # CAN backend: socketcan (can0 on the car, vcan0 in tests), virtual, or remote
    # (python-can-remote server on loopback)
    bus.interface: "remote"
    # SocketCAN / virtual channel name (unused for remote)
    bus.channel: "vcan0"
    # nominal CAN bit rate [bit/s] (SocketCAN: set by the system with ip link; recorded and
    # sent in the remote bus request)
    #   range 10000 to 8000000
    bus.bitrate: 500000
    # use CAN FD frames
    bus.fd: false
    # python-can-remote server URL (bus.interface remote); start the server with: road2track
    # can serve
    bus.remote_url: "ws://127.0.0.1:54701/"
    # YAML mapping from DBC signals to the vehicle state: a bundled name
    # (mapping_road2track.yaml, mapping_vw_mqb.yaml) or a path
    mapping.file: "mapping_road2track.yaml"
    # DBC overriding the mapping's dbc entry (path, bundled name or opendbc:NAME.dbc); empty:
    # the mapping's
    mapping.dbc: ""
    # SHA-256 (64 hex digits) of the only plan the bridge streams; any other plan on the plan
    # topic is rejected and reported
    plan.expected_sha256: ""
    # plan file (MCAP or CSV) whose SHA-256 is the expected one (alternative to
    # plan.expected_sha256)
    plan.expected_file: ""
    # with no expected plan, stream any self-consistent plan (simulation and demo only; never
    # on the test vehicle)
    plan.allow_unverified: false
    # plan time streamed ahead of the vehicle progress [s]
    #   range 0.5 to 120
    stream.lookahead_s: 8.0
    # rate of path streaming and command frames [Hz]
    #   range 1 to 200
    stream.rate_hz: 20.0
    # new plan points sent per cycle at most
    #   range 1 to 1000
    stream.max_new_points_per_tick: 40
    # window points re-sent per cycle (round robin)
    #   range 0 to 1000
    stream.refresh_points_per_tick: 4
    # heartbeat frame rate [Hz]
    #   range 0.1 to 100
    stream.heartbeat_rate_hz: 10.0
    # largest speed ever sent [m/s] (paper: 11.1)
    #   range 0.1 to 60
    safety.max_speed_mps: 11.1
    # largest |longitudinal acceleration| of a streamed plan point [m/s^2]
    #   range 0.1 to 20
    safety.max_abs_ax_mps2: 4.1
    # largest |lateral acceleration| of a streamed plan point [m/s^2]
    #   range 0.1 to 20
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
    #   range 0 to 30
    safety.margin_m: 0.0
    # SHA-256 (64 hex digits) the guarded area must have; empty: not checked
    safety.expected_area_sha256: ""
    # test area the bridge guards and streams plans for: GeoJSON (WGS84) or a YAML polygon
    # with no-go zones, as road2track plan --area; empty: the area recorded in
    # plan.expected_file, else the safety.x/y box
    safety.area_file: ""
    # metric frame of a GeoJSON safety.area_file: enu or utm (as road2track plan
    # --area-frame)
    safety.area_frame: "enu"
    # engage only while the planner publishes plan/target (planner/start); its silence after
    # engaging stops the vehicle
    engage.require_planner_target: true
    # engage only while the MISC logger (the participant stop rule, MISC >= 6) beats on
    # misc/heartbeat; its silence after engaging stops the vehicle (false: simulations and
    # bus tests without a logger, never a participant run)
    engage.require_misc_logger: true
    # plan/target silence that counts as plan lost [s]
    #   range 0.05 to 10
    engage.target_timeout_s: 0.5
    # no frame at all for this long: bus silent [s]
    #   range 0.02 to 10
    supervision.bus_silence_s: 0.25
    # first reconnect delay [s] (doubles)
    #   range 0.01 to 10
    supervision.reconnect_min_s: 0.1
    # largest reconnect delay [s]
    #   range 0.01 to 60
    supervision.reconnect_max_s: 2.0
    # a reported vehicle position this far outside the test area (or inside a no-go zone)
    # stops the vehicle [m] (buses that report a pose)
    #   range 0.01 to 50
    safety.pose_tolerance_m: 1.0
    # misc/heartbeat silence that counts as the MISC logger lost [s] (it beats every 0.2 s)
    #   range 0.5 to 30
    engage.misc_timeout_s: 2.0
    # publish every received / sent frame on can/rx, can/tx
    publish.frames: true
    # also publish every state as vehicle/odometry (nav_msgs/Odometry, where the bus reports
    # a pose) and vehicle/imu (sensor_msgs/Imu)
    publish.odometry_imu: true
    # accelerometer noise, 1 sigma [m/s^2] (the vehicle/imu linear_acceleration_covariance)
    #   range 1e-06 to 10
    noise.accel_mps2: 0.05
    # gyro noise, 1 sigma [rad/s] (vehicle/imu and vehicle/odometry angular covariances)
    #   range 1e-07 to 1
    noise.rate_radps: 0.002
    # speed noise, 1 sigma [m/s] (vehicle/odometry twist covariance)
    #   range 1e-06 to 10
    noise.speed_mps: 0.01
    # position noise, 1 sigma [m] (vehicle/odometry pose covariance; buses that report a
    # pose)
    #   range 1e-06 to 100
    noise.position_m: 0.02
    # heading noise, 1 sigma [rad] (vehicle/odometry pose covariance)
    #   range 1e-07 to 3.2
    noise.heading_rad: 0.002
    # periodic /diagnostics rate [Hz] (faults are also published at once)
    #   range 0.1 to 50
    publish.diagnostics_rate_hz: 1.0
    # configure and activate at start (false: wait for ros2 lifecycle set /can_bridge_node
    # configure, then activate)
    lifecycle.autostart: true
    # accept use_sim_time on a SocketCAN interface that is not a virtual vcan (never on the
    # test vehicle)
    clock.allow_sim_time_on_socketcan: false
    # use_sim_time: the sim/progress participant after whose step the bridge steps (the
    # simulated vehicle)
    clock.lockstep_after: "vehicle_sim_node"
