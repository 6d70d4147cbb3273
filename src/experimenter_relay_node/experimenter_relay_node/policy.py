"""What the experimenter relay forwards, in which direction, and how it checks MISC input.

Plain Python (no rclpy): the node maps these rows onto subscriptions and publishers.

Vehicle -> experimenter (one way, re-published byte for byte): status, and the vehicle state
for the laptop's live map (``road2track foxglove``: the car on the track). Nothing in
:data:`RELAYED` can command the vehicle, and the relay subscribes to nothing on the experimenter
side except, when enabled, MISC input on :data:`MISC_INPUT_TOPIC`, which it forwards only as a
MISC rating through the logger's ``misc/submit`` service, after :func:`check_misc_input`.
"""

from dataclasses import dataclass

from experimenter_relay_node.errors import RelayConfigError
from road2track_core import Param, check_fields
from road2track_ros import EXPERIMENTER_DOMAIN_ID

#: The only experimenter-side topic the relay ever subscribes to (and only when enabled).
MISC_INPUT_TOPIC = 'misc/input'

#: Topics, types and QoS names (road2track_ros.qos) relayed from the vehicle graph.
RELAYED: tuple[tuple[str, str, str], ...] = (
    ('msdv/state', 'road2track_interfaces/msg/MsdvState', 'STATUS'),
    ('misc/rating', 'road2track_interfaces/msg/MiscRating', 'EVENTS'),
    ('misc/prompt', 'road2track_interfaces/msg/MiscPrompt', 'EVENTS'),
    ('misc/ndrt', 'road2track_interfaces/msg/NdrtCount', 'EVENTS'),
    ('session', 'road2track_interfaces/msg/SessionInfo', 'LATCHED'),
    ('abort', 'road2track_interfaces/msg/Abort', 'EVENTS'),
    ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'STATUS'),
    ('vehicle/state', 'road2track_interfaces/msg/VehicleState', 'STREAM'),
)

#: Topics that must never appear in :data:`RELAYED` in either direction: they command the car.
FORBIDDEN = frozenset({'plan', 'plan/target', 'can/tx', 'vehicle/engage', 'vehicle/stop'})

#: The node's ``experimenter.domain_id`` parameter: it sets, and checks,
#: :attr:`RelaySettings.experimenter_domain_id` (the vehicle domain, ``ROS_DOMAIN_ID``, is no
#: parameter; it is held to the same limits).
DOMAIN_PARAM = Param(
    'experimenter.domain_id', EXPERIMENTER_DOMAIN_ID,
    'DDS domain id of the experimenter domain (the laptop running road2track watch); must '
    'differ from the vehicle domain (ROS_DOMAIN_ID).', read_only=True, min_value=0,
    max_value=101, field='experimenter_domain_id')


@dataclass(frozen=True)
class RelaySettings:
    """Settings of the relay node (validated on construction).

    :param vehicle_domain_id: domain of the vehicle graph (loopback-only, on the vehicle PC).
    :param experimenter_domain_id: domain of the experimenter's laptop (subnet discovery).
    :param misc_input_enabled: accept MISC ratings from the experimenter domain.
    :param topics: the subset of :data:`RELAYED` topic names to relay (default all).
    """

    vehicle_domain_id: int
    experimenter_domain_id: int
    misc_input_enabled: bool = False
    topics: tuple[str, ...] = tuple(t for t, _, _ in RELAYED)

    def __post_init__(self) -> None:
        check_fields(self, (DOMAIN_PARAM,), RelayConfigError)
        domain, low, high = self.vehicle_domain_id, DOMAIN_PARAM.min_value, DOMAIN_PARAM.max_value
        if isinstance(domain, bool) or not isinstance(domain, int) or not low <= domain <= high:
            raise RelayConfigError(f'vehicle_domain_id (ROS_DOMAIN_ID): expected a domain id '
                                   f'in {low}..{high}, got {domain!r}')
        if self.vehicle_domain_id == self.experimenter_domain_id:
            raise RelayConfigError(
                f'experimenter domain {self.experimenter_domain_id} is the vehicle domain; '
                'the two must differ')
        known = {name for name, _, _ in RELAYED}
        for topic in self.topics:
            if topic in FORBIDDEN:
                raise RelayConfigError(
                    f'topic {topic!r} commands the vehicle and is never relayed')
            if topic not in known:
                raise RelayConfigError(
                    f'topic {topic!r} is not relayable; expected some of {sorted(known)}')

    def rows(self) -> list[tuple[str, str, str]]:
        """Return the :data:`RELAYED` rows selected by :attr:`topics`."""
        return [r for r in RELAYED if r[0] in self.topics]


def check_misc_input(value: object) -> int:
    """Return ``value`` as a MISC level if it is an integer 0..10.

    :raises ValueError: anything else (with what was received).
    """
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 10:
        raise ValueError(f'MISC input: expected an integer 0..10, got {value!r}')
    return value
