"""Status levels and rows, in plain Python: what a core reports and a node publishes.

A status is named ``"<component>: <task>"`` (:func:`status_name`), carries a :class:`Level`
(``OK`` < ``WARN`` < ``ERROR`` < ``STALE``, the values of ``diagnostic_msgs/DiagnosticStatus``)
and a dict of values a monitor steers by. :mod:`road2track_ros.diagnostics` publishes them on
``/diagnostics``; algorithm cores return :class:`Status` rows without importing ROS.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import enum
from typing import Any


class Level(enum.IntEnum):
    """Level of a status (the values of ``diagnostic_msgs/DiagnosticStatus.level``)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def status_name(component: str, task: str) -> str:
    """Return the stable status name ``"<component>: <task>"``.

    :raises ValueError: ``component`` or ``task`` is empty or contains ``': '``.
    """
    for what, s in (('component', component), ('task', task)):
        if not s or ': ' in s:
            raise ValueError(f'diagnostics {what}: expected a non-empty name without ": ", '
                             f'got {s!r}')
    return f'{component}: {task}'


@dataclass(frozen=True)
class Status:
    """One status (maps 1:1 to ``diagnostic_msgs/DiagnosticStatus``).

    :param name: ``"<component>: <task>"`` (see :func:`status_name`).
    :param level: a :class:`Level` (or its int).
    :param message: the display text for a person; monitors read ``values``.
    :param values: key -> value; published as ``str(value)``.
    :param hardware_id: what the status is about (an interface, a file, the node).
    """

    name: str
    level: Level
    message: str
    values: Mapping[str, Any] = field(default_factory=dict)
    hardware_id: str = ''

    def __post_init__(self) -> None:
        """Coerce ``level`` to :class:`Level` (``ValueError`` for an unknown level)."""
        object.__setattr__(self, 'level', Level(int(self.level)))
