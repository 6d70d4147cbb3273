# vehicle_sim_node parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   vehicle_sim_node --ros-args --params-file vehicle_sim_node.yaml
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # CAN backend: socketcan, virtual or remote
    bus.interface: "remote"
    # SocketCAN / virtual channel name
    bus.channel: "vcan0"
    # python-can-remote server URL
    bus.remote_url: "ws://127.0.0.1:54701/"
    # vehicle bus rate and simulation step [Hz]
    #   range 1 to 1000
    sim.rate_hz: 50.0
    # start position X, track frame [m]
    sim.x0_m: 15.0
    # start position Y, track frame [m]
    sim.y0_m: 65.0
    # start heading, counter-clockwise from +X [rad]
    sim.psi0_rad: 0.0
    # the test area: a plan file (.mcap / .csv: the plan's own area), an area file (GeoJSON,
    # ENU frame, or a YAML polygon), or '' for the paper's 175 m x 70 m rectangle; leaving it
    # stops the vehicle with a follower fault
    sim.area: ""
    # the follower's minimum speed while driving (commanded stops excepted) [m/s]
    #   range 0.1 to 5
    follower.min_speed_mps: 1.0
    # pure-pursuit look-ahead at standstill [m]
    #   range 0.5 to 20
    follower.lookahead_min_m: 2.0
    # pure-pursuit look-ahead per m/s [s]
    #   range 0 to 5
    follower.lookahead_time_s: 0.4
    # speed controller gain [1/s]
    #   range 0.01 to 20
    follower.speed_gain_1ps: 1.5
    # deceleration on a stop request [m/s^2]
    #   range 0.1 to 10
    follower.stop_decel_mps2: 2.5
    # command frame silence after which the follower stops by itself [s]
    #   range 0.02 to 10
    follower.command_timeout_s: 0.3
    # accelerometer noise, 1 sigma [m/s^2]
    #   range 0 to 5
    noise.accel_mps2: 0.05
    # gyro noise, 1 sigma [rad/s]
    #   range 0 to 1
    noise.rate_radps: 0.002
    # speed noise, 1 sigma [m/s]
    #   range 0 to 2
    noise.speed_mps: 0.01
    # position noise, 1 sigma [m]
    #   range 0 to 5
    noise.pos_m: 0.02
    # heading noise, 1 sigma [rad]
    #   range 0 to 1
    noise.heading_rad: 0.002
    # random seed of the sensor noise
    noise.seed: 1
    # bicycle model: m [kg] (default VW e-Golf)
    #   range 1 to 1000000
    vehicle.m_kg: 1615.0
    # bicycle model: izz [kgm2] (default VW e-Golf)
    #   range 1 to 100000000
    vehicle.izz_kgm2: 2500.0
    # bicycle model: lf [m] (default VW e-Golf)
    #   range 0.01 to 100
    vehicle.lf_m: 1.05
    # bicycle model: lr [m] (default VW e-Golf)
    #   range 0.01 to 100
    vehicle.lr_m: 1.58
    # bicycle model: cf [npr] (default VW e-Golf)
    #   range 1 to 100000000
    vehicle.cf_npr: 90000.0
    # bicycle model: cr [npr] (default VW e-Golf)
    #   range 1 to 100000000
    vehicle.cr_npr: 90000.0
