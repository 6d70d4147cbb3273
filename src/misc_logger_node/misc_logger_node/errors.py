"""The error tree of :mod:`misc_logger_node`: one base; each subclass also a stdlib error.

A configuration error derives from :class:`road2track_core.errors.ConfigError` too, so
``run_node`` reports it as one line with exit status 2 (``docs/CONVENTIONS.md``, *Errors*).
"""

from road2track_core.errors import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of every error raised by :mod:`misc_logger_node`."""


class ConfigError(Error, _SuiteConfigError):
    """A setting or session parameter is invalid."""


class BeepError(ConfigError):
    """A beep setting is invalid (unknown mode, missing WAV, no player for ``sound``)."""


class ScriptError(ConfigError):
    """A scripted-participant setting or call is invalid."""


class OutputError(Error, OSError):
    """An output file cannot be written, or a run's files exist already."""
