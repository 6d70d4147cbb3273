"""ROS 2 helpers shared by the suite's nodes: topic names, QoS, declared parameters, main().

The face names what needs no rclpy at import time: the topic names, the vehicle graph's
domains and the parameter checks.  :mod:`road2track_ros.node_main` (``run_node``),
:mod:`road2track_ros.qos` and :mod:`road2track_ros.stamps` import rclpy or the messages, so they
are imported by module (``from road2track_ros import qos``), and importing this face, e.g. for
:class:`~road2track_core.status.Status` rows, stays free of ROS.
"""

from road2track_ros import names
from road2track_ros.domains import (
    DOMAIN,
    EXPERIMENTER_DOMAIN_ID,
    DomainBusyError,
    DomainError,
    VehicleGraphError,
    apply_vehicle_discovery,
    experimenter_environ,
    reserve_free_domain,
    vehicle_domain_id,
)
from road2track_ros.params import ParamError, check_ranges, declare_all

__all__ = [
    'DOMAIN', 'EXPERIMENTER_DOMAIN_ID', 'DomainBusyError', 'DomainError', 'ParamError',
    'VehicleGraphError', 'apply_vehicle_discovery', 'check_ranges', 'declare_all',
    'experimenter_environ', 'names', 'reserve_free_domain', 'vehicle_domain_id',
]
