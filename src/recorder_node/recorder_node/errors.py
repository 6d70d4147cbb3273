"""The error tree of :mod:`recorder_node`: one base; each subclass also a stdlib error.

A bad setting is raised as the suite's one :class:`road2track_core.errors.ConfigError`
(re-exported here), so ``run_node`` reports it as one line with exit status 2; a
configuration error its callers tell apart has a name of its own and derives from both
:class:`Error` and that ``ConfigError`` (*Errors* in ``docs/CONVENTIONS.md``).
"""

from road2track_core import ConfigError

__all__ = ['Error', 'ConfigError']


class Error(Exception):
    """Base of every error raised by :mod:`recorder_node`."""
