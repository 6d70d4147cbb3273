"""A Foxglove WebSocket client for the tests (``websockets``), and a protobuf reader.

The client speaks the Foxglove WebSocket protocol as the Foxglove app does (it offers both
subprotocol names, :data:`SUBPROTOCOLS`): it reads ``serverInfo`` and ``advertise``,
subscribes, and collects the binary ``messageData`` frames (opcode 1: subscription id u32,
log time u64, payload).

:func:`proto_fields` reads protobuf wire format (enough for ``foxglove.SceneUpdate``), so the
tests check the scene's geometry without a protobuf dependency; its field numbers are those of
the Foxglove schemas and are checked against the sdk's own encoder in test_foxglove.py.
"""

from __future__ import annotations

import json
import re
import select
import struct
import subprocess
import time

from websockets.sync.client import connect

#: What the Foxglove app offers; foxglove-sdk 0.30 accepts the first (the older name: HTTP 400).
SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']


def wait_for_port(proc: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, str]:
    """Return the port ``road2track foxglove`` printed, and what it printed."""
    out, deadline = '', time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            out += proc.stdout.readline()
            m = re.search(r'ws://[\d.]+:(\d+)', out)
            if m:
                return int(m.group(1)), out
    raise AssertionError(f'road2track foxglove printed no address (exit {proc.poll()}):\n{out}')


class Client:
    """A synchronous Foxglove WebSocket client."""

    def __init__(self, port: int) -> None:
        self._connection = connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS,
                                   open_timeout=15, max_size=None)
        self.ws = self._connection.__enter__()
        self.info = json.loads(self.ws.recv(timeout=15))
        self.channels: dict[str, dict] = {}
        self.statuses: list[dict] = []
        self.other: list[dict] = []
        self.messages: dict[str, list[bytes]] = {}
        self._subs: dict[int, str] = {}

    def close(self) -> None:
        """Close the connection."""
        self._connection.__exit__(None, None, None)

    def pump(self, seconds: float) -> None:
        """Read whatever arrives for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            self._take(frame)

    def _take(self, frame: bytes | str) -> None:
        if isinstance(frame, bytes):
            if frame[0] == 1:
                sub, = struct.unpack_from('<I', frame, 1)
                self.messages.setdefault(self._subs.get(sub, '?'), []).append(frame[13:])
            return
        msg = json.loads(frame)
        if msg.get('op') == 'advertise':
            self.channels.update({c['topic']: c for c in msg['channels']})
        elif msg.get('op') == 'status':
            self.statuses.append(msg)
        else:
            self.other.append(msg)

    def wait_channels(self, topics: set[str], timeout_s: float = 30.0) -> None:
        """Read until every topic in ``topics`` is advertised."""
        end = time.monotonic() + timeout_s
        while not topics <= set(self.channels) and time.monotonic() < end:
            self.pump(0.2)
        missing = topics - set(self.channels)
        assert not missing, f'not advertised: {sorted(missing)}; got {sorted(self.channels)}'

    def subscribe(self, topics: list[str]) -> None:
        """Subscribe to ``topics`` (advertised already)."""
        subs = []
        for topic in topics:
            sub = len(self._subs) + 1
            self._subs[sub] = topic
            subs.append({'id': sub, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def send(self, message: dict | bytes) -> None:
        """Send a JSON operation or a binary frame."""
        self.ws.send(message if isinstance(message, bytes) else json.dumps(message))


def _varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        b = data[i]
        value |= (b & 0x7F) << shift
        i += 1
        if not b & 0x80:
            return value, i
        shift += 7


def proto_fields(data: bytes) -> dict[int, list]:
    """Return ``{field number: [values]}`` of one protobuf message (bytes for nested ones)."""
    out: dict[int, list] = {}
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(data, i)
        elif wire == 1:
            value, = struct.unpack_from('<d', data, i)
            i += 8
        elif wire == 2:
            n, i = _varint(data, i)
            value, i = data[i:i + n], i + n
        elif wire == 5:
            value, = struct.unpack_from('<f', data, i)
            i += 4
        else:
            raise ValueError(f'protobuf wire type {wire} at byte {i}')
        out.setdefault(field, []).append(value)
    return out


def _xyz(data: bytes) -> tuple[float, float, float]:
    f = proto_fields(data)
    return tuple(f.get(k, [0.0])[0] for k in (1, 2, 3))


def scene_entities(update: bytes) -> dict[str, dict]:
    """Return the entities of a ``foxglove.SceneUpdate``: id -> frame, lines, cube position.

    Field numbers (foxglove schemas): SceneUpdate.entities 2; SceneEntity.frame_id 2, id 3,
    cubes 8, lines 11; LinePrimitive.type 1, points 5; CubePrimitive.pose 1; Pose.position 1;
    Point3 / Vector3 x 1, y 2, z 3.
    """
    out = {}
    for raw in proto_fields(update).get(2, []):
        e = proto_fields(raw)
        lines = []
        for line in e.get(11, []):
            lf = proto_fields(line)
            lines.append({'type': lf.get(1, [0])[0],
                          'points': [_xyz(p)[:2] for p in lf.get(5, [])]})
        cubes = [_xyz(proto_fields(proto_fields(c)[1][0])[1][0]) for c in e.get(8, [])]
        out[e[3][0].decode()] = {'frame_id': e.get(2, [b''])[0].decode(), 'lines': lines,
                                 'cubes': cubes}
    return out
