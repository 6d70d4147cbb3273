"""Errors of the planner package (one base; each subclass also inherits the stdlib error).

Its configuration error derives from :class:`road2track_core.errors.ConfigError`, so ``run_node``
reports it as one line (exit 2).  The vehicle model's own error
(:class:`road2track_core.errors.VehicleParamError`) is turned into :class:`ConfigError` where the
planner reads its ``vehicle`` section (:mod:`mpc_planner_node.config`).
"""

from road2track_core.errors import ConfigError as _SuiteConfigError


class Error(Exception):
    """Base of the planner package's errors."""


class ConfigError(Error, _SuiteConfigError):
    """A configuration value is missing, of the wrong type or out of range."""
