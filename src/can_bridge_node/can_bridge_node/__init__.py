"""DBC-driven CAN bridge between the suite and the vehicle's path follower and bus.

The face names the package's errors and its plain core; the node module (:mod:`.node`) imports
rclpy and is imported by module, so importing this face loads no ROS.
"""

from can_bridge_node.errors import ConfigError, Error, SafetyError
from can_bridge_node.logs import TruncatedLogError, decode_frames, read_log, write_states_csv
from can_bridge_node.mapping import (
    VehicleMapping,
    is_suite_mapping,
    load_mapping,
    own_id_collisions,
    suite_ids,
)

__all__ = [
    'ConfigError', 'Error', 'SafetyError', 'TruncatedLogError', 'VehicleMapping',
    'decode_frames', 'is_suite_mapping', 'load_mapping', 'own_id_collisions', 'read_log',
    'suite_ids', 'write_states_csv',
]
