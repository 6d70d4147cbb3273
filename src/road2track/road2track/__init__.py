"""The road2track umbrella CLI, MCAP record and replay, and the bringup parameters.

The face names the package's errors.  The command's entry point is
:func:`road2track.cli.main` (not re-exported: ``python -m road2track.cli`` must not find the
module imported already), and its sub-commands are :mod:`road2track.commands`.
"""

from road2track.errors import ConfigError, Error

__all__ = ['ConfigError', 'Error']
