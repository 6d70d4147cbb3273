# vehicle_sim_node parameters (ROS params file); all read-only, set at start-up.
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # CAN backend: socketcan, virtual or remote
    bus.interface: 'remote'
    # SocketCAN / virtual channel name
    bus.channel: 'vcan0'
    # python-can-remote server URL
    bus.remote_url: 'ws://127.0.0.1:54701/'
    # vehicle bus rate and simulation step [Hz]
    sim.rate_hz: 50.0
    # start position X, track frame [m]
    sim.x0_m: 15.0
    # start position Y, track frame [m]
    sim.y0_m: 65.0
    # start heading, counter-clockwise from +X [rad]
    sim.psi0_rad: 0.0
    # the follower's minimum speed while driving (commanded stops excepted) [m/s]
    follower.min_speed_mps: 1.0
    # pure-pursuit look-ahead at standstill [m]
    follower.lookahead_min_m: 2.0
    # pure-pursuit look-ahead per m/s [s]
    follower.lookahead_time_s: 0.4
    # speed controller gain [1/s]
    follower.speed_gain_1ps: 1.5
    # deceleration on a stop request [m/s^2]
    follower.stop_decel_mps2: 2.5
    # command frame silence after which the follower stops by itself [s]
    follower.command_timeout_s: 0.3
    # accelerometer noise, 1 sigma [m/s^2]
    noise.accel_mps2: 0.05
    # gyro noise, 1 sigma [rad/s]
    noise.rate_radps: 0.002
    # speed noise, 1 sigma [m/s]
    noise.speed_mps: 0.01
    # position noise, 1 sigma [m]
    noise.pos_m: 0.02
    # heading noise, 1 sigma [rad]
    noise.heading_rad: 0.002
    # random seed of the sensor noise
    noise.seed: 1
    # bicycle model: m [kg] (default VW e-Golf)
    vehicle.m_kg: 1615.0
    # bicycle model: izz [kgm2] (default VW e-Golf)
    vehicle.izz_kgm2: 2500.0
    # bicycle model: lf [m] (default VW e-Golf)
    vehicle.lf_m: 1.05
    # bicycle model: lr [m] (default VW e-Golf)
    vehicle.lr_m: 1.58
    # bicycle model: cf [npr] (default VW e-Golf)
    vehicle.cf_npr: 90000.0
    # bicycle model: cr [npr] (default VW e-Golf)
    vehicle.cr_npr: 90000.0
