"""A simulated vehicle on the CAN bus: bicycle-model path follower and 50 Hz bus.

The face names the package's errors and its plain core; the node modules
(:mod:`.node`, :mod:`.clock_node`) import rclpy and are imported by module, so importing this
face loads no ROS.
"""

from vehicle_sim_node.errors import ClockConfigError, ConfigError, Error
from vehicle_sim_node.runner import SimRunner
from vehicle_sim_node.sim import SimSettings, VehicleSim
from vehicle_sim_node.sim_clock import ClockSettings, LockStepClock

__all__ = [
    'ClockConfigError', 'ClockSettings', 'ConfigError', 'Error', 'LockStepClock', 'SimRunner',
    'SimSettings', 'VehicleSim',
]
