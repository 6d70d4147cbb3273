"""``road2track foxglove``: the run live in the Foxglove app, over its WebSocket protocol.

Serves the experimenter domain (default id 73, as ``road2track watch``) on
``ws://127.0.0.1:8765`` with the ``foxglove-sdk`` server; ``--vehicle`` joins the vehicle graph
on the vehicle PC itself (``ROS_DOMAIN_ID``, its loopback-only profile). Every topic of
:data:`road2track.foxglove_view.FORWARDED` is forwarded byte for byte under its ROS name and
type (``cdr`` / ``ros2msg``, as in a recording), plus the live 3D scene
:data:`road2track.foxglove_view.SCENE_TOPIC` (the area's outline, the plan path, the car).

Read-only: the server advertises no capability, so the sdk refuses client publishing,
services, parameters, the connection graph and assets with an error status; the ROS node has
no publisher and no parameter services. ``--host`` / ``--port`` choose another address
(``--port 0``: any free port, printed); the layout for the app is installed in
``share/road2track/foxglove/``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import Any

from road2track.commands._options import bounded_int, duration
from road2track.commands.watch import join_domain
from road2track.foxglove_view import (
    DEFAULT_AREA,
    SCENE_TOPIC,
    TRACK_FRAME,
    AreaError,
    area_outline,
    car_pose,
    forwarded_topics,
    path_points,
    yaw_from_quaternion,
    yaw_quaternion,
)
from road2track_core import ConfigError, PlanError
from road2track_core.io import load_plan, message_definition, read_plan_metadata
from road2track_ros import domains, names, qos

NAME = 'foxglove'
HELP = ('serve the run live to the Foxglove app (WebSocket, read-only): MSDV per axis, MISC, '
        'vehicle state, plan path and the car on the track')
#: The sdk's version this command is written and tested against (requirements/suite.txt).
SDK_PIN = 'foxglove-sdk==0.30.3'
#: Car marker rate [Hz] and the period of the static scene (outline, plan path) [s].
CAR_RATE_HZ = 10.0
STATIC_PERIOD_S = 2.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument('--host', default='127.0.0.1',
                        help='address to listen on (default 127.0.0.1; 0.0.0.0 for every '
                             'interface)')
    parser.add_argument('--port', type=bounded_int(0, 65535), default=8765,
                        help='WebSocket port (default 8765, the Foxglove app\'s; 0: any free '
                             'port, printed)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='experimenter domain id to serve (default 73, the relay\'s '
                             'experimenter.domain_id)')
    parser.add_argument('--vehicle', action='store_true',
                        help='serve the vehicle graph directly (on the vehicle PC: '
                             '$ROS_DOMAIN_ID, loopback-only profile)')
    parser.add_argument('--namespace', default='',
                        help='namespace of the suite\'s topics, e.g. /car (default: none)')
    parser.add_argument('--plan', default=None, metavar='FILE',
                        help='plan MCAP or CSV: the area outline of its configuration and its '
                             'path (until plan/path arrives); default: the 175 m x 70 m area')
    parser.add_argument('--duration', type=duration(0.0, lo_open=True), default=None,
                        metavar='S', help='stop after S seconds (default: until Ctrl-C)')


def _fail(text: str) -> int:
    print(f'road2track foxglove: {text}', file=sys.stderr)
    return 2


def _bad_args(args: argparse.Namespace) -> str:
    """Return what is wrong with the options ('' if nothing)."""
    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        return f'--domain-id expected 0-101, got {args.domain_id}'
    if args.vehicle and args.domain_id is not None:
        return '--vehicle and --domain-id exclude each other'
    if not args.host.strip():
        return '--host must not be empty'
    return ''


def read_plan_scene(path: str | None) -> tuple[list[tuple[float, float]],
                                               list[tuple[float, float]]]:
    """Return ``(area outline, plan path)`` of a plan file (None: the default area, no path).

    :raises road2track_core.errors.ConfigError: unreadable plan or outline (names the file).
    :raises OSError: no such file.
    """
    if path is None:
        return list(DEFAULT_AREA), []
    import yaml

    try:
        plan = load_plan(path)
        meta = read_plan_metadata(path) if path.lower().endswith('.mcap') else {}
        config = yaml.safe_load(meta.get('config') or '') or {}
        outline = area_outline(config)
    except (PlanError, AreaError, yaml.YAMLError) as e:
        raise ConfigError(f'{path}: {e}') from e
    return outline, list(zip(plan.x_m.tolist(), plan.y_m.tolist(), strict=True))


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C or ``--duration``; 0 on a clean stop, 2 on bad input."""
    problem = _bad_args(args)
    if problem:
        return _fail(problem)
    try:
        import foxglove
    except ImportError:
        return _fail(f'the foxglove-sdk package is not installed (pip install {SDK_PIN})')

    try:
        outline, plan_xy = read_plan_scene(args.plan)
    except (ConfigError, OSError) as e:
        return _fail(str(e))
    import rclpy

    try:
        domain = join_domain(args)
    except domains.DomainError as e:
        return _fail(str(e))
    try:
        return _serve(foxglove, args, domain, outline, plan_xy)
    finally:
        rclpy.try_shutdown()


def _serve(foxglove: Any, args: argparse.Namespace, domain: int,
           outline: list[tuple[float, float]], plan_xy: list[tuple[float, float]]) -> int:
    """Start the server and the node, forward until the end, stop both."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    where = f'vehicle graph (domain {domain})' if args.vehicle else f'experimenter domain {domain}'
    context = foxglove.Context()
    listener = _Listener()
    try:
        server = foxglove.start_server(
            name=f'road2track: {where}', host=args.host, port=args.port, capabilities=[],
            server_listener=listener, context=context)
    except RuntimeError as e:   # FoxgloveError: the address cannot be bound
        return _fail(f'cannot serve on {args.host}:{args.port}: {e}')
    node = _create_node()
    try:
        fwd = Forwarder(node, context, args.namespace, outline, plan_xy)
        listener.forwarder = fwd
        print(f'road2track foxglove: serving the {where} on ws://{args.host}:{server.port} '
              f'(read-only: no client publishing, services or parameters); '
              f'{len(fwd.channels)} topics + {fwd.scene_topic}', flush=True)
        start = time.monotonic()
        while args.duration is None or time.monotonic() - start < args.duration:
            rclpy.spin_once(node, timeout_sec=0.05)
            fwd.tick(time.monotonic())
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        server.stop()
        node.destroy_node()


def _create_node() -> Any:
    """Return the rclpy node: subscriptions only, no ROS service (parameters, type description)."""
    import rclpy
    from rclpy.parameter import Parameter

    return rclpy.create_node('road2track_foxglove', start_parameter_services=False,
                             parameter_overrides=[
                                 Parameter('start_type_description_service', value=False)])


class _Listener:
    """Server callbacks: a new subscription gets the latched topics and the scene again.

    The sdk calls these from its own thread; they only set a flag that :meth:`Forwarder.tick`
    reads in the ROS thread.
    """

    def __init__(self) -> None:
        self.forwarder: Forwarder | None = None

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """Ask for the latched messages and the static scene to be sent again."""
        if self.forwarder is not None:
            self.forwarder.resend.add(channel.topic)


def _ros_type(name: str) -> Any:
    """Return the message class of ``pkg/msg/Type``."""
    pkg, _, cls = name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), cls)


class Forwarder:
    """ROS topics -> Foxglove channels, and the live 3D scene (see the module docstring).

    :param node: the rclpy node to subscribe with.
    :param context: the foxglove-sdk context of the server.
    :param namespace: the suite's namespace ('' = none).
    :param outline: the area's outline [m] (track frame).
    :param plan_xy: the plan path [m] until ``plan/path`` arrives ([] = none).
    """

    def __init__(self, node: Any, context: Any, namespace: str,
                 outline: list[tuple[float, float]], plan_xy: list[tuple[float, float]]) -> None:
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        self.outline, self.plan_xy = outline, plan_xy
        self.car: tuple[float, float, float] | None = None
        self.car_sent: tuple[float, float, float] | None = None
        self.resend: set[str] = set()
        self.latched: dict[str, bytes] = {}
        self.received: dict[str, int] = {}
        self.channels: dict[str, Any] = {}
        self.types: dict[str, Any] = {}
        self._next_car = self._next_static = 0.0
        for topic, ros_type, qos_name in forwarded_topics(names, namespace):
            try:
                self.types[topic] = _ros_type(ros_type)
            except (ImportError, AttributeError):
                continue   # a message package this installation does not have
            schema = foxglove.Schema(name=ros_type, encoding='ros2msg',
                                     data=message_definition(ros_type).encode())
            self.channels[topic] = foxglove.Channel(topic, message_encoding='cdr',
                                                    schema=schema, context=context)
            node.create_subscription(self.types[topic], topic, self._callback(topic, qos_name),
                                     getattr(qos, qos_name), raw=True)
        self.scene_topic = SCENE_TOPIC
        self.scene = SceneUpdateChannel(SCENE_TOPIC, context=context)

    def _callback(self, topic: str, qos_name: str) -> Any:
        def on_raw(data: bytes) -> None:
            self.channels[topic].log(data, log_time=time.time_ns())
            self.received[topic] = self.received.get(topic, 0) + 1
            if qos_name == 'LATCHED':
                self.latched[topic] = data
            self._look_at(topic, data)
        return on_raw

    def _look_at(self, topic: str, data: bytes) -> None:
        """Take the car's pose and the plan path for the scene from what arrived."""
        from rclpy.serialization import deserialize_message

        kind = topic.rsplit('/', 2)[-2:]
        if kind == ['vehicle', 'state']:
            m = deserialize_message(data, self.types[topic])
            pose = car_pose({'has_pose': m.has_pose, 'x_m': m.x_m, 'y_m': m.y_m,
                             'heading_rad': m.heading_rad})
            self.car = pose or self.car
        elif self.types[topic].__name__ == 'Odometry' and self.car is None:
            p = deserialize_message(data, self.types[topic]).pose.pose
            q = p.orientation
            self.car = (p.position.x, p.position.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
        elif kind == ['plan', 'path']:
            m = deserialize_message(data, self.types[topic])
            self.plan_xy = [(p.pose.position.x, p.pose.position.y) for p in m.poses]
            self._next_static = 0.0

    def tick(self, now: float) -> None:
        """Send the car (at most :data:`CAR_RATE_HZ`), the static scene and resends when due."""
        resend, self.resend = self.resend, set()
        for topic in resend & set(self.latched):
            self.channels[topic].log(self.latched[topic], log_time=time.time_ns())
        if self.scene_topic in resend or now >= self._next_static:
            self.scene.log(static_update(self.outline, self.plan_xy),
                           log_time=time.time_ns())
            self._next_static = now + STATIC_PERIOD_S
            self.car_sent = None
        if self.car is not None and self.car != self.car_sent and now >= self._next_car:
            self.scene.log(car_update(self.car), log_time=time.time_ns())
            self.car_sent, self._next_car = self.car, now + 1.0 / CAR_RATE_HZ


def _points(xy: list[tuple[float, float]], z: float) -> list[Any]:
    from foxglove.messages import Point3

    return [Point3(x=x, y=y, z=z) for x, y in xy]


def static_update(outline: list[tuple[float, float]], plan_xy: list[tuple[float, float]]) -> Any:
    """Return the ``foxglove.SceneUpdate`` of the area's outline and the plan path."""
    from foxglove.messages import (
        Color,
        LinePrimitive,
        LinePrimitiveLineType,
        SceneEntity,
        SceneUpdate,
    )

    area = SceneEntity(frame_id=TRACK_FRAME, id='area', lines=[LinePrimitive(
        type=LinePrimitiveLineType.LineLoop, thickness=0.5, points=_points(outline, 0.0),
        color=Color(r=1.0, g=0.85, b=0.1, a=1.0))])
    entities = [area]
    if len(plan_xy) > 1:
        entities.append(SceneEntity(frame_id=TRACK_FRAME, id='plan', lines=[LinePrimitive(
            type=LinePrimitiveLineType.LineStrip, thickness=0.25,
            points=_points(path_points(plan_xy), 0.05),
            color=Color(r=0.2, g=0.6, b=1.0, a=1.0))]))
    return SceneUpdate(entities=entities)


def car_update(car: tuple[float, float, float]) -> Any:
    """Return the ``foxglove.SceneUpdate`` of the car: a 4.6 m x 1.8 m box and its heading."""
    from foxglove.messages import (
        ArrowPrimitive,
        Color,
        CubePrimitive,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        Vector3,
    )

    x, y, yaw = car
    qx, qy, qz, qw = yaw_quaternion(yaw)
    orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    body = CubePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.75), orientation=orientation),
                         size=Vector3(x=4.6, y=1.8, z=1.5),
                         color=Color(r=0.9, g=0.2, b=0.2, a=0.9))
    heading = ArrowPrimitive(pose=Pose(position=Vector3(x=x, y=y, z=1.6), orientation=orientation),
                             shaft_length=3.0, shaft_diameter=0.3, head_length=1.0,
                             head_diameter=0.8, color=Color(r=1.0, g=1.0, b=1.0, a=1.0))
    return SceneUpdate(entities=[SceneEntity(frame_id=TRACK_FRAME, id='car', cubes=[body],
                                             arrows=[heading])])
