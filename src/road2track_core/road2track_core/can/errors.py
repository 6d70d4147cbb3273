"""Errors of :mod:`road2track_core.can`: one base, :class:`CanError`; each also a stdlib error.

:class:`CanError` is itself in :mod:`road2track_core`'s tree (:class:`road2track_core.errors.
Error`).  A node names :class:`CanConfigError` in ``run_node``'s ``config_errors`` (this
library does not depend on :mod:`road2track_ros`).
"""

from road2track_core import errors as _core


class CanError(_core.Error):
    """Base of every error raised by :mod:`road2track_core.can`."""


#: the base of this tree under the name every package's tree uses
Error = CanError


class CanConfigError(CanError, ValueError):
    """A DBC, a protection setting or the bus settings are missing, malformed or inconsistent."""


class UnknownFrameError(CanError, KeyError):
    """A CAN id or message name that the loaded DBC does not define."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ''


class FrameError(CanError, ValueError):
    """A received frame failed a check (DLC, CRC, counter, range); it is never used."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        #: short machine-readable kind: ``dlc``, ``crc``, ``counter``, ``decode``, ``range``
        self.kind = kind


class TransportError(CanError, OSError):
    """The CAN interface cannot be opened or has gone away."""
