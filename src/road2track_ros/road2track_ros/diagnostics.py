"""One node's statuses on ``/diagnostics``, with stable names.

Anchor: ros/diagnostics ``diagnostic_updater`` (not on PyPI), reduced to what the nodes need.
Every node publishes ``diagnostic_msgs/DiagnosticArray`` through one :class:`Diagnostics`:

- a status is named ``"<component>: <task>"`` (``'can_bridge: bus'``, ``'mpc_planner: plan'``),
  where the component is the node's fixed short name, not its (remappable) ROS name, so a
  monitor can look a status up by its exact name; the node instance is in ``hardware_id``;
- the level is a :class:`Level` (``OK`` < ``WARN`` < ``ERROR`` < ``STALE``; ``max`` of two
  levels is the worse one);
- the values are a dict, published as key/value strings (``str(value)``). A monitor steers by
  these values (``state``, ``topics``), never by the display ``message``.

The plain part (:class:`~road2track_core.status.Level`, :class:`~road2track_core.status.Status`,
:func:`~road2track_core.status.status_name`) lives in :mod:`road2track_core.status`; algorithm
cores return its rows without importing ROS.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from road2track_core import Level, Status, status_name
import road2track_ros.names as names

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus


def to_msg(status: Status) -> DiagnosticStatus:
    """Return ``status`` as a ``diagnostic_msgs/DiagnosticStatus``."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    return DiagnosticStatus(
        level=bytes([int(status.level)]), name=status.name, message=status.message,
        hardware_id=status.hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in status.values.items()])


def from_msg(msg: DiagnosticStatus) -> Status:
    """Return a received ``DiagnosticStatus`` as a :class:`Status` (values as strings)."""
    level = msg.level if isinstance(msg.level, int) else int.from_bytes(msg.level, 'little')
    return Status(msg.name, Level(level), msg.message,
                  {kv.key: kv.value for kv in msg.values}, msg.hardware_id)


class Diagnostics:
    """The ``/diagnostics`` publisher of one node, naming its statuses ``"<component>: ..."``.

    :param node: the node publishing.
    :param component: the node's fixed short name (``'msdv_monitor'``).
    :param hardware_id: default ``hardware_id`` of its statuses (the node's fully qualified
        name when empty).
    """

    def __init__(self, node: Any, component: str, hardware_id: str = '') -> None:
        status_name(component, 'x')  # validates the component
        self.node = node
        self.component = component
        self.hardware_id = hardware_id or node.get_fully_qualified_name()
        from diagnostic_msgs.msg import DiagnosticArray

        from road2track_ros import qos  # lazy: qos imports rclpy; the status rows need none

        self._pub = node.create_publisher(DiagnosticArray, names.DIAGNOSTICS, qos.STATUS)

    def status(self, task: str, level: Level | int, message: str,
               values: Mapping[str, Any] | None = None, hardware_id: str | None = None
               ) -> Status:
        """Return the status ``"<component>: <task>"`` of this node."""
        return Status(status_name(self.component, task), Level(int(level)), message,
                      dict(values or {}),
                      self.hardware_id if hardware_id is None else hardware_id)

    def array(self, statuses: Iterable[Status]) -> DiagnosticArray:
        """Return ``statuses`` as a stamped ``DiagnosticArray``.

        :raises ValueError: a status is not named ``"<component>: <task>"`` of this node.
        """
        from diagnostic_msgs.msg import DiagnosticArray

        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        prefix = f'{self.component}: '
        for s in statuses:
            if not s.name.startswith(prefix) or len(s.name) == len(prefix):
                raise ValueError(f'diagnostics of {self.component}: expected a status named '
                                 f'"{prefix}<task>", got {s.name!r}')
            arr.status.append(to_msg(s))
        return arr

    def publish(self, *statuses: Status) -> None:
        """Publish ``statuses`` in one array (nothing while the context shuts down)."""
        if not self.node.context.ok():  # shutting down (a timer can still fire once)
            return
        arr = self.array(statuses)
        try:
            self._pub.publish(arr)
        except Exception:  # noqa: BLE001 - only while the context is shutting down
            if self.node.context.ok():
                raise
