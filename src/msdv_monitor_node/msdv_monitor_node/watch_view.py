"""What ``road2track watch`` shows: live MSDV, the latest MISC rating, node and bus status.

:class:`WatchModel` keeps the latest of each input as plain values (no rclpy: the command's ROS
node copies message fields in) and :func:`render` turns it into a rich renderable, so the screen
is testable without a terminal or DDS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time

from rich.console import Group
from rich.table import Table
from rich.text import Text

UNITS = {'x': 'm/s^1.5', 'y': 'm/s^1.5', 'z': 'm/s^1.5', 'roll': 'rad/s^1.5',
         'pitch': 'rad/s^1.5', 'yaw': 'rad/s^1.5'}
LEVELS = {0: ('OK', 'green'), 1: ('WARN', 'yellow'), 2: ('ERROR', 'bold red'),
          3: ('STALE', 'magenta')}
MISC_SOURCES = {0: 'prompt', 1: 'self-report', 2: 'keypad', 3: 'service', 4: 'carried'}


@dataclass
class AxisView:
    """One axis of the latest MSDV state."""

    axis: str
    weighting: str
    k: float
    msdv: float
    rms: float


@dataclass
class StatusView:
    """One diagnostics status (the CAN bridge's is the bus status)."""

    name: str
    level: int
    message: str
    values: dict[str, str]
    received: float


@dataclass
class WatchModel:
    """The latest inputs, with their receive times (``time.monotonic()``)."""

    domain_id: int | None = None
    stale_s: float = 3.0
    axes: list[AxisView] = field(default_factory=list)
    msdv_total: float = 0.0
    duration_s: float = 0.0
    samples: int = 0
    rejected: int = 0
    restarts: int = 0
    msdv_received: float | None = None
    misc_value: int | None = None
    misc_source: int | None = None
    misc_minute: int | None = None
    misc_run_time_s: float | None = None
    misc_session: str = ''
    misc_received: float | None = None
    statuses: dict[str, StatusView] = field(default_factory=dict)

    def set_msdv(self, axes: list[AxisView], total: float, duration_s: float, samples: int,
                 rejected: int, restarts: int, now: float | None = None) -> None:
        """Store an MSDV state."""
        self.axes, self.msdv_total, self.duration_s = list(axes), total, duration_s
        self.samples, self.rejected, self.restarts = samples, rejected, restarts
        self.msdv_received = time.monotonic() if now is None else now

    def set_misc(self, value: int, source: int, minute: int, run_time_s: float, session: str,
                 now: float | None = None) -> None:
        """Store the latest MISC rating."""
        self.misc_value, self.misc_source, self.misc_minute = value, source, minute
        self.misc_run_time_s, self.misc_session = run_time_s, session
        self.misc_received = time.monotonic() if now is None else now

    def set_status(self, name: str, level: int, message: str, values: dict[str, str],
                   now: float | None = None) -> None:
        """Store one diagnostics status (by name)."""
        self.statuses[name] = StatusView(name, level, message, dict(values),
                                         time.monotonic() if now is None else now)


def _mmss(seconds: float | None) -> str:
    if seconds is None:
        return '--:--'
    s = int(max(0.0, seconds))
    return f'{s // 60:02d}:{s % 60:02d}'


def _bus_first(name: str) -> tuple[int, str]:
    low = name.lower()
    return (0 if ('can' in low or 'bus' in low or 'bridge' in low) else 1, low)


def render(model: WatchModel, now: float | None = None) -> Group:
    """Return the screen for ``model`` at ``now`` (``time.monotonic()`` by default)."""
    now = time.monotonic() if now is None else now
    dom = '' if model.domain_id is None else f'  domain {model.domain_id}'
    parts: list = [Text(f'road2track watch{dom}  {time.strftime("%H:%M:%S")}', style='bold')]

    if model.msdv_received is None:
        parts.append(Text('MSDV: no msdv/state received yet (is msdv_monitor_node running?)',
                          style='yellow'))
    else:
        age = now - model.msdv_received
        stale = age > model.stale_s
        head = (f'MSDV  exposure {_mmss(model.duration_s)}  samples {model.samples}  '
                f'rejected {model.rejected}  restarts {model.restarts}  '
                f'updated {age:.1f} s ago')
        parts.append(Text(head + ('  STALE' if stale else ''),
                          style='bold magenta' if stale else 'bold'))
        table = Table(show_edge=False, pad_edge=False)
        for col, just in (('axis', 'left'), ('weighting', 'left'), ('k', 'right'),
                          ('MSDV', 'right'), ('unit', 'left'), ('rms', 'right')):
            table.add_column(col, justify=just)
        for a in model.axes:
            table.add_row(a.axis, a.weighting, f'{a.k:g}', f'{a.msdv:.3f}',
                          UNITS.get(a.axis, ''), f'{a.rms:.3f}')
        table.add_row('total', '', '', f'{model.msdv_total:.3f}', '', '', style='bold')
        parts.append(table)

    if model.misc_value is None:
        parts.append(Text('MISC: no rating yet'))
    else:
        src = MISC_SOURCES.get(model.misc_source, str(model.misc_source))
        ago = now - model.misc_received if model.misc_received is not None else None
        style = 'bold red' if model.misc_value >= 6 else 'bold'
        parts.append(Text(f'MISC  latest {model.misc_value}  ({src}, minute {model.misc_minute}'
                          f', run time {_mmss(model.misc_run_time_s)}, {ago:.0f} s ago)  '
                          f'{model.misc_session}', style=style))

    parts.append(_statuses(model, now))
    return Group(*parts)


def _statuses(model: WatchModel, now: float) -> Text | Table:
    """Return the /diagnostics table (a status older than ``stale_s`` shows as stale)."""
    if not model.statuses:
        return Text('Bus and nodes: no /diagnostics received yet', style='yellow')
    table = Table(title='Bus and nodes (/diagnostics)', title_justify='left',
                  show_edge=False, pad_edge=False)
    for col in ('name', 'level', 'message', 'age'):
        table.add_column(col)
    for name in sorted(model.statuses, key=_bus_first):
        s = model.statuses[name]
        age = now - s.received
        level = 3 if age > model.stale_s else s.level
        word, style = LEVELS.get(level, (str(level), ''))
        table.add_row(name, Text(word, style=style), s.message, f'{age:.0f} s')
    return table
