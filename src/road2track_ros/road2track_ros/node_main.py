"""The Jazzy-safe ``main()`` every node uses (anchor: ros2/demos@jazzy topics/talker.py).

On Jazzy ``rclpy.init()`` returns None, so ``with rclpy.init():`` from rolling does not work; this
is the init / try spin / except KeyboardInterrupt, ExternalShutdownException / finally
destroy_node + try_shutdown sequence, with two more things: the process joins the vehicle graph
through :func:`init_vehicle_graph` (the loopback-only Fast DDS profile of
:mod:`road2track_ros.domains`; nothing from the network is accepted), and a node constructor that
raises a configuration error prints that error (not a traceback) and exits with status 2.

A configuration error is recognised by type (:data:`CONFIG_ERRORS`): a
:class:`road2track_core.errors.ConfigError` (the base of every package's ``ConfigError``), an
``OSError`` (a file, device or port of the environment), an rclpy parameter error (an override
of the wrong type or out of range), or a type the node names in ``config_errors`` (the errors of
the pure libraries it uses). Anything else, a ``KeyError`` from a bug say, is a traceback.
"""

from collections.abc import Callable
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import get_rmw_implementation_identifier

from road2track_core.errors import ConfigError
from road2track_ros.domains import apply_vehicle_discovery, check_vehicle_rmw

#: Exit status for a configuration error (bad parameter, missing file).
EXIT_CONFIG = 2

#: What ``run_node`` reports as a configuration error (one line, :data:`EXIT_CONFIG`).
CONFIG_ERRORS: tuple[type[BaseException], ...] = (ConfigError, OSError, ParameterException)


def init_vehicle_graph(args: list[str] | None = None) -> None:
    """``rclpy.init`` for a vehicle-graph process (loopback-only Fast DDS profile).

    :raises road2track_ros.domains.VehicleGraphError: (a ``ConfigError``) the rmw is not Fast
        DDS (checked on ``RMW_IMPLEMENTATION`` before and on the loaded rmw after init; rclpy
        is shut down again then).
    """
    apply_vehicle_discovery()
    rclpy.init(args=args)
    try:
        check_vehicle_rmw(get_rmw_implementation_identifier())
    except ConfigError:
        rclpy.try_shutdown()
        raise


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             multithreaded: bool = False,
             config_errors: tuple[type[BaseException], ...] = ()) -> int:
    """Init rclpy, build the node with ``factory``, spin it until shutdown, clean up.

    :param factory: builds the node (called after ``rclpy.init``).
    :param args: command line (``--ros-args -p name:=value --params-file f.yaml``); default argv.
    :param multithreaded: spin with a :class:`MultiThreadedExecutor`.
    :param config_errors: more error types that mean a bad configuration (besides
        :data:`CONFIG_ERRORS`), e.g. ``motion_sickness.errors.ConfigError``.
    :returns: process exit status.
    """
    # The vehicle graph accepts nothing from beyond this machine (road2track_ros.domains).
    try:
        init_vehicle_graph(args)
    except ConfigError as e:
        print(f'{sys.argv[0]}: configuration error: {e}', file=sys.stderr)
        return EXIT_CONFIG
    node = None
    try:
        try:
            node = factory()
        except CONFIG_ERRORS + tuple(config_errors) as e:
            print(f'{sys.argv[0]}: configuration error: {_one_line(e)}', file=sys.stderr)
            return EXIT_CONFIG
        if multithreaded:
            executor = MultiThreadedExecutor()
            executor.add_node(node)
            executor.spin()
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _one_line(e: BaseException) -> str:
    """Return ``e``'s message on one line (a multi-line message is joined with '; ')."""
    return '; '.join(line.strip() for line in str(e).splitlines() if line.strip()) or \
        type(e).__name__
