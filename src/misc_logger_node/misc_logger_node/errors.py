"""The error tree of :mod:`misc_logger_node`: one base; each subclass also a stdlib error.

A bad setting is raised as the suite's one :class:`road2track_core.errors.ConfigError`
(re-exported here), so ``run_node`` reports it as one line with exit status 2; a
configuration error its callers tell apart has a name of its own and derives from both
:class:`Error` and that ``ConfigError`` (*Errors* in ``docs/CONVENTIONS.md``).
"""

from road2track_core import ConfigError

__all__ = ['Error', 'ConfigError', 'BeepError', 'ScriptError', 'OutputError']


class Error(Exception):
    """Base of every error raised by :mod:`misc_logger_node`."""


class BeepError(Error, ConfigError):
    """A beep setting is invalid (unknown mode, missing WAV, no player for ``sound``)."""


class ScriptError(Error, ConfigError):
    """A scripted-participant setting or call is invalid."""


class OutputError(Error, OSError):
    """An output file cannot be written, or a run's files exist already."""
