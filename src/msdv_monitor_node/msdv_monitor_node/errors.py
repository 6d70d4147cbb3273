"""The error tree of :mod:`msdv_monitor_node`: one base; each subclass also a stdlib error.

A configuration error derives from :class:`road2track_core.errors.ConfigError` too, so
``run_node`` reports it as one line with exit status 2 (``docs/CONVENTIONS.md``, *Errors*).
"""

from road2track_core.errors import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of every error raised by :mod:`msdv_monitor_node`."""


class ConfigError(Error, _SuiteConfigError):
    """A parameter of the monitor is invalid (the message names it)."""
