"""Live running MSDV (ISO 2631-1) from the vehicle state topic, and the watch view.

The face names the package's errors and its plain core; the node module (:mod:`.node`) imports
rclpy and is imported by module, so importing this face loads no ROS.
"""

from msdv_monitor_node.errors import ConfigError, Error
from msdv_monitor_node.watch_view import AxisView, WatchModel, render

__all__ = ['AxisView', 'ConfigError', 'Error', 'WatchModel', 'render']
