"""Errors of the CAN bridge package: one base, each also a stdlib error.

See *Errors* in ``docs/CONVENTIONS.md``.
"""

from road2track_ros.errors import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of every error raised by :mod:`can_bridge_node`."""


class ConfigError(Error, _SuiteConfigError):
    """A setting, DBC or mapping file is missing, malformed or inconsistent."""


class UnknownFrameError(Error, KeyError):
    """A CAN id or message name that the loaded DBC does not define."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ''


class FrameError(Error, ValueError):
    """A received frame failed a check (DLC, CRC, counter, range); it is never used."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        #: short machine-readable kind: ``dlc``, ``crc``, ``counter``, ``decode``, ``range``
        self.kind = kind


class SafetyError(Error, ValueError):
    """A frame the suite was about to send is beyond the configured safety limits."""


class TransportError(Error, OSError):
    """The CAN interface cannot be opened or has gone away."""
