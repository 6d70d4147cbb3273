"""The error tree of :mod:`recorder_node`: one base; each subclass also a stdlib error.

A configuration error also derives from :class:`road2track_core.errors.ConfigError`, so
``run_node`` reports it as one line with exit status 2 (*Errors* in ``docs/CONVENTIONS.md``).
"""

from road2track_core.errors import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of every error raised by :mod:`recorder_node`."""


class ConfigError(Error, _SuiteConfigError):
    """A setting is out of range or inconsistent (the message names it)."""
