"""Errors of the planner package (one base; each subclass also inherits the stdlib error).

The vehicle model's own error (:class:`road2track_core.errors.VehicleParamError`)
is turned into a ``ConfigError`` where the planner reads its ``vehicle`` section
(:mod:`mpc_planner_node.config`).

A bad setting is raised as the suite's one :class:`road2track_core.errors.ConfigError`
(re-exported here), so ``run_node`` reports it as one line with exit status 2; a
configuration error its callers tell apart has a name of its own and derives from both
:class:`Error` and that ``ConfigError`` (*Errors* in ``docs/CONVENTIONS.md``).
"""

from road2track_core import ConfigError

__all__ = ['Error', 'ConfigError']


class Error(Exception):
    """Base of the planner package's errors."""
