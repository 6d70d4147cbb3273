"""The error tree of :mod:`experimenter_relay_node`: one base; each subclass also a stdlib error.

A configuration error derives from :class:`road2track_core.errors.ConfigError` too, so the node's
``main`` reports it as one line with exit status 2 (``docs/CONVENTIONS.md``, *Errors*).
"""

from road2track_core import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of every error raised by :mod:`experimenter_relay_node`."""


class RelayConfigError(Error, _SuiteConfigError):
    """The relay's configuration would break the safety boundary or is malformed."""


class PipeError(Error, ValueError):
    """A frame is malformed (too large, truncated, unexpected kind or size)."""
