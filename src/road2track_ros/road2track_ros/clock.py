"""The node's clock for the suite's nodes: wall time on the car, simulated time with ``/clock``.

Every node reads time through its ROS clock (``node.get_clock()``), never ``time.monotonic()``
or ``time.time()`` for pacing, timeouts or stamps, so that ``use_sim_time:=true`` and a
``/clock`` publisher (``clock_node`` of vehicle_sim_node, or ``road2track replay``) drive the
whole graph in simulated time. The pure cores keep their injected clocks; a node hands them
:func:`node_clock`.

Lock-step: with simulated time the clock source does not advance ``/clock`` past the slowest
participant by more than one step. A participant (the simulated vehicle, the CAN bridge)
publishes on :data:`SIM_PROGRESS` a ``std_msgs/Header`` whose ``frame_id`` is its name and whose
``stamp`` is the last simulated time it has fully processed. A participant that sends CAN
frames appends ``#N``, the number of frames it has sent in all, so the next one in the
lock-step (the bridge) waits until it has received them.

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


def to_ns(stamp: Any) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def parse_progress(frame_id: str) -> tuple[str, int | None]:
    """Return (participant, frames sent in all or None) of a progress message's frame_id."""
    name, sep, count = frame_id.partition('#')
    return name, (int(count) if sep and count.isdigit() else None)


class ProgressReporter:
    """Publish a lock-step participant's progress on :data:`SIM_PROGRESS`.

    :param node: the participant (a node with ``use_sim_time``).
    :param name: the name it reports under (default: the node's name).
    """

    def __init__(self, node: Any, name: str | None = None) -> None:
        from std_msgs.msg import Header

        from road2track_ros import qos  # lazy: qos imports rclpy; this module takes a node
        self._node = node
        self._header = Header
        self.name = name or node.get_name()
        self._pub = node.create_publisher(Header, SIM_PROGRESS, qos.STREAM)

    def report(self, t_ns: int, frames: int | None = None) -> None:
        """Report that simulated time up to ``t_ns`` is processed (``frames`` sent in all)."""
        m = self._header(frame_id=self.name if frames is None else f'{self.name}#{frames}')
        m.stamp.sec, m.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
        try:
            self._pub.publish(m)
        except Exception:  # noqa: BLE001 - only while the context is shutting down
            if self._node.context.ok():
                raise
