"""The node's clock for the suite's nodes: wall time on the car, simulated time with ``/clock``.

Every node reads time through its ROS clock (``node.get_clock()``), never ``time.monotonic()``
or ``time.time()`` for pacing, timeouts or stamps, so that ``use_sim_time:=true`` and a
``/clock`` publisher (``clock_node`` of vehicle_sim_node, or ``road2track replay``) drive the
whole graph in simulated time. The pure cores keep their injected clocks; a node hands them
:func:`node_clock`.

Lock-step: with simulated time the clock source does not advance ``/clock`` past the slowest
participant by more than one step. A participant (the simulated vehicle, the CAN bridge)
publishes on :data:`SIM_PROGRESS` a ``std_msgs/Header`` whose ``frame_id`` is its name and whose
``stamp`` is the last simulated time it has fully processed.

No rclpy import: the functions take a node.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

CLOCK = '/clock'               # rosgraph_msgs/Clock (absolute: one clock per ROS domain)
SIM_PROGRESS = 'sim/progress'  # std_msgs/Header: frame_id = participant, stamp = done up to


def node_seconds(node: Any) -> float:
    """Return the node's clock as float seconds (simulated time with ``use_sim_time``)."""
    return node.get_clock().now().nanoseconds * 1e-9


def node_clock(node: Any) -> Callable[[], float]:
    """Return a zero-argument clock [s] reading the node's ROS clock (for the pure cores)."""
    clock = node.get_clock()
    return lambda: clock.now().nanoseconds * 1e-9


def uses_sim_time(node: Any) -> bool:
    """True if the node runs on simulated time (parameter ``use_sim_time``)."""
    return bool(node.get_parameter('use_sim_time').value)
