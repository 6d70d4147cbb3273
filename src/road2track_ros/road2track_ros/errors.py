"""The error tree of :mod:`road2track_ros`, and the base of every package's configuration error.

Each package of the suite has one ``Error`` base; its subclasses also inherit the stdlib error
that fits (``class ConfigError(Error, ValueError)``). A package's configuration error also
derives from :class:`ConfigError` here, so :func:`road2track_ros.node_main.run_node` reports it
by type (one line, exit status 2), while a ``KeyError`` or ``ValueError`` from a bug stays a
traceback. Pure libraries that cannot depend on this package (``motion_sickness``,
``road2track_core``) keep their own trees; a node names their error types in ``run_node``'s
``config_errors``.
"""


class Error(Exception):
    """Base of every error raised by :mod:`road2track_ros`."""


class ConfigError(Error, ValueError):
    """A bad configuration: a parameter, a file it names, or the environment it needs.

    The base of every package's ``ConfigError``; :func:`~road2track_ros.node_main.run_node`
    prints it as one line and exits 2.
    """
