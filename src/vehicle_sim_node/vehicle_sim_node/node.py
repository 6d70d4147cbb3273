"""The simulated-vehicle node: parameters in, a vehicle on the CAN bus out.

All behaviour is in :mod:`vehicle_sim_node.sim` (vehicle + path follower) and
:mod:`vehicle_sim_node.runner` (the bus loop); the node maps parameters, publishes
``/diagnostics`` about the simulated follower, and ``sim/truth`` (the noise-free state).

Real time (default): the runner's thread steps the vehicle on the machine's clock. With
``use_sim_time:=true`` the vehicle steps once per ``/clock`` step (``clock_node``) and reports
each step on ``sim/progress``, so the clock waits for it (lock-step); its CAN frames are then
clocked by ``/clock``.
"""

from __future__ import annotations

import math

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from road2track_core import Level, Param, VehicleParamError, settings_kwargs
from road2track_core.can import DEFAULT_REMOTE_URL, BusSettings, CanConfigError
from road2track_core.vehicle import IDELTA, IPSI, IR, IVX, IX, IY, VEHICLE_PARAMS, VehicleParams
from road2track_interfaces.msg import VehicleState
from road2track_ros import check_ranges, declare_all, names, qos
from road2track_ros.clock import CLOCK, ProgressReporter, to_ns, uses_sim_time
from road2track_ros.diagnostics import Diagnostics
from road2track_ros.node_main import run_node
from vehicle_sim_node.errors import ConfigError
from vehicle_sim_node.runner import SimRunner
from vehicle_sim_node.sim import SIM_PARAMS, SimSettings, area_of

SIM_TRUTH = names.SIM_TRUTH   # road2track_interfaces/VehicleState, noise-free, 10 Hz

RO = True
PARAMS = [
    Param('bus.interface', 'remote', 'CAN backend: socketcan, virtual or remote', RO),
    Param('bus.channel', 'vcan0', 'SocketCAN / virtual channel name', RO),
    Param('bus.remote_url', DEFAULT_REMOTE_URL, 'python-can-remote server URL', RO),
    *SIM_PARAMS,  # vehicle_sim_node.sim: SimSettings checks them
    *VEHICLE_PARAMS,  # road2track_core.vehicle: VehicleParams checks them
]


def settings_from_params(v: dict) -> tuple[BusSettings, SimSettings]:
    """Map the parameter values onto the bus and simulator settings."""
    bus = BusSettings(interface=v['bus.interface'], channel=v['bus.channel'],
                      remote_url=v['bus.remote_url'])
    try:
        veh = VehicleParams(**{k.split('.', 1)[1]: v[k] for k in v if k.startswith('vehicle.')})
    except VehicleParamError as e:
        raise ConfigError(str(e)) from e
    sim = SimSettings(area=area_of(v['sim.area']), vehicle=veh,
                      **settings_kwargs(SIM_PARAMS, v))
    return bus, sim


class VehicleSimNode(Node):
    """A simulated test vehicle on the CAN bus (see the package README)."""

    def __init__(self) -> None:
        super().__init__('vehicle_sim_node')
        v = declare_all(self, PARAMS)
        self.add_on_set_parameters_callback(
            lambda changes: check_ranges({p.name: p for p in PARAMS}, changes))
        bus, sim = settings_from_params(v)
        self._diagnostics = Diagnostics(self, 'vehicle_sim', hardware_id=bus.describe())
        self._pub_truth = self.create_publisher(VehicleState, SIM_TRUTH, qos.STREAM)
        self.runner = SimRunner(bus, sim)
        self._sim_time = uses_sim_time(self)
        if self._sim_time:
            # simulated time: one vehicle step per /clock step, then report it (lock-step)
            self._step_ns = int(round(1e9 / sim.rate_hz))
            self._next_ns: int | None = None
            self._frames_sent = 0
            self._progress = ProgressReporter(self)
            self.runner.open()
            self.create_subscription(Clock, CLOCK, self._on_clock, qos.STATUS)
        else:
            self.runner.start()
        self.create_timer(1.0, self._diag)
        self.create_timer(0.1, self._truth)
        self.get_logger().info(f'simulated vehicle on {bus.describe()} at '
                               f'({sim.x0_m}, {sim.y0_m}) m on {sim.area.describe()}, '
                               f'{sim.rate_hz:g} Hz, '
                               f'{"simulated time (/clock)" if self._sim_time else "real time"}')

    def _on_clock(self, msg: Clock) -> None:
        t = to_ns(msg.clock)
        if self._next_ns is None or t - self._next_ns > 1_000_000_000:  # first / a jump
            self._next_ns = t
        while self._next_ns <= t:
            self._frames_sent += self.runner.step_once()
            self._next_ns += self._step_ns
        self._progress.report(t, self._frames_sent)

    def _truth(self) -> None:
        if not self.context.ok():  # shutting down (a timer can still fire once)
            return
        with self.runner.lock:
            x = self.runner.sim.x.copy()
            ax, ay = self.runner.sim.meas_ax, self.runner.sim.meas_ay
        m = VehicleState(ax_mps2=ax, ay_mps2=ay, az_mps2=0.0, roll_rate_radps=0.0,
                         pitch_rate_radps=0.0, yaw_rate_radps=float(x[IR]),
                         speed_mps=float(x[IVX]), steering_angle_rad=float(x[IDELTA]),
                         has_pose=True, x_m=float(x[IX]), y_m=float(x[IY]),
                         heading_rad=math.remainder(float(x[IPSI]), 2 * math.pi))
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = 'track'
        self._publish(self._pub_truth, m)

    def _diag(self) -> None:
        if not self.context.ok():
            return
        r = self.runner
        with r.lock:
            s = r.sim
            vals = {'engaged': s.engaged, 'stop_request': s.stop_request,
                    'follow_index': s.follow_index, 'path_points': len(s.path),
                    'speed_mps': round(float(s.x[IVX]), 3), 'x_m': round(float(s.x[IX]), 2),
                    'y_m': round(float(s.x[IY]), 2), 'steps': r.steps, 'overruns': r.overruns,
                    'max_late_ms': round(r.max_late_s * 1e3, 1), 'lost_s': round(r.lost_s, 3),
                    'tx_errors': r.tx_errors, 'last_error': r.last_error,
                    'edge_m': round(s.edge_m, 2), 'min_edge_m': round(s.min_edge_m, 2),
                    'left_area': s.left_area is not None, **s.rx_counts}
            fault, left = s.fault, s.left_area
        bad = s.rx_counts['crc_errors'] + s.rx_counts['dlc_errors']
        level = Level.ERROR if (r.last_error or left) else \
            Level.WARN if (fault or bad or r.lost_s) else Level.OK
        text = r.last_error or (f'left the area at ({left[1]:.1f}, {left[2]:.1f}) m, '
                                f't = {left[0]:.1f} s: stopped' if left else
                                'follower fault: end of streamed path' if fault else
                                f'{bad} bad frames from the suite' if bad else
                                f'real time not kept: the host stalled the vehicle for '
                                f'{r.lost_s:.1f} s in all (its drive is that much longer)'
                                if r.lost_s else 'running')
        self._diagnostics.publish(self._diagnostics.status('follower', level, text, vals))

    def _publish(self, pub, msg) -> None:
        try:
            pub.publish(msg)
        except Exception:  # noqa: BLE001 - only while the context is shutting down
            if self.context.ok():
                raise

    def close(self) -> None:
        """Stop the simulation thread (called by run_node on shutdown)."""
        self.runner.close()


def main(args: list[str] | None = None) -> int:
    """Run the node (``ros2 run vehicle_sim_node vehicle_sim_node``)."""
    return run_node(VehicleSimNode, args, config_errors=(CanConfigError,),
                    node_name='vehicle_sim_node')


if __name__ == '__main__':
    raise SystemExit(main())
