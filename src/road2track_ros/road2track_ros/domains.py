"""The two DDS domains of the suite: the vehicle graph and the experimenter's view of it.

The vehicle graph (planner, CAN bridge, simulated vehicle, MISC logger, MSDV monitor, recorder,
player, the experimenter relay's vehicle side) accepts traffic only from the vehicle PC itself.
Every vehicle-graph process calls :func:`apply_vehicle_discovery` before ``rclpy.init`` (every
node's ``main`` through :func:`road2track_ros.node_main.run_node`, so it holds under ``ros2 run``
and ``ros2 launch`` as well). It makes Fast DDS load the suite's own profile,
``road2track_ros/data/fastdds_vehicle.xml`` (:func:`vehicle_profile_path`): no built-in
transports, shared memory plus UDPv4 on the loopback interface only, so every UDP socket of the
participant is bound to 127.0.0.1 and no multicast is used. A datagram from another host never
reaches it, whatever discovery setting the sender uses (multicast, static peers naming the
vehicle PC, a discovery server).

For that profile to apply unchanged the environment is fixed too:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``: with ``LOCALHOST`` rmw_fastrtps (Jazzy) adds
  a UDPv4 transport of its own, bound to 0.0.0.0, beside the profile's;
- ``ROS_STATIC_PEERS``, ``ROS_LOCALHOST_ONLY`` (forces ``LOCALHOST``), ``ROS_DISCOVERY_SERVER``,
  ``ROS_SUPER_CLIENT``, ``FASTDDS_ENVIRONMENT_FILE`` and ``RMW_FASTRTPS_USE_QOS_FROM_XML`` are
  removed; ``SKIP_DEFAULT_XML=1`` keeps Fast DDS from also loading a
  ``DEFAULT_FASTRTPS_PROFILES.xml`` from the working directory;
- a profiles file the user set (``FASTRTPS_DEFAULT_PROFILES_FILE`` /
  ``FASTDDS_DEFAULT_PROFILES_FILE``) is **replaced, loudly**: one warning line on stderr names
  the ignored value. The boundary is never weakened silently, and a node does not refuse to start
  because of a shell-wide setting meant for other programs;
- ``RMW_IMPLEMENTATION`` must be a Fast DDS rmw (unset, ``rmw_fastrtps_cpp`` or
  ``rmw_fastrtps_dynamic_cpp``); anything else raises :class:`VehicleGraphError` (the profile
  would not apply), and the node exits with a one-line error.

A second, optional layer is the host firewall: :func:`vehicle_firewall_nft` returns the
nftables rules that drop every datagram to the vehicle domain's DDS ports not arriving on ``lo``.

The experimenter domain (default id :data:`EXPERIMENTER_DOMAIN_ID`, subnet discovery) carries only
what the experimenter relay republishes one way: MSDV state, MISC ratings and prompts, NDRT
counts, session, bus and diagnostics status. ``road2track watch`` on the laptop joins that domain.
**A graph of its own.** A demo, and every test session that starts nodes, runs on a domain of
its own (:func:`reserve_free_domain`): one that no participant on this machine uses, checked
before it starts, and held for the run by a lock file, so two runs choosing at the same moment
never take the same one. "Uses" is read from the kernel's socket table
(:func:`domain_ports_in_use`): every Fast DDS participant on a domain binds UDP ports of that
domain's range (:func:`dds_port_range`), the suite's loopback profile included, so a running
session on the vehicle domain is seen as busy.

This module does not import rclpy.
"""

from collections.abc import Callable, Iterable, MutableMapping
from importlib import resources
import os
from pathlib import Path
import sys
import tempfile

from road2track_core import ConfigError

DISCOVERY_RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
STATIC_PEERS = 'ROS_STATIC_PEERS'
DOMAIN = 'ROS_DOMAIN_ID'
RMW = 'RMW_IMPLEMENTATION'

#: Profiles-file variables read by Fast DDS 2.x (FASTRTPS_) and 3.x (FASTDDS_).
PROFILES_FILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: Fast DDS skips ``./DEFAULT_FASTRTPS_PROFILES.xml`` when this is ``1``.
SKIP_DEFAULT_XML = 'SKIP_DEFAULT_XML'
#: Variables removed from a vehicle-graph process: each would add peers or transports.
VEHICLE_CLEARED = ('ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY', 'ROS_DISCOVERY_SERVER',
                   'ROS_SUPER_CLIENT', 'FASTDDS_ENVIRONMENT_FILE',
                   'RMW_FASTRTPS_USE_QOS_FROM_XML')
#: rmw implementations that read the Fast DDS profile.
FASTDDS_RMWS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')

#: Default domain id of the experimenter domain (``ROS_DOMAIN_ID`` of the laptop).
EXPERIMENTER_DOMAIN_ID = 73


class DomainError(ConfigError):
    """A domain id is out of range or the two domains would be the same."""


class VehicleGraphError(DomainError):
    """The vehicle graph's loopback-only transport cannot be applied (RMW, missing profile)."""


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


def vehicle_profile_path() -> str:
    """Return the path of the vehicle graph's Fast DDS profile (package data).

    :raises VehicleGraphError: the file is not installed.
    """
    path = resources.files('road2track_ros') / 'data' / 'fastdds_vehicle.xml'
    if not path.is_file():
        raise VehicleGraphError(f'the vehicle graph\'s Fast DDS profile {path} is not installed')
    return os.fspath(path)


def check_vehicle_rmw(identifier: str | None) -> None:
    """Refuse an rmw implementation that does not read the Fast DDS profile.

    :param identifier: ``RMW_IMPLEMENTATION`` or the loaded rmw's identifier; None/'' = default.
    :raises VehicleGraphError: any other rmw.
    """
    if identifier and identifier.strip() not in FASTDDS_RMWS:
        raise VehicleGraphError(
            f'{RMW}={identifier.strip()}: the vehicle graph runs only on Fast DDS '
            f'({" or ".join(FASTDDS_RMWS)}), whose loopback-only profile keeps the network '
            f'out; unset {RMW} for the suite\'s nodes')


def _warn(text: str) -> None:
    print(text, file=sys.stderr)


def apply_vehicle_discovery(
        env: MutableMapping[str, str] | None = None,
        warn: Callable[[str], None] | None = _warn) -> MutableMapping[str, str]:
    """Make ``env`` (default: this process' environment) a vehicle-graph environment.

    Sets the loopback-only Fast DDS profile and the variables the module docstring lists. Call
    it before ``rclpy.init``. Idempotent: a second call changes and reports nothing.

    :param warn: called with one line per user setting that is replaced or removed.
    :raises VehicleGraphError: ``RMW_IMPLEMENTATION`` is not a Fast DDS rmw, or the profile is
        missing.
    """
    env = os.environ if env is None else env
    check_vehicle_rmw(env.get(RMW))
    profile = vehicle_profile_path()
    notes = []
    for var in PROFILES_FILE_VARS:
        old = env.get(var, '')
        if old and old != profile:
            notes.append(f'{var}={old} ignored: the vehicle graph uses only its loopback '
                         f'profile {profile}')
        env[var] = profile
    for var in VEHICLE_CLEARED:
        old = env.pop(var, None)
        if old and var != 'RMW_FASTRTPS_USE_QOS_FROM_XML':
            notes.append(f'{var}={old} ignored: the vehicle graph accepts peers on this '
                         'machine only')
    env[SKIP_DEFAULT_XML] = '1'
    env[DISCOVERY_RANGE] = 'SYSTEM_DEFAULT'
    if warn is not None:
        for n in notes:
            warn(f'road2track: {n}')
    return env


def dds_port_range(domain_id: int) -> tuple[int, int]:
    """Return the first and last UDP port of DDS domain ``domain_id`` (RTPS well-known ports).

    Port base 7400, domain gain 250: discovery multicast ``7400 + 250 d``, then discovery and user
    unicast up to participant id 119 (``7400 + 250 d + 11 + 2 * 119``).
    """
    base = 7400 + 250 * check_domain_id(domain_id, 'domain id')
    return base, base + 249


def vehicle_firewall_nft(domain_id: int) -> str:
    """Return an nftables script that drops DDS traffic of the vehicle domain not on loopback.

    The same guarantee as the profile, a second time, enforced by the host: every UDP datagram
    to the vehicle domain's ports (:func:`dds_port_range`) arriving on another interface than
    ``lo`` is dropped. The experimenter domain (other ports) is untouched. Load it as root with
    ``nft -f FILE`` (replaces an earlier copy); remove it with
    ``nft delete table inet road2track_vehicle``.
    """
    lo, hi = dds_port_range(domain_id)
    return (f'table inet road2track_vehicle\n'
            f'delete table inet road2track_vehicle\n'
            f'table inet road2track_vehicle {{\n'
            f'  chain input {{\n'
            f'    type filter hook input priority filter; policy accept;\n'
            f'    iifname != "lo" udp dport {lo}-{hi} counter drop '
            f'comment "road2track: DDS domain {domain_id} (vehicle graph) is loopback only"\n'
            f'  }}\n'
            f'}}\n')


def vehicle_environ(base: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Return a copy of ``base`` (default ``os.environ``) for a vehicle-graph process."""
    return dict(apply_vehicle_discovery(dict(os.environ if base is None else base), warn=None))


def experimenter_environ(domain_id: int = EXPERIMENTER_DOMAIN_ID,
                         base: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Return a copy of ``base`` for a process on the experimenter domain (subnet discovery).

    The vehicle graph's loopback profile (if ``base`` carries it) is removed: the experimenter
    domain uses Fast DDS' defaults on the network.
    """
    env = dict(os.environ if base is None else base)
    env[DOMAIN] = str(check_domain_id(domain_id, 'experimenter domain'))
    env[DISCOVERY_RANGE] = 'SUBNET'
    env.pop(STATIC_PEERS, None)
    try:
        profile = vehicle_profile_path()
    except VehicleGraphError:
        profile = None
    for var in PROFILES_FILE_VARS:
        if env.get(var) == profile:
            del env[var]
    return env


#: Domain ids a demo or a test session may take (0-101 work on every platform; 0 is ROS' default
#: and a vehicle PC's, 73 the experimenter's).
OWN_DOMAIN_CANDIDATES = tuple(d for d in range(1, 102) if d != EXPERIMENTER_DOMAIN_ID)
#: The kernel's UDP socket tables (this network namespace).
UDP_TABLES = ('/proc/net/udp', '/proc/net/udp6')


class DomainBusyError(DomainError):
    """No free domain is left, or the chosen one is not empty."""


def bound_udp_ports(tables: Iterable[str | os.PathLike] = UDP_TABLES) -> set[int]:
    """Return the local UDP ports bound on this machine (network namespace), any process."""
    ports: set[int] = set()
    for table in tables:
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 1 and ':' in fields[1]:
                ports.add(int(fields[1].rsplit(':', 1)[1], 16))
    return ports


def domain_ports_in_use(domain_id: int, ports: set[int] | None = None) -> list[int]:
    """Return the bound UDP ports of ``domain_id``'s range: non-empty while a participant runs.

    :param ports: the bound ports (default: :func:`bound_udp_ports` now).
    """
    lo, hi = dds_port_range(domain_id)
    ports = bound_udp_ports() if ports is None else ports
    return sorted(p for p in ports if lo <= p <= hi)


def participant_ids(domain_id: int, ports: set[int] | None = None) -> list[int]:
    """Return the participant ids on ``domain_id`` on this machine (their bound discovery ports).

    Participant ``i`` binds the metatraffic unicast port ``7400 + 250 d + 10 + 2 i``.
    """
    lo, _ = dds_port_range(domain_id)
    ports = bound_udp_ports() if ports is None else ports
    return [i for i in range(120) if lo + 10 + 2 * i in ports]


def _lock_dir() -> Path:
    d = Path(tempfile.gettempdir()) / 'road2track-domains'
    d.mkdir(exist_ok=True)
    try:
        d.chmod(0o1777)  # every user's runs share the reservations
    except OSError:
        pass
    return d


class DomainLease:
    """A domain reserved for one run: its id, held by a lock until :meth:`release`.

    The lock (``flock`` on ``$TMPDIR/road2track-domains/domain-<id>.lock``) ends with the
    process, so a killed run frees its domain.
    """

    def __init__(self, domain_id: int, fd: int) -> None:
        self.domain_id = domain_id
        self._fd: int | None = fd

    def release(self) -> None:
        """Free the domain (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _try_lock(domain_id: int) -> int | None:
    import fcntl

    path = _lock_dir() / f'domain-{domain_id}.lock'
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def reserve_free_domain(exclude: Iterable[int] = (), candidates: Iterable[int] | None = None,
                        start: int | None = None) -> DomainLease:
    """Reserve a domain no other run has reserved and no participant on this machine uses.

    :param exclude: ids never to take (the vehicle domain of this shell, say).
    :param candidates: ids to try (default :data:`OWN_DOMAIN_CANDIDATES`), in turn from a
        place that depends on ``start`` (default: the process id), so parallel runs spread.
    :raises DomainBusyError: every candidate is reserved or in use (the message says which).
    """
    pool = [d for d in (OWN_DOMAIN_CANDIDATES if candidates is None else candidates)
            if d not in set(exclude)]
    if not pool:
        raise DomainBusyError('no domain id to choose from')
    first = (os.getpid() if start is None else start) % len(pool)
    busy: list[int] = []
    ports = bound_udp_ports()
    for d in pool[first:] + pool[:first]:
        if domain_ports_in_use(d, ports):
            busy.append(d)
            continue
        fd = _try_lock(d)
        if fd is None:
            busy.append(d)
            continue
        if domain_ports_in_use(d):  # someone started on it meanwhile
            os.close(fd)
            busy.append(d)
            continue
        return DomainLease(d, fd)
    raise DomainBusyError(f'no free ROS domain: all of {len(pool)} candidate ids are in use by '
                          f'participants on this machine or reserved by another run')


def check_domain_empty(domain_id: int) -> None:
    """Refuse a domain on which a participant of this machine already runs.

    :raises DomainBusyError: naming the domain and the ports its participants hold.
    """
    used = domain_ports_in_use(check_domain_id(domain_id, 'domain id'))
    if used:
        raise DomainBusyError(
            f'ROS domain {domain_id} is not empty: participants on this machine hold its '
            f'UDP ports {", ".join(map(str, used[:6]))}{" ..." if len(used) > 6 else ""}; '
            f'another run or session is on it')
