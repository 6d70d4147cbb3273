"""CAN transport: a python-can ``Bus`` from settings, through a small backend registry.

Backends (*CAN transport* in ``docs/CONVENTIONS.md``; every bus is opened with
``ignore_config=True``, so no ``~/.canrc`` or environment variable changes what the suite talks
to):

* ``socketcan`` — Linux SocketCAN: ``can0`` on the car, ``vcan0`` in the vcan tests.
* ``virtual`` — python-can's in-process virtual bus (unit tests, one process).
* ``remote`` — python-can-remote over a loopback websocket (``ws://127.0.0.1:54701/``): the
  default where the kernel has no SocketCAN.  Every client of one server shares one virtual
  bus.  Start the server with ``road2track can serve`` or in-process with
  :func:`start_remote_server`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import can

from road2track_core.can.errors import CanConfigError, TransportError
from road2track_core.params import Param, check_fields

if TYPE_CHECKING:
    from road2track_core.can.remote import RemoteServer

DEFAULT_REMOTE_PORT = 54701
DEFAULT_REMOTE_URL = f'ws://127.0.0.1:{DEFAULT_REMOTE_PORT}/'
#: the virtual channel a remote server serves
REMOTE_VIRTUAL_CHANNEL = 'road2track'
#: the bit rates :class:`BusSettings` accepts [bit/s]
BITRATE_RANGE = (10000, 8000000)
#: The ``bus.bitrate`` parameter: a node declares it, :class:`BusSettings` checks its field.
BITRATE_PARAM = Param('bus.bitrate', 500000, 'nominal CAN bit rate [bit/s] (SocketCAN: set by '
                      'the system with ip link; recorded and sent in the remote bus request)',
                      True, *BITRATE_RANGE, field='bitrate')


@dataclass(frozen=True)
class BusSettings:
    """How to reach the CAN bus.

    :param interface: ``socketcan``, ``virtual`` or ``remote``.
    :param channel: ``can0`` / ``vcan0`` (socketcan), any name (virtual); unused for remote.
    :param bitrate: nominal bit rate [bit/s] (set on the interface by the system for
        SocketCAN; recorded and passed to backends that take it).
    :param fd: CAN FD frames.
    :param remote_url: ``ws://host:port/`` of the python-can-remote server.
    :param receive_own_messages: also receive the frames this bus sends (tests, capture).
    """

    interface: str = 'remote'
    channel: str = 'vcan0'
    bitrate: int = 500000
    fd: bool = False
    remote_url: str = DEFAULT_REMOTE_URL
    receive_own_messages: bool = False

    def __post_init__(self) -> None:
        if self.interface not in BACKENDS:
            raise CanConfigError(f'bus.interface: expected one of {sorted(BACKENDS)}, got '
                                 f'{self.interface!r}')
        if not self.channel and self.interface != 'remote':
            raise CanConfigError('bus.channel: expected a channel name like can0, got ""')
        check_fields(self, (BITRATE_PARAM,), CanConfigError)
        if self.interface == 'remote' and not self.remote_url.startswith(('ws://', 'wss://')):
            raise CanConfigError(f'bus.remote_url: expected ws://host:port/, got '
                                 f'{self.remote_url!r}')

    def describe(self) -> str:
        """Return a short human-readable description (for logs and diagnostics)."""
        if self.interface == 'remote':
            return f'remote {self.remote_url}'
        return f'{self.interface} {self.channel}' + (' (FD)' if self.fd else '')


def _socketcan(s: BusSettings) -> can.BusABC:
    return can.Bus(interface='socketcan', channel=s.channel, fd=s.fd, ignore_config=True,
                   receive_own_messages=s.receive_own_messages)


def _virtual(s: BusSettings) -> can.BusABC:
    return can.Bus(interface='virtual', channel=s.channel, ignore_config=True,
                   receive_own_messages=s.receive_own_messages, preserve_timestamps=False)


def _remote(s: BusSettings) -> can.BusABC:
    # The config dict is sent to the server as the bus request; the server's own settings win.
    bus = can.Bus(interface='remote', channel=s.remote_url, ignore_config=True,
                  bitrate=s.bitrate, receive_own_messages=s.receive_own_messages)
    from road2track_core.can.remote import buffered  # lazy: python-can-remote (optional)

    buffered(bus.remote_protocol._ws)
    return bus


#: backend name -> opener (a BACKENDS-style registry: *CAN transport*, docs/CONVENTIONS.md)
BACKENDS: dict[str, Callable[[BusSettings], can.BusABC]] = {
    'socketcan': _socketcan,
    'virtual': _virtual,
    'remote': _remote,
}


def open_bus(settings: BusSettings) -> can.BusABC:
    """Open the bus described by ``settings``.

    :raises TransportError: the interface does not exist, is down, or the remote server does
        not answer (the message names the interface and the cause).
    """
    try:
        return BACKENDS[settings.interface](settings)
    except Exception as e:  # python-can backends raise OSError, CanError, ValueError, ...
        hint = ''
        if settings.interface == 'remote':
            hint = ' (is the server running? start it with: road2track can serve)'
        elif settings.interface == 'socketcan':
            hint = (f' (does {settings.channel} exist and is it up? e.g. '
                    f'ip link set {settings.channel} up type can bitrate {settings.bitrate})')
        raise TransportError(f'cannot open CAN bus {settings.describe()}: '
                             f'{type(e).__name__}: {e}{hint}') from e


def close_bus(bus: can.BusABC | None) -> None:
    """Shut ``bus`` down; safe to call twice and on a bus whose connection is already gone."""
    if bus is None or getattr(bus, '_is_shutdown', False):
        return
    proto = getattr(bus, 'remote_protocol', None)
    if proto is not None:
        # python-can-remote's own shutdown waits for the server's close reply without a time
        # limit; on a dead or stuck connection that never comes.  Close the socket directly.
        try:
            proto.close()
        except OSError:
            pass
        try:
            bus.socket.close()
        except OSError:
            pass
        can.BusABC.shutdown(bus)
        return
    try:
        bus.shutdown()
    except Exception:  # noqa: BLE001 - a dead connection cannot be closed more cleanly
        pass
    bus._is_shutdown = True


def start_remote_server(host: str = '127.0.0.1', port: int = DEFAULT_REMOTE_PORT,
                        channel: str = REMOTE_VIRTUAL_CHANNEL) -> RemoteServer:
    """Serve a virtual CAN bus over python-can-remote on ``host:port`` (0: any free port).

    Every client (bridge, simulated vehicle, capture tools) connecting to the returned
    server's :attr:`RemoteServer.url` shares one bus.  Loopback only by default.

    :raises TransportError: the port is taken.
    """
    from road2track_core.can.remote import RemoteServer  # lazy: python-can-remote (optional)

    return RemoteServer(host, port, channel)
