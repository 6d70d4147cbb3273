"""The demo's own rclpy node: it watches the graph (state, MSDV, MISC, aborts, diagnostics)."""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from road2track_interfaces.msg import Abort, MiscRating, MsdvState, VehicleState
from road2track_ros import names, qos
from road2track_ros.diagnostics import from_msg

#: The /diagnostics statuses the demo steers by (road2track_ros.diagnostics names); it reads
#: their values (``topics``, ``state``), never the display message.
RECORDER_STATUS, PLANNER_STATUS = 'recorder: recording', 'mpc_planner: plan'
#: the bridge's view of the MISC logger: it drives only while the logger beats
MISC_GATE_STATUS = 'can_bridge: misc logger'
#: the simulated vehicle's follower status (its timing: late steps, lost time)
VEHICLE_STATUS = 'vehicle_sim: follower'


class DemoMonitor:
    """The demo's own view of the graph: progress, planner state, aborts."""

    def __init__(self, sim_time: bool = False) -> None:
        # on simulated time the demo times the drive on /clock too (its limits and the final
        # standstill are then the same at every speed)
        self.node = rclpy.create_node('demo_monitor', parameter_overrides=[
            Parameter('use_sim_time', value=sim_time)])
        self.sim_time = sim_time
        self.state = None
        self.states = 0
        self.msdv = None
        self.misc: list[int] = []
        self.aborts: list[str] = []
        self.diag: dict[str, Any] = {}
        n = self.node
        self._state_sub = n.create_subscription(VehicleState, names.VEHICLE_STATE,
                                                self._on_state, qos.STREAM)
        n.create_subscription(MsdvState, names.MSDV_STATE, self._on_msdv, qos.STATUS)
        n.create_subscription(MiscRating, names.MISC_RATING,
                              lambda m: self.misc.append(int(m.value)), qos.EVENTS)
        n.create_subscription(Abort, names.ABORT,
                              lambda m: self.aborts.append(f'{m.source}: {m.reason}'),
                              qos.EVENTS)
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.STATUS)
        self.start_client = n.create_client(Trigger, names.PLANNER_START)

    def _on_state(self, msg: Any) -> None:
        self.state = msg
        self.states += 1

    def follow_truth(self) -> None:
        """Watch the drive on ``sim/truth`` (10 Hz) instead of ``vehicle/state`` (50 Hz).

        Once the loop is closed the demo needs the car's position and speed only for its
        progress lines and the final standstill; the simulated vehicle's noise-free state at a
        fifth of the rate costs the demo's process less (it shares the CPU with the nodes).
        """
        self.node.destroy_subscription(self._state_sub)
        self._state_sub = self.node.create_subscription(
            VehicleState, names.SIM_TRUTH, lambda m: setattr(self, 'state', m), qos.STREAM)

    def _on_msdv(self, msg: Any) -> None:
        self.msdv = msg

    def _on_diag(self, msg: Any) -> None:
        for s in map(from_msg, msg.status):
            self.diag[s.name] = s

    def spin(self, seconds: float) -> None:
        """Spin the monitor for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while True:
            rclpy.spin_once(self.node, timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def spin_drive(self, seconds: float, wall_limit_s: float = 30.0) -> None:
        """Spin for ``seconds`` of drive time (the node clock), at most ``wall_limit_s``."""
        t_end = self.now() + seconds
        wall_end = time.monotonic() + wall_limit_s
        while self.now() < t_end and time.monotonic() < wall_end:
            self.spin(0.05)

    def now(self) -> float:
        """Return the drive's time [s]: the node clock (``/clock`` on simulated time)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def status(self, name: str) -> Any:
        """Return the latest status ``name`` (a ``road2track_core.status.Status``)."""
        return self.diag.get(name)

    def close(self) -> None:
        """Destroy the monitor's node."""
        self.node.destroy_node()
