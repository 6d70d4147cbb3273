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

Before ``rclpy.init`` the command line is checked (:func:`check_node_args`): an argument that
is not a ROS argument (``--ros-arg`` with its ``s`` missing, which makes ROS drop every ``-p``
after it) is refused, and every ``--params-file`` is read with the suite's strict YAML loader
(missing, not UTF-8, not YAML, a duplicate key, not a parameters file: one line naming the file
and the line). A thread of the node that dies of an exception ends the node
(:func:`install_thread_guard`): one line naming the thread and the error (a traceback too if it
is a bug), exit status 1, instead of a process that stays up sending nothing.

With ``node_name``, :func:`graph_guard` refuses to start a node whose name another node on the
domain already has (another session's graph, or the same node started twice), and with
``sole_session`` one that would publish ``session`` beside another session.
"""

from collections.abc import Callable
import sys
import threading
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import get_rmw_implementation_identifier, remove_ros_args

from road2track_core import ConfigError, yamlio
from road2track_core.yamlio import YamlError
from road2track_ros.domains import (
    apply_vehicle_discovery,
    check_vehicle_rmw,
    participant_ids,
    vehicle_domain_id,
)
import road2track_ros.names as names

#: Exit status for a configuration error (bad parameter, missing file).
EXIT_CONFIG = 2

#: What ``run_node`` reports as a configuration error (one line, :data:`EXIT_CONFIG`).
CONFIG_ERRORS: tuple[type[BaseException], ...] = (ConfigError, OSError, ParameterException,
                                                  YamlError)
#: Exit status when a thread of the node died.
EXIT_THREAD = 1
#: Longest a guarded node watches the graph for a node of its own name before it starts [s].
GRAPH_WAIT_S = 10.0
#: How long it watches on once it has seen a node of every participant of the domain [s]
#: (their endpoints, the ``session`` publisher among them, follow the node names).
GRAPH_SETTLE_S = 0.5
#: The topic every node publishes: its endpoints tell the participants the graph knows.
PARAMETER_EVENTS = '/parameter_events'
#: The node name of an endpoint whose node the graph does not know yet (rmw_dds_common).
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


#: The ``--params-file`` arguments of this process with their documents, as
#: :func:`check_node_args` read them (:func:`road2track_ros.params.refuse_unknown` checks that
#: each has a section for the node).
PARAMS_FILES: list[tuple[str, dict]] = []


class NodeArgsError(ConfigError):
    """The command line of a node is not ROS arguments, or a ``--params-file`` is bad."""


class GraphError(ConfigError):
    """Another session's node, or this node's name, is already on the domain."""


def init_vehicle_graph(args: list[str] | None = None) -> None:
    """``rclpy.init`` for a vehicle-graph process (loopback-only Fast DDS profile).

    The command line is checked first (:func:`check_node_args`).

    :raises road2track_ros.domains.VehicleGraphError: (a ``ConfigError``) the rmw is not Fast
        DDS (checked on ``RMW_IMPLEMENTATION`` before and on the loaded rmw after init; rclpy
        is shut down again then).
    :raises NodeArgsError: (a ``ConfigError``) a stray argument, a bad ``--params-file``, or
        ROS arguments rcl cannot parse.
    """
    check_node_args(sys.argv if args is None else args, has_program=args is None)
    apply_vehicle_discovery()
    try:
        rclpy.init(args=args)
    except RCLError as e:
        raise NodeArgsError(f'cannot start ROS: {_one_line(e).split(", at /")[0]}') from e
    try:
        check_vehicle_rmw(get_rmw_implementation_identifier())
    except ConfigError:
        rclpy.try_shutdown()
        raise


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             multithreaded: bool = False,
             config_errors: tuple[type[BaseException], ...] = (),
             node_name: str | None = None, sole_session: bool = False) -> int:
    """Init rclpy, build the node with ``factory``, spin it until shutdown, clean up.

    :param factory: builds the node (called after ``rclpy.init``).
    :param args: command line (``--ros-args -p name:=value --params-file f.yaml``); default argv.
    :param multithreaded: spin with a :class:`MultiThreadedExecutor`.
    :param config_errors: more error types that mean a bad configuration (besides
        :data:`CONFIG_ERRORS`), e.g. ``motion_sickness.errors.SettingsError``.
    :param node_name: the node's default name: before the node is built, :func:`graph_guard`
        refuses it if a node of that name (after remapping) is already on the domain.
    :param sole_session: (with ``node_name``) also refuse when another node publishes
        ``session`` on the domain (the node would start a second session beside it).
    :returns: process exit status.
    """
    # The vehicle graph accepts nothing from beyond this machine (road2track_ros.domains).
    try:
        init_vehicle_graph(args)
    except ConfigError as e:
        PARAMS_FILES.clear()
        print(f'{sys.argv[0]}: configuration error: {_one_line(e)}', file=sys.stderr)
        return EXIT_CONFIG
    node = None
    guard = install_thread_guard()
    try:
        try:
            if node_name is not None:
                graph_guard(node_name, sole_session)
            node = factory()
        except CONFIG_ERRORS + tuple(config_errors) as e:
            print(f'{sys.argv[0]}: configuration error: {_one_line(e)}', file=sys.stderr)
            return EXIT_CONFIG
        _spin(node, multithreaded)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        guard.uninstall()
        PARAMS_FILES.clear()
    return EXIT_THREAD if guard.failed else 0


def _spin(node: Node, multithreaded: bool) -> None:
    if multithreaded:
        executor = MultiThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    else:
        rclpy.spin(node)


def check_node_args(argv: list[str], has_program: bool = True) -> None:
    """Refuse a node command line that is not ROS arguments; check each ``--params-file``.

    :param argv: the command line (``sys.argv``, or the ``args`` given to ``main``).
    :param has_program: ``argv[0]`` is the program.
    :raises NodeArgsError: a stray argument (``--ros-arg``), malformed ROS arguments, or a
        params file that is missing or malformed (:func:`check_params_file`).
    """
    argv = [str(a) for a in argv]
    PARAMS_FILES.clear()
    # before rcl, which parses them with a terse message
    files = [(path, check_params_file(path)) for path in params_files(argv)]
    PARAMS_FILES.extend(files)
    try:
        rest = remove_ros_args(argv)
    except RCLError as e:
        raise NodeArgsError(f'bad ROS arguments: {_one_line(e).split(", at /")[0]}') from e
    if has_program and rest and argv and rest[0] == argv[0]:
        rest = rest[1:]
    if rest:
        hint = (' (did you mean --ros-args?)' if any(a.startswith('--ros-a') for a in rest)
                else '')
        raise NodeArgsError(
            f'unexpected argument{"s" if len(rest) > 1 else ""} {" ".join(rest)}{hint}: a node '
            f'takes only ROS arguments, after --ros-args (-p NAME:=VALUE, --params-file '
            f'FILE, -r FROM:=TO); ROS would ignore these and every -p after them')


def params_files(argv: list[str]) -> list[str]:
    """Return the ``--params-file`` arguments of the ``--ros-args`` sections of ``argv``."""
    out, in_ros = [], False
    for i, a in enumerate(argv):
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a == '--params-file' and i + 1 < len(argv):
            out.append(argv[i + 1])
    return out


def check_params_file(path: str) -> dict:
    """Read a ROS parameters file strictly; return it.

    :raises NodeArgsError: the file is missing, not UTF-8, not YAML, has a duplicate key, or is
        not a parameters file (``NODE: {ros__parameters: {NAME: VALUE}}``); the message names
        the file (and the line).
    """
    try:
        doc = yamlio.load_file(path, f'--params-file {path}')
    except yamlio.YamlError as e:
        raise NodeArgsError(str(e)) from e
    if not isinstance(doc, dict) or not doc or not _has_ros_parameters(doc):
        raise NodeArgsError(
            f'--params-file {path}: not a ROS parameters file (expected NODE_NAME: '
            f'{{ros__parameters: {{NAME: VALUE, ...}}}}, or /**: for every node)')
    return doc


def section_node_names(doc: dict) -> list[str]:
    """Return the node names (last path token) of the sections of a parameters file."""
    out = []
    for key, value in doc.items():
        if isinstance(value, dict):
            if 'ros__parameters' in value:
                out.append(str(key).rstrip('/').rsplit('/', 1)[-1])
            else:
                out += section_node_names(value)
    return out


def _has_ros_parameters(doc: dict, depth: int = 0) -> bool:
    """True if every branch of ``doc`` ends in a ``ros__parameters`` mapping."""
    if depth > 10:
        return False
    for key, value in doc.items():
        if key == 'ros__parameters':
            if not isinstance(value, dict):
                return False
        elif not isinstance(value, dict) or not _has_ros_parameters(value, depth + 1):
            return False
    return True


class ThreadGuard:
    """Ends the node when one of its threads dies of an exception (``threading.excepthook``)."""

    def __init__(self) -> None:
        self.failed = False
        self._previous = threading.excepthook

    def hook(self, info: threading.ExceptHookArgs) -> None:
        """Report the dead thread in one line (with the traceback of a bug), shut rclpy down."""
        if info.exc_type is SystemExit:
            return
        self.failed = True
        name = info.thread.name if info.thread is not None else '?'
        what = _one_line(info.exc_value) if info.exc_value is not None else info.exc_type
        print(f'{sys.argv[0]}: thread {name} died: {info.exc_type.__name__}: {what}; '
              f'stopping the node', file=sys.stderr)
        if not issubclass(info.exc_type, CONFIG_ERRORS):
            import traceback

            traceback.print_exception(info.exc_type, info.exc_value, info.exc_traceback)
        rclpy.try_shutdown()

    def uninstall(self) -> None:
        """Put the previous hook back."""
        if threading.excepthook == self.hook:
            threading.excepthook = self._previous


def install_thread_guard() -> ThreadGuard:
    """Install a :class:`ThreadGuard` as ``threading.excepthook``; return it."""
    guard = ThreadGuard()
    threading.excepthook = guard.hook
    return guard


def graph_guard(node_name: str, sole_session: bool = False,
                wait_s: float = GRAPH_WAIT_S) -> None:
    """Refuse to start when this node's name, or another session, is already on the domain.

    A probe node of the default name (so the command line's remapping applies to it) watches
    the graph until it knows the nodes of every participant on this machine's domain
    (:func:`road2track_ros.domains.participant_ids`), then :data:`GRAPH_SETTLE_S` more, at most
    ``wait_s``. It counts participants, not nodes (:func:`participants_heard`), so a process
    of many nodes cannot stand in for one not heard yet. ROS itself only warns about two nodes
    of one name; two of the suite's are another session's graph on this domain (or the node
    started twice).

    :raises GraphError: naming the domain and what is there.
    """
    domain = vehicle_domain_id()
    probe = rclpy.create_node(node_name, enable_rosout=False, start_parameter_services=False)
    try:
        me = probe.get_fully_qualified_name()
        session = probe.resolve_topic_name(names.SESSION)
        start, seen_all = time.monotonic(), None
        while True:
            if sole_session and probe.count_publishers(session):
                raise GraphError(f'another session already publishes {session} on ROS domain '
                                 f'{domain}; one session per domain')
            fqns = [(ns.rstrip('/') + '/' + n) for n, ns in probe.get_node_names_and_namespaces()]
            if fqns.count(me) > 1:
                raise GraphError(f'a node named {me} already runs on ROS domain {domain}: '
                                 f'another session\'s graph (or this node twice); stop it, or '
                                 f'run on another ROS_DOMAIN_ID')
            now = time.monotonic()
            # this process' own participant is among both
            if seen_all is None and \
                    len(participants_heard(probe)) >= len(participant_ids(domain)):
                seen_all = now
            if (seen_all is not None and now - seen_all >= GRAPH_SETTLE_S) or \
                    now - start >= wait_s:
                return
            time.sleep(0.05)
    finally:
        probe.destroy_node()


def participants_heard(node: Node) -> set[bytes]:
    """Return the participants whose nodes ``node``'s graph knows (their GUID prefixes).

    Every node (rclpy's and rclcpp's) publishes ``/parameter_events``; the GUID prefix of an
    endpoint (its gid's first 12 bytes) is its participant's, one per process. An endpoint
    whose node is not known yet (the participant's node list, ``ros_discovery_info``, has not
    arrived) does not count.
    """
    return {bytes(e.endpoint_gid[:12]) for e in node.get_publishers_info_by_topic(PARAMETER_EVENTS)
            if e.node_name and e.node_name != UNKNOWN_NODE}


def _one_line(e: BaseException) -> str:
    """Return ``e``'s message on one line (a multi-line message is joined with '; ')."""
    return '; '.join(line.strip() for line in str(e).splitlines() if line.strip()) or \
        type(e).__name__
