"""The Jazzy-safe ``main()`` every node uses (anchor: ros2/demos@jazzy topics/talker.py).

On Jazzy ``rclpy.init()`` returns None, so ``with rclpy.init():`` from rolling does not work; this
is the init / try spin / except KeyboardInterrupt, ExternalShutdownException / finally
destroy_node + try_shutdown sequence, with two more things: discovery is limited to this machine
(see :mod:`road2track_ros.domains`), and a node constructor that raises a configuration error
prints that error (not a traceback) and exits with status 2.
"""

from collections.abc import Callable
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from road2track_ros.domains import apply_vehicle_discovery

#: Exit status for a configuration error (bad parameter, missing file).
EXIT_CONFIG = 2


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             multithreaded: bool = False) -> int:
    """Init rclpy, build the node with ``factory``, spin it until shutdown, clean up.

    :param factory: builds the node (called after ``rclpy.init``).
    :param args: command line (``--ros-args -p name:=value --params-file f.yaml``); default argv.
    :param multithreaded: spin with a :class:`MultiThreadedExecutor`.
    :returns: process exit status.
    """
    # The vehicle graph never discovers anything beyond this machine (road2track_ros.domains).
    apply_vehicle_discovery()
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = factory()
        except (ValueError, OSError, KeyError) as e:
            print(f'{sys.argv[0]}: configuration error: {e}', file=sys.stderr)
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
