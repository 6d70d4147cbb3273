"""experimenter_relay_node: one-way relay from the vehicle graph to the experimenter domain.

Two rclpy contexts in one process: the vehicle context (``ROS_DOMAIN_ID``, discovery limited to
this machine) and the experimenter context (``experimenter.domain_id``, subnet discovery). Every
row of :data:`experimenter_relay_node.policy.RELAYED` is subscribed raw on the vehicle side and
re-published byte for byte on the experimenter side. On the experimenter side the relay
subscribes to nothing, except ``misc/input`` when ``misc_input.enabled`` is true; such a rating
is range-checked and handed to the MISC logger's ``misc/submit`` service, never anything else.
"""

import importlib
import os
import sys
import threading

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from experimenter_relay_node.policy import (
    MISC_INPUT_TOPIC,
    RelayConfigError,
    RelaySettings,
    check_misc_input,
)
from road2track_interfaces.msg import MiscRating
from road2track_interfaces.srv import SubmitMisc
from road2track_ros import names, qos
from road2track_ros.domains import (
    DISCOVERY_RANGE,
    EXPERIMENTER_DOMAIN_ID,
    apply_vehicle_discovery,
    vehicle_domain_id,
)
from road2track_ros.node_main import EXIT_CONFIG
from road2track_ros.params import Param, declare_all

PARAMS = (
    Param('experimenter.domain_id', EXPERIMENTER_DOMAIN_ID,
          'DDS domain id of the experimenter domain (the laptop running road2track watch); '
          'must differ from the vehicle domain (ROS_DOMAIN_ID).',
          read_only=True, min_value=0, max_value=101),
    Param('misc_input.enabled', False,
          'Accept MISC ratings (0-10) from the experimenter domain on misc/input and hand them '
          'to the MISC logger (misc/submit). Off: the relay subscribes to nothing there.',
          read_only=True),
    Param('topics', [row[0] for row in RelaySettings(0, 1).rows()],
          'Vehicle-graph topics to relay (a subset of the relayable status topics).',
          read_only=True),
)


def _msg_class(type_name: str):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class VehicleSide(Node):
    """The relay's node in the vehicle graph: parameters, raw subscriptions, submit client."""

    def __init__(self, context: Context) -> None:
        super().__init__('experimenter_relay', context=context)
        values = declare_all(self, PARAMS)
        self.settings = RelaySettings(
            vehicle_domain_id=vehicle_domain_id(),
            experimenter_domain_id=int(values['experimenter.domain_id']),
            misc_input_enabled=bool(values['misc_input.enabled']),
            topics=tuple(values['topics']))
        self.relayed = 0
        self._submit = self.create_client(SubmitMisc, names.MISC_SUBMIT)


class ExperimenterSide(Node):
    """The relay's node on the experimenter domain: publishers and the optional MISC input."""

    def __init__(self, context: Context, vehicle: VehicleSide) -> None:
        super().__init__('experimenter_relay_out', context=context,
                         use_global_arguments=False)
        self._vehicle = vehicle
        self.rejected_inputs = 0
        self.forwarded_inputs = 0
        for topic, type_name, qos_name in vehicle.settings.rows():
            profile = getattr(qos, qos_name)
            pub = self.create_publisher(_msg_class(type_name), topic, profile)
            vehicle.create_subscription(
                _msg_class(type_name), topic, self._forwarder(pub), profile, raw=True)
        if vehicle.settings.misc_input_enabled:
            # Volatile: a rating entered before the relay started is not replayed later.
            self.create_subscription(MiscRating, MISC_INPUT_TOPIC, self._on_misc_input,
                                     qos.STATUS)

    def _forwarder(self, pub):
        def forward(data: bytes) -> None:
            pub.publish(data)
            self._vehicle.relayed += 1
        return forward

    def _on_misc_input(self, msg: MiscRating) -> None:
        try:
            value = check_misc_input(int(msg.value))
        except ValueError as e:
            self.rejected_inputs += 1
            self.get_logger().warning(f'rejected experimenter input: {e}')
            return
        client = self._vehicle._submit
        if not client.service_is_ready():
            self.rejected_inputs += 1
            self.get_logger().error(
                f'MISC {value} from the experimenter domain NOT forwarded: the MISC logger '
                f'service {names.MISC_SUBMIT} is not available')
            return
        req = SubmitMisc.Request(value=value, source=MiscRating.SOURCE_SERVICE)
        future = client.call_async(req)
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


def main(args: list[str] | None = None) -> int:
    """Run the relay until shutdown."""
    apply_vehicle_discovery()
    rclpy.init(args=args)
    vehicle_ctx = rclpy.get_default_context()
    experimenter_ctx = Context()
    vehicle = experimenter = None
    thread = None
    try:
        try:
            vehicle = VehicleSide(vehicle_ctx)
        except (RelayConfigError, ValueError) as e:
            print(f'experimenter_relay_node: configuration error: {e}', file=sys.stderr)
            return EXIT_CONFIG
        # rcl reads the discovery range from the environment when a context is initialised.
        os.environ[DISCOVERY_RANGE] = 'SUBNET'
        try:
            rclpy.init(context=experimenter_ctx,
                       domain_id=vehicle.settings.experimenter_domain_id)
        finally:
            apply_vehicle_discovery()
        experimenter = ExperimenterSide(experimenter_ctx, vehicle)
        vehicle.get_logger().info(
            f'relaying {len(vehicle.settings.rows())} topics from domain '
            f'{vehicle.settings.vehicle_domain_id} to experimenter domain '
            f'{vehicle.settings.experimenter_domain_id}; MISC input '
            f'{"enabled" if vehicle.settings.misc_input_enabled else "disabled"}')
        ex_e = SingleThreadedExecutor(context=experimenter_ctx)
        ex_e.add_node(experimenter)
        thread = threading.Thread(target=_spin_quietly, args=(ex_e,), daemon=True)
        thread.start()
        rclpy.spin(vehicle)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if experimenter is not None:
            experimenter.destroy_node()
        if vehicle is not None:
            vehicle.destroy_node()
        rclpy.try_shutdown(context=experimenter_ctx)
        rclpy.try_shutdown()
        if thread is not None:
            thread.join(timeout=2.0)
    return 0


def _spin_quietly(executor: SingleThreadedExecutor) -> None:
    try:
        executor.spin()
    except ExternalShutdownException:
        pass


if __name__ == '__main__':
    sys.exit(main())
