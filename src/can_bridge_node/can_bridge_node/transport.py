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
import sys
import threading
from typing import Any

import can

from can_bridge_node.errors import ConfigError, TransportError

DEFAULT_REMOTE_PORT = 54701
DEFAULT_REMOTE_URL = f'ws://127.0.0.1:{DEFAULT_REMOTE_PORT}/'
#: the virtual channel a remote server serves
REMOTE_VIRTUAL_CHANNEL = 'road2track'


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
            raise ConfigError(f'bus.interface: expected one of {sorted(BACKENDS)}, got '
                              f'{self.interface!r}')
        if not self.channel and self.interface != 'remote':
            raise ConfigError('bus.channel: expected a channel name like can0, got ""')
        if not 10000 <= int(self.bitrate) <= 8000000:
            raise ConfigError(f'bus.bitrate: expected 10000..8000000 bit/s, got {self.bitrate!r}')
        if self.interface == 'remote' and not self.remote_url.startswith(('ws://', 'wss://')):
            raise ConfigError(f'bus.remote_url: expected ws://host:port/, got '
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
    return can.Bus(interface='remote', channel=s.remote_url, ignore_config=True,
                   bitrate=s.bitrate, receive_own_messages=s.receive_own_messages)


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


def _server_classes() -> tuple[type, type]:
    """Return python-can-remote's server and handler classes, made quiet and leak-free.

    The library's per-client send thread dies with a traceback when a client vanishes (a
    killed process, a pulled cable) and then never shuts its virtual bus down, so the bus
    keeps queueing frames nobody reads.  These subclasses end the client quietly and always
    shut its bus down; the protocol itself is the library's.
    """
    import logging

    from can_remote import server as srv
    from can_remote.websocket import WebSocket, get_accept_key

    log = logging.getLogger('can_bridge_node.transport')

    class Protocol(srv.RemoteServerProtocol):
        def _send_to_client(self) -> None:
            try:
                while self.running:
                    msg = self.bus.recv(0.1)
                    if msg is not None:
                        self.send_msg(msg)
            except Exception as e:  # noqa: BLE001 - the client is gone
                log.debug('client connection lost: %s', e)
            finally:
                self.running = False
                self.bus.shutdown()

        def run(self) -> None:
            try:
                super().run()
            except Exception as e:  # noqa: BLE001
                log.debug('client connection ended: %s', e)

        def terminate(self, exc: BaseException) -> None:
            try:
                super().terminate(exc)
            except OSError:
                pass

    class Handler(srv.ClientRequestHandler):
        def start_websocket(self) -> None:
            self.send_response(101)
            self.send_header('Upgrade', 'WebSocket')
            self.send_header('Connection', 'Upgrade')
            self.send_header('Sec-WebSocket-Accept',
                             get_accept_key(self.headers['Sec-WebSocket-Key']))
            offered = [p.strip() for p in
                       self.headers.get('Sec-WebSocket-Protocol', 'can.json.v1').split(',')]
            name = 'can.binary+json.v1' if 'can.binary+json.v1' in offered else 'can.json.v1'
            self.send_header('Sec-WebSocket-Protocol', name)
            self.end_headers()
            try:
                protocol = Protocol(self.server.config, WebSocket(None, name, sock=self.request))
            except Exception as e:  # noqa: BLE001 - a bad bus request
                log.warning('client %s refused: %s', self.address_string(), e)
                return
            self.server.clients.append(protocol)
            try:
                protocol.run()
            finally:
                self.server.clients.remove(protocol)

    class Server(srv.RemoteServer):
        def __init__(self, host: str, port: int, **config: Any) -> None:
            import http.server

            self.config = config
            self.clients = []
            http.server.HTTPServer.__init__(self, (host, port), Handler)

        def handle_error(self, request: Any, client_address: Any) -> None:
            log.debug('client %s: connection error', client_address)

    return Server, Handler


class RemoteServer:
    """A python-can-remote server over a virtual bus, serving in a background thread.

    Use :func:`start_remote_server`; :meth:`close` (or ``with``) stops it and drops clients.
    """

    def __init__(self, host: str, port: int, channel: str) -> None:
        server_cls, _ = _server_classes()
        # Every client costs the server two threads (socket -> bus, bus -> socket).  With
        # CPython's default 5 ms switch interval a thread woken by a frame can wait that long
        # for the interpreter while another one runs; hand it over within 0.5 ms instead
        # (process-wide; only ever lowered).
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        self.host = host
        self.channel = channel
        try:
            self._server = server_cls(host, port, interface='virtual', channel=channel,
                                      ignore_config=True, receive_own_messages=False,
                                      preserve_timestamps=False)
        except OSError as e:
            raise TransportError(f'cannot serve the CAN bus on {host}:{port}: {e}') from e
        self.port = self._server.server_port
        self._thread = threading.Thread(target=self._server.serve_forever,
                                        kwargs={'poll_interval': 0.1},
                                        name=f'can-remote-{self.port}', daemon=True)
        self._thread.start()
        self._closed = False

    def serve_forever(self) -> None:
        """Block until :meth:`close` is called from another thread (or Ctrl-C)."""
        try:
            while not self._closed and self._thread.is_alive():
                self._thread.join(0.5)
        finally:
            self.close()

    @property
    def url(self) -> str:
        """The ``ws://`` URL clients connect to."""
        return f'ws://{self.host}:{self.port}/'

    @property
    def clients(self) -> int:
        """Number of connected clients."""
        return len(self._server.clients)

    def close(self) -> None:
        """Stop serving and close every client connection (safe twice)."""
        if self._closed:
            return
        self._closed = True
        self._server.shutdown()
        for proto in list(self._server.clients):
            proto.running = False
            try:
                proto._ws.close(1001, 'server shutting down')
            except OSError:
                pass
            try:
                proto._ws.socket.shutdown(2)
            except OSError:
                pass
        self._server.server_close()
        self._thread.join(2)

    def __enter__(self) -> RemoteServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def start_remote_server(host: str = '127.0.0.1', port: int = DEFAULT_REMOTE_PORT,
                        channel: str = REMOTE_VIRTUAL_CHANNEL) -> RemoteServer:
    """Serve a virtual CAN bus over python-can-remote on ``host:port`` (0: any free port).

    Every client (bridge, simulated vehicle, capture tools) connecting to the returned
    server's :attr:`RemoteServer.url` shares one bus.  Loopback only by default.

    :raises TransportError: the port is taken.
    """
    return RemoteServer(host, port, channel)
