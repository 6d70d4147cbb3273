"""The two DDS domains of the suite: the vehicle graph and the experimenter's view of it.

The vehicle graph (planner, CAN bridge, simulated vehicle, MISC logger, MSDV monitor, recorder)
discovers only processes on the vehicle PC: every node's ``main`` (via
:func:`road2track_ros.node_main.run_node`) forces ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and
clears ``ROS_STATIC_PEERS``, whatever the user's shell says. Nothing on the Wi-Fi can therefore
reach a vehicle-graph topic, in particular ``plan``, ``abort`` or the bridge's inputs.

The experimenter domain (default id :data:`EXPERIMENTER_DOMAIN_ID`, discovery on the subnet)
carries only what the experimenter relay republishes one way: MSDV state, MISC ratings and
prompts, NDRT counts, session, bus and diagnostics status. ``road2track watch`` on the laptop
joins that domain. This module does not import rclpy.
"""

from collections.abc import MutableMapping
import os

DISCOVERY_RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
STATIC_PEERS = 'ROS_STATIC_PEERS'
DOMAIN = 'ROS_DOMAIN_ID'

#: Default domain id of the experimenter domain (``ROS_DOMAIN_ID`` of the laptop).
EXPERIMENTER_DOMAIN_ID = 73


class DomainError(ValueError):
    """A domain id is out of range or the two domains would be the same."""


def check_domain_id(value: int, what: str) -> int:
    """Return ``value`` if it is a usable DDS domain id (0-101 on every platform)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 101:
        raise DomainError(f'{what}: expected a domain id in 0..101, got {value!r}')
    return value


def vehicle_domain_id(env: MutableMapping[str, str] | None = None) -> int:
    """Return the vehicle graph's domain id: ``ROS_DOMAIN_ID`` if set, else 0 (ROS default)."""
    env = os.environ if env is None else env
    raw = env.get(DOMAIN, '').strip()
    if not raw:
        return 0
    try:
        return check_domain_id(int(raw), DOMAIN)
    except ValueError as e:
        raise DomainError(f'{DOMAIN}: expected a domain id in 0..101, got {raw!r}') from e


def apply_vehicle_discovery(
        env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Limit discovery to this machine in ``env`` (default: this process' environment)."""
    env = os.environ if env is None else env
    env[DISCOVERY_RANGE] = 'LOCALHOST'
    env.pop(STATIC_PEERS, None)
    return env


def vehicle_environ(base: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Return a copy of ``base`` (default ``os.environ``) for a vehicle-graph process."""
    return dict(apply_vehicle_discovery(dict(os.environ if base is None else base)))


def experimenter_environ(domain_id: int = EXPERIMENTER_DOMAIN_ID,
                         base: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Return a copy of ``base`` for a process on the experimenter domain (subnet discovery)."""
    env = dict(os.environ if base is None else base)
    env[DOMAIN] = str(check_domain_id(domain_id, 'experimenter domain'))
    env[DISCOVERY_RANGE] = 'SUBNET'
    env.pop(STATIC_PEERS, None)
    return env
