"""The suite's CAN layer, shared by the bridge, the simulated vehicle and the tools (no rclpy).

* :mod:`~road2track_core.can.codec` — DBC-driven frame codec with alive-counter and checksum
  protection (cantools underneath), the suite's own DBC (``road2track_core/data``).
* :mod:`~road2track_core.can.crc` — the CRC-8 family and production cars' checksums.
* :mod:`~road2track_core.can.transport` — a python-can bus from settings (SocketCAN, virtual,
  the python-can-remote bus) and the remote server.
* :mod:`~road2track_core.can.errors` — one tree under :class:`~road2track_core.can.errors.
  CanError`.
"""

from road2track_core.can.codec import (
    Codec,
    Protection,
    is_suite_dbc,
    load_database,
    resolve_dbc,
    suite_codec,
)
from road2track_core.can.errors import (
    CanConfigError,
    CanError,
    FrameError,
    TransportError,
    UnknownFrameError,
)
from road2track_core.can.transport import (
    BITRATE_PARAM,
    DEFAULT_REMOTE_URL,
    BusSettings,
    close_bus,
    open_bus,
    start_remote_server,
)

__all__ = [
    'BITRATE_PARAM', 'DEFAULT_REMOTE_URL', 'BusSettings', 'CanConfigError', 'CanError', 'Codec',
    'FrameError', 'Protection', 'TransportError', 'UnknownFrameError', 'close_bus', 'is_suite_dbc',
    'load_database', 'open_bus', 'resolve_dbc', 'start_remote_server', 'suite_codec',
]
