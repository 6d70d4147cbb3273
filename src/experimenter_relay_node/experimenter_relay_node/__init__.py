"""One-way relay from the vehicle graph to the experimenter domain (MSDV, MISC, bus status).

The face names the package's errors and its plain core; the node module (:mod:`.node`) imports
rclpy and is imported by module, so importing this face loads no ROS.
"""

from experimenter_relay_node.errors import Error, PipeError, RelayConfigError
from experimenter_relay_node.pipe import decode_misc, encode_misc, read_frame
from experimenter_relay_node.policy import RelaySettings, check_misc_input

__all__ = [
    'Error', 'PipeError', 'RelayConfigError', 'RelaySettings', 'check_misc_input',
    'decode_misc', 'encode_misc', 'read_frame',
]
