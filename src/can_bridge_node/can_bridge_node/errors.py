"""Errors of the CAN bridge package: one base, each also a stdlib error.

See *Errors* in ``docs/CONVENTIONS.md``.  The CAN layer's own errors (frames, DBCs, the bus)
are :mod:`road2track_core.can.errors` (one tree under ``CanError``).
"""

from road2track_core.errors import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of every error raised by :mod:`can_bridge_node`."""


class ConfigError(Error, _SuiteConfigError):
    """A setting, DBC or mapping file is missing, malformed or inconsistent."""


class SafetyError(Error, ValueError):
    """A frame the suite was about to send is beyond the configured safety limits."""
