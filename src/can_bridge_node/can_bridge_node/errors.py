"""Errors of the CAN bridge package: one base, each also a stdlib error.

The CAN layer's own errors (frames, DBCs, the bus) are
:mod:`road2track_core.can.errors` (one tree under ``CanError``).

A bad setting is raised as the suite's one :class:`road2track_core.errors.ConfigError`
(re-exported here), so ``run_node`` reports it as one line with exit status 2; a
configuration error its callers tell apart has a name of its own and derives from both
:class:`Error` and that ``ConfigError`` (*Errors* in ``docs/CONVENTIONS.md``).
"""

from road2track_core import ConfigError

__all__ = ['Error', 'ConfigError', 'SafetyError']


class Error(Exception):
    """Base of every error raised by :mod:`can_bridge_node`."""


class SafetyError(Error, ValueError):
    """A frame the suite was about to send is beyond the configured safety limits."""
