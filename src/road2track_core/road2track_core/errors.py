"""Errors of :mod:`road2track_core`, and the suite's one configuration error.

Each package of the suite has one ``Error`` base; its subclasses also inherit the stdlib error
that fits. :class:`ConfigError` is the base of every package's configuration error, so
:func:`road2track_ros.node_main.run_node` and the CLI report it by type (one line, exit status
2), while a ``KeyError`` or ``ValueError`` from a bug stays a traceback. It lives here, on the
ground floor, so that plain libraries raise it without depending on the ROS glue.
"""


class Error(Exception):
    """Base of every error raised by :mod:`road2track_core`."""


class PlanError(Error, ValueError):
    """A plan (points, file or message) is malformed, inconsistent or fails its hash check."""


class VehicleParamError(Error, ValueError):
    """A vehicle-model parameter or integration setting is missing or out of range."""


class ConfigError(Error, ValueError):
    """A bad configuration: a parameter, a file it names, or the environment it needs.

    The base of every package's ``ConfigError``; :func:`~road2track_ros.node_main.run_node`
    prints it as one line and exits 2.
    """


class AreaError(Error, ValueError):
    """A test area (GeoJSON or YAML polygon) is malformed, invalid or cannot hold a drive."""
