"""The package's errors: one base, each subclass also a stdlib error.

See *Errors* in ``docs/CONVENTIONS.md``.  The library's only suite dependency is the ROS-free
ground floor :mod:`road2track_core` (its ``Param`` rows and the suite's one ``ConfigError``): a
bad setting is a :class:`SettingsError`, which is that ``ConfigError`` too, so a node or the CLI
reports it as one line.
"""

from road2track_core import ConfigError


class Error(Exception):
    """Base of every error raised by :mod:`motion_sickness`."""


class SettingsError(Error, ConfigError):
    """A setting is invalid (unknown axis or weighting, negative k factor, ...)."""


class InputError(Error, ValueError):
    """Input data are unusable: NaN/inf samples, bad time stamps, mismatched lengths."""


class SampleRateError(InputError):
    """The sample rate is outside the supported range or does not match the configured one."""
