"""python-can-remote, buffered: the client's WebSocket and a relaying server.

Imported only when a remote bus or server is used (:mod:`road2track_core.can.transport`), so
the rest of the library never needs python-can-remote.

python-can-remote's server gives every client a python-can virtual bus and two threads:
a frame goes socket -> ``Message`` -> virtual bus (a deep copy per listener) -> queue ->
the listener's thread -> websocket.  Here a frame from one client is re-framed once and
appended to every other client's outbox (binary clients get the bytes, JSON clients the
JSON event), and each client's send thread writes whatever its outbox holds in one call.
The wire protocol, the handshake, the server-side time stamps (``time.time()`` when the
server relays the frame, as its virtual bus with ``preserve_timestamps=False`` does) and
"no echo to the sender" are the library's, with one difference: a frame that carries its own
recent time stamp (at most :data:`SENDER_STAMP_MAX_AGE_S` old and not ahead of the server's
clock) keeps it.  That is the simulated vehicle's: after the host stalled it, it sends the frames
of its catch-up steps with their steps' times, as a bus controller stamps a frame when it is
on the wire, not when the stalled server got to relay it.  A frame without a stamp (0, what
``can.Message`` holds by default), one replayed with an old stamp, or one from a client whose
clock runs ahead gets the relay time.  A client that vanishes (a killed process, a
pulled cable) ends quietly and is dropped; the library's own thread dies with a traceback
and leaves its bus queueing frames nobody reads.  Periodic send tasks (``periodic_start``)
are refused with an error event.
"""

from __future__ import annotations

import json
import logging
import os
import struct
import sys
import threading
import time
from typing import Any

import can
from can_remote import server as srv
from can_remote.protocol import (
    BINARY_MESSAGE_TYPE,
    BINARY_MSG_STRUCT,
    IS_BRS,
    IS_ERROR_FRAME,
    IS_ESI,
    IS_EXTENDED_ID,
    IS_FD,
    IS_REMOTE_FRAME,
)
from can_remote.websocket import WebSocket, WebsocketClosed, get_accept_key

from road2track_core.can.errors import TransportError


def _xor_mask(data: bytes | bytearray, mask: bytes) -> bytes:
    """``data`` XOR the repeated 4-byte websocket ``mask`` (RFC 6455 5.3)."""
    n = len(data)
    key = (mask * (n // 4 + 1))[:n]
    return (int.from_bytes(data, 'little') ^ int.from_bytes(key, 'little')).to_bytes(n, 'little')


def ws_frame(opcode: int, data: bytes | bytearray, masked: bool = False) -> bytes:
    """One final websocket frame (a client's frames are masked, a server's are not)."""
    n = len(data)
    if n <= 125:
        head = bytes((0x80 | opcode, n | (0x80 if masked else 0)))
    elif n <= 65535:
        head = bytes((0x80 | opcode, 126 | (0x80 if masked else 0))) + n.to_bytes(2, 'big')
    else:
        head = bytes((0x80 | opcode, 127 | (0x80 if masked else 0))) + n.to_bytes(8, 'big')
    if masked:
        mask = os.urandom(4)
        return head + mask + _xor_mask(data, mask)
    return head + bytes(data)


class BufferedWebSocket(WebSocket):
    """python-can-remote's WebSocket with buffered reads and whole-frame masking.

    The library reads every frame with a ``select`` and three ``recv`` calls and masks byte
    by byte in Python: at a few thousand frames per second that is most of a core.  This
    subclass (same protocol, same frames on the wire) reads whatever the socket holds in
    one call and parses frames out of that buffer, and masks with one integer XOR.
    """

    _rbuf: bytearray
    _rpos: int

    def _read_exactly(self, n: int) -> bytearray:
        buf = self._rbuf
        while len(buf) - self._rpos < n:
            chunk = self.socket.recv(65536)
            if not chunk:
                raise WebsocketClosed(1006, 'Socket closed unexpectedly')
            if self._rpos:
                del buf[:self._rpos]
                self._rpos = 0
            buf += chunk
        out = buf[self._rpos:self._rpos + n]
        self._rpos += n
        return out

    def wait(self, timeout: float | None = None) -> bool:
        """Return True if a frame (or part of one) is waiting, within ``timeout``."""
        return len(self._rbuf) > self._rpos or super().wait(timeout)

    def read_frame(self) -> tuple[int, bytearray]:
        """Return ``(opcode, payload)`` of the next websocket frame (unmasked)."""
        b1, b2 = self._read_exactly(2)
        length = b2 & 0x7F
        if length == 126:
            length = int.from_bytes(self._read_exactly(2), 'big')
        elif length == 127:
            length = int.from_bytes(self._read_exactly(8), 'big')
        if b2 & 0x80:
            mask = bytes(self._read_exactly(4))
            return b1 & 0xF, bytearray(_xor_mask(self._read_exactly(length), mask))
        return b1 & 0xF, self._read_exactly(length)

    def send_frame(self, opcode: int, data: bytes | bytearray = b'') -> None:
        """Send one websocket frame, masked as the connection requires."""
        with self._send_lock:
            if not self.closed:
                self.socket.sendall(ws_frame(opcode, data, self.mask))


log = logging.getLogger('road2track_core.can.transport')
stamp = struct.Struct('>d')
binary_type = bytes((BINARY_MESSAGE_TYPE,))
#: a sender's own time stamp is kept if it is at most this old [s] (see the module docstring)
SENDER_STAMP_MAX_AGE_S = 5.0


def relay_stamp(sent: float, now: float) -> float:
    """Return the relayed frame's time stamp: the sender's if recent, else ``now``."""
    return sent if now - SENDER_STAMP_MAX_AGE_S <= sent <= now else now


def json_event(payload: bytearray) -> str:
    """The JSON ``message`` event of a binary frame payload (for JSON clients)."""
    ts, arb, dlc, flags = BINARY_MSG_STRUCT.unpack_from(payload, 1)
    ev = {'timestamp': ts, 'arbitration_id': arb,
          'is_extended_id': bool(flags & IS_EXTENDED_ID),
          'is_remote_frame': bool(flags & IS_REMOTE_FRAME),
          'is_error_frame': bool(flags & IS_ERROR_FRAME), 'dlc': dlc,
          'data': list(payload[1 + BINARY_MSG_STRUCT.size:])}
    if flags & IS_FD:
        ev.update(is_fd=True, bitrate_switch=bool(flags & IS_BRS),
                  error_state_indicator=bool(flags & IS_ESI))
    return json.dumps({'type': 'message', 'payload': ev})


def binary_payload(msg: can.Message) -> bytearray:
    """The binary frame payload of ``msg``, stamped now (for a JSON client's frame)."""
    flags = ((IS_EXTENDED_ID if msg.is_extended_id else 0)
             | (IS_REMOTE_FRAME if msg.is_remote_frame else 0)
             | (IS_ERROR_FRAME if msg.is_error_frame else 0) | (IS_FD if msg.is_fd else 0)
             | (IS_BRS if msg.bitrate_switch else 0)
             | (IS_ESI if msg.error_state_indicator else 0))
    return bytearray(binary_type + BINARY_MSG_STRUCT.pack(
        time.time(), msg.arbitration_id, msg.dlc, flags) + bytes(msg.data))


class Protocol(srv.RemoteServerProtocol):
    """One client: its outbox and send thread, its frames relayed to the others."""

    hub: Any = None                    # the server (its ``clients``)

    def __init__(self, config: dict, websocket: Any) -> None:
        super().__init__(config, websocket)   # bus request -> bus response (library)
        self._out = bytearray()
        self._cv = threading.Condition(threading.Lock())

    def push(self, frame: bytes) -> None:
        """Append an already framed message to this client's outbox."""
        with self._cv:
            self._out += frame
            self._cv.notify()

    def relay(self, payload: bytearray) -> None:
        """Hand one binary CAN frame payload (time stamp: :func:`relay_stamp`) to the others."""
        stamp.pack_into(payload, 1, relay_stamp(stamp.unpack_from(payload, 1)[0], time.time()))
        framed = text = None
        for p in tuple(self.hub.clients):
            if p is self or not p.running:
                continue
            if p._use_binary:
                framed = framed or ws_frame(0x2, payload)
                p.push(framed)
            else:
                text = text or ws_frame(0x1, json_event(payload).encode())
                p.push(text)

    def _send_to_client(self) -> None:
        try:
            while self.running:
                with self._cv:
                    if not self._out:
                        self._cv.wait(0.1)
                    out, self._out = self._out, bytearray()
                if out:
                    with self._ws._send_lock:
                        if self._ws.closed:
                            break
                        self._ws.socket.sendall(out)
        except Exception as e:  # noqa: BLE001 - the client is gone
            log.debug('client connection lost: %s', e)
        finally:
            self.running = False
            self.bus.shutdown()

    def _receive_from_client(self) -> None:
        ws = self._ws
        while self.running:
            try:
                data = ws.read()
            except WebsocketClosed as e:
                log.debug('websocket closed: %s', e)
                break
            if isinstance(data, bytearray):
                if data and data[0] == BINARY_MESSAGE_TYPE:
                    self.relay(data)
                continue
            try:
                event = json.loads(data)
                kind = event['type']
                if kind == 'message':
                    self.relay(binary_payload(can.Message(**event['payload'])))
                elif kind in ('periodic_start', 'periodic_stop'):
                    self.send_error(f'{kind}: periodic send tasks are not served here')
            except (ValueError, TypeError, KeyError) as e:
                self.send_error(e)

    def run(self) -> None:
        """Serve the client until it goes (quietly: a vanished client is normal)."""
        try:
            super().run()
        except Exception as e:  # noqa: BLE001
            log.debug('client connection ended: %s', e)

    def terminate(self, exc: BaseException) -> None:
        """End the connection; a socket already gone is no error."""
        try:
            super().terminate(exc)
        except OSError:
            pass


class Handler(srv.ClientRequestHandler):
    """The websocket handshake (binary protocol offered), then the client's protocol."""

    def start_websocket(self) -> None:
        """Answer the upgrade request and run the client's protocol."""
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
        ws = BufferedWebSocket(None, name, sock=self.request)
        ws._rbuf, ws._rpos = bytearray(), 0
        try:
            protocol = Protocol(self.server.config, ws)
        except Exception as e:  # noqa: BLE001 - a bad bus request
            log.warning('client %s refused: %s', self.address_string(), e)
            return
        protocol.hub = self.server
        self.server.clients.append(protocol)
        try:
            protocol.run()
        finally:
            self.server.clients.remove(protocol)


class Server(srv.RemoteServer):
    """The HTTP server that hands every connection to :class:`Handler` (no virtual bus)."""

    def __init__(self, host: str, port: int, **config: Any) -> None:
        import http.server

        self.config = config
        self.clients = []
        http.server.HTTPServer.__init__(self, (host, port), Handler)

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A connection error: logged at debug level, the server goes on."""
        log.debug('client %s: connection error', client_address)


def buffered(ws: Any) -> Any:
    """Make an open python-can-remote WebSocket a buffered one (:class:`BufferedWebSocket`).

    Only between frames: the library reads nothing ahead, so no byte is lost.
    """
    ws.__class__ = BufferedWebSocket
    ws._rbuf, ws._rpos = bytearray(), 0
    return ws


class RemoteServer:
    """A python-can-remote server over a virtual bus, serving in a background thread.

    Use :func:`start_remote_server`; :meth:`close` (or ``with``) stops it and drops clients.
    """

    def __init__(self, host: str, port: int, channel: str) -> None:
        # Every client costs the server two threads (socket -> bus, bus -> socket).  With
        # CPython's default 5 ms switch interval a thread woken by a frame can wait that long
        # for the interpreter while another one runs; hand it over within 0.5 ms instead
        # (process-wide; only ever lowered).
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        self.host = host
        self.channel = channel
        try:
            self._server = Server(host, port, interface='virtual', channel=channel,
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
