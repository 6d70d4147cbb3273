"""experimenter_relay_node: one-way relay from the vehicle graph to the experimenter domain.

Two processes. The relay's own (``experimenter_relay``) is a vehicle-graph participant: it joins
through :func:`road2track_ros.node_main.init_vehicle_graph` (``ROS_DOMAIN_ID``, the loopback-only
Fast DDS profile, nothing from the network accepted) and subscribes raw to every row of
:data:`experimenter_relay_node.policy.RELAYED`. Its child (``experimenter_relay_out``, started
with this module's ``--outlet`` entry) is the only participant on the network: experimenter
domain ``experimenter.domain_id``, subnet discovery, Fast DDS defaults. Fast DDS applies one
default profile per process, hence the two processes (:mod:`experimenter_relay_node.pipe`).

The vehicle side writes each message to the child, which re-publishes it byte for byte. The child
subscribes to nothing, except ``misc/input`` when ``misc_input.enabled`` is true; such a rating is
range-checked there, sent back as one byte, checked again on the vehicle side and handed to the
MISC logger's ``misc/submit`` service, never anything else. If the child ends, the relay ends
(status 1).
"""

import importlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from experimenter_relay_node import pipe
from experimenter_relay_node.policy import (
    DOMAIN_PARAM,
    MISC_INPUT_TOPIC,
    RelaySettings,
    check_misc_input,
)
from road2track_core import ConfigError, Param
from road2track_interfaces.msg import MiscRating
from road2track_interfaces.srv import SubmitMisc
from road2track_ros import (
    declare_all,
    experimenter_environ,
    names,
    qos,
    vehicle_domain_id,
)
from road2track_ros.node_main import CONFIG_ERRORS, EXIT_CONFIG, init_vehicle_graph

PARAMS = (
    DOMAIN_PARAM,  # checked by RelaySettings
    Param('misc_input.enabled', False,
          'Accept MISC ratings (0-10) from the experimenter domain on misc/input and hand them '
          'to the MISC logger (misc/submit). Off: the relay subscribes to nothing there.',
          read_only=True),
    Param('topics', [row[0] for row in RelaySettings(0, 1).rows()],
          'Vehicle-graph topics to relay (a subset of the relayable status topics).',
          read_only=True),
)

#: Messages waiting for the experimenter side; beyond this they are dropped (and counted).
QUEUE_DEPTH = 1000


def _msg_class(type_name: str):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class VehicleSide(Node):
    """The relay's node in the vehicle graph: raw subscriptions, submit client, the child."""

    def __init__(self, experimenter_env: dict[str, str]) -> None:
        super().__init__('experimenter_relay')
        values = declare_all(self, PARAMS)
        self.settings = RelaySettings(
            vehicle_domain_id=vehicle_domain_id(),
            experimenter_domain_id=int(values['experimenter.domain_id']),
            misc_input_enabled=bool(values['misc_input.enabled']),
            topics=tuple(values['topics']))
        self.relayed = self.dropped = 0
        self.forwarded_inputs = self.rejected_inputs = 0
        self.failed = ''
        self._closing = False
        self._submit = self.create_client(SubmitMisc, names.MISC_SUBMIT)
        s = self.settings
        config = {'domain_id': s.experimenter_domain_id, 'rows': s.rows(),
                  'misc_input': s.misc_input_enabled}
        self._child = subprocess.Popen(
            [sys.executable, '-m', 'experimenter_relay_node.node', '--outlet',
             json.dumps(config)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            env=experimenter_environ(s.experimenter_domain_id, experimenter_env))
        self._out: queue.Queue[bytes | None] = queue.Queue(QUEUE_DEPTH)
        self._writer = threading.Thread(target=self._write_loop, daemon=True)
        self._reader = threading.Thread(target=self._read_loop, daemon=True)
        self._writer.start()
        self._reader.start()
        for index, (topic, type_name, qos_name) in enumerate(s.rows()):
            self.create_subscription(_msg_class(type_name), topic, self._forwarder(index),
                                     getattr(qos, qos_name), raw=True)
        self.get_logger().info(
            f'relaying {len(s.rows())} topics from domain {s.vehicle_domain_id} to '
            f'experimenter domain {s.experimenter_domain_id} (process {self._child.pid}); '
            f'MISC input {"enabled" if s.misc_input_enabled else "disabled"}')

    def _forwarder(self, index: int):
        def forward(data: bytes) -> None:
            try:
                self._out.put_nowait(pipe.encode(index, data))
                self.relayed += 1
            except (queue.Full, pipe.PipeError):
                self.dropped += 1
        return forward

    def _write_loop(self) -> None:
        stream = self._child.stdin
        while (frame := self._out.get()) is not None:
            try:
                stream.write(frame)
                stream.flush()
            except (BrokenPipeError, OSError, ValueError):
                return

    def _read_loop(self) -> None:
        try:
            while (frame := pipe.read_frame(self._child.stdout)) is not None:
                try:
                    value = pipe.decode_misc(*frame)
                    check_misc_input(value)
                except ValueError as e:
                    self.rejected_inputs += 1
                    self.get_logger().error(f'rejected a frame from the experimenter side: {e}')
                    continue
                self._submit_misc(value)
        except (pipe.PipeError, OSError, ValueError) as e:
            self.get_logger().error(f'pipe from the experimenter side broken: {e}')
        if not self._closing:
            rc = self._child.wait()
            self.failed = f'the experimenter side (process {self._child.pid}) ended, status {rc}'
            self.get_logger().error(f'{self.failed}; the relay stops')
            rclpy.try_shutdown(context=self.context)

    def _submit_misc(self, value: int) -> None:
        if not self._submit.service_is_ready():
            self.rejected_inputs += 1
            self.get_logger().error(
                f'MISC {value} from the experimenter domain NOT forwarded: the MISC logger '
                f'service {names.MISC_SUBMIT} is not available')
            return
        req = SubmitMisc.Request(value=value, source=MiscRating.SOURCE_SERVICE)
        future = self._submit.call_async(req)
        future.add_done_callback(lambda f, v=value: self._on_submitted(f, v))

    def _on_submitted(self, future, value: int) -> None:
        result = future.result()
        if result is not None and result.accepted:
            self.forwarded_inputs += 1
            self.get_logger().info(f'MISC {value} from the experimenter domain forwarded')
        else:
            self.rejected_inputs += 1
            why = result.message if result is not None else 'no answer'
            self.get_logger().warning(f'MISC {value} refused by the logger: {why}')

    def close(self) -> None:
        """Stop the experimenter side (end of its stdin, then SIGINT, then kill)."""
        self._closing = True
        try:
            self._out.put_nowait(None)
        except queue.Full:
            pass
        self._writer.join(timeout=2.0)
        try:
            self._child.stdin.close()
        except OSError:
            pass
        for sig in (None, signal.SIGINT, signal.SIGKILL):
            if sig is not None and self._child.poll() is None:
                self._child.send_signal(sig)
            try:
                self._child.wait(timeout=5.0)
                break
            except subprocess.TimeoutExpired:
                continue


def main(args: list[str] | None = None) -> int:
    """Run the relay until shutdown (``--outlet CONFIG``: the experimenter side)."""
    argv = sys.argv[1:] if args is None else args
    if argv[:1] == ['--outlet']:
        return outlet_main(argv[1])
    experimenter_env = dict(os.environ)   # before the vehicle-graph settings are applied
    try:
        init_vehicle_graph(args)
    except ConfigError as e:
        print(f'experimenter_relay_node: configuration error: {e}', file=sys.stderr)
        return EXIT_CONFIG
    vehicle = None
    try:
        try:
            vehicle = VehicleSide(experimenter_env)
        except CONFIG_ERRORS as e:
            print(f'experimenter_relay_node: configuration error: {e}', file=sys.stderr)
            return EXIT_CONFIG
        rclpy.spin(vehicle)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if vehicle is not None:
            vehicle.close()
            vehicle.destroy_node()
        rclpy.try_shutdown()
    return 1 if vehicle is not None and vehicle.failed else 0


class ExperimenterSide(Node):
    """The relay's node on the experimenter domain: publishers and the optional MISC input."""

    def __init__(self, rows: list[list[str]], misc_input: bool) -> None:
        super().__init__('experimenter_relay_out', use_global_arguments=False)
        self.rejected_inputs = 0
        self._lock = threading.Lock()
        self.publishers_ = [self.create_publisher(_msg_class(ty), topic, getattr(qos, q))
                            for topic, ty, q in rows]
        if misc_input:
            # Volatile: a rating entered before the relay started is not replayed later.
            self.create_subscription(MiscRating, MISC_INPUT_TOPIC, self._on_misc_input,
                                     qos.STATUS)

    def publish_frames(self, stream) -> None:
        """Publish every frame from ``stream`` (the vehicle side) until it ends."""
        while (frame := pipe.read_frame(stream)) is not None:
            index, payload = frame
            if index < len(self.publishers_):
                self.publishers_[index].publish(payload)

    def _on_misc_input(self, msg: MiscRating) -> None:
        try:
            value = check_misc_input(int(msg.value))
        except ValueError as e:
            self.rejected_inputs += 1
            self.get_logger().warning(f'rejected experimenter input: {e}')
            return
        with self._lock:
            sys.stdout.buffer.write(pipe.encode_misc(value))
            sys.stdout.buffer.flush()
        self.get_logger().info(f'MISC {value} from the experimenter domain passed to the '
                               'vehicle side')


def outlet_main(config_json: str) -> int:
    """The experimenter side: publish what the vehicle side pipes in (stdin) until it ends."""
    config = json.loads(config_json)
    rclpy.init(args=[], domain_id=int(config['domain_id']))
    node = ExperimenterSide(config['rows'], bool(config['misc_input']))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=_spin_quietly, args=(executor,), daemon=True)
    spinner.start()
    try:
        node.publish_frames(sys.stdin.buffer)
    except (KeyboardInterrupt, pipe.PipeError):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        spinner.join(timeout=2.0)
    return 0


def _spin_quietly(executor: SingleThreadedExecutor) -> None:
    try:
        executor.spin()
    except ExternalShutdownException:
        pass


if __name__ == '__main__':
    sys.exit(main())
