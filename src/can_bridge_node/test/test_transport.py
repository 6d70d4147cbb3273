"""Transport: backends and the remote server (the bridge across a vanished server, driving the
simulated vehicle: ``test/integration/test_bridge_reconnect.py``)."""

import time

import can
import pytest

from road2track_core.can.errors import CanConfigError, TransportError
from road2track_core.can.transport import (
    BACKENDS,
    BusSettings,
    close_bus,
    open_bus,
    start_remote_server,
)
from road2track_core.testing import wait_until


def test_backend_registry_and_setting_errors():
    assert set(BACKENDS) == {'socketcan', 'virtual', 'remote'}
    with pytest.raises(CanConfigError, match='bus.interface'):
        BusSettings(interface='pcan')
    with pytest.raises(CanConfigError, match='remote_url'):
        BusSettings(interface='remote', remote_url='127.0.0.1:1')
    with pytest.raises(TransportError, match='road2track can serve'):
        open_bus(BusSettings(interface='remote', remote_url='ws://127.0.0.1:9/'))


@pytest.mark.parametrize('interface', ['virtual', 'remote'])
def test_frames_cross_each_backend(interface):
    srv = start_remote_server(port=0) if interface == 'remote' else None
    s = BusSettings(interface=interface, channel=f'tr-{interface}',
                    remote_url=srv.url if srv else 'ws://127.0.0.1:1/')
    a, b = open_bus(s), open_bus(s)
    try:
        time.sleep(0.1)
        a.send(can.Message(arbitration_id=0x123, data=b'\x01\x02', is_extended_id=False))
        m = b.recv(2.0)
        assert m is not None and m.arbitration_id == 0x123 and bytes(m.data) == b'\x01\x02'
        assert abs(m.timestamp - time.time()) < 1.0           # bus time, epoch seconds
    finally:
        close_bus(a)
        close_bus(b)
        close_bus(b)                                          # safe twice
        if srv:
            srv.close()


def _json_client(url):
    """A client speaking python-can-remote's JSON protocol only (as its web page does)."""
    from can_remote.client import RemoteClientProtocol
    from can_remote.websocket import WebSocket

    ws = WebSocket(url, ['can.json.v1'])
    assert ws.protocol == 'can.json.v1'
    return RemoteClientProtocol({}, ws)


def test_server_relays_between_binary_and_json_clients_in_order_without_echo():
    """Every frame reaches every other client once, in order, stamped by the server."""
    with start_remote_server(port=0) as srv:
        s = BusSettings(interface='remote', remote_url=srv.url)
        a, b = open_bus(s), open_bus(s)
        j = _json_client(srv.url)
        try:
            assert wait_until(lambda: srv.clients == 3, 3)
            sent = [can.Message(arbitration_id=0x100 + i, data=bytes([i % 256] * (i % 9)),
                                is_extended_id=i % 2 == 1, timestamp=1.0) for i in range(300)]
            t0 = time.time()
            for m in sent:
                a.send(m)
            got_b = [b.recv(2.0) for _ in sent]
            got_j = []
            while len(got_j) < len(sent):
                ev = j.recv(2.0)
                assert ev is not None, f'json client got {len(got_j)} of {len(sent)}'
                if isinstance(ev, can.Message):
                    got_j.append(ev)
            for got in (got_b, got_j):
                assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == \
                    [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in sent]
                assert all(t0 - 0.01 <= m.timestamp <= time.time() for m in got)  # server time
            assert a.recv(0.3) is None                         # no echo to the sender
            # the other way round: a JSON client's frame reaches the binary clients
            j.send_msg(can.Message(arbitration_id=0x7FF, data=b'\xAA\x55',
                                   is_extended_id=False))
            for bus in (a, b):
                m = bus.recv(2.0)
                assert m is not None and m.arbitration_id == 0x7FF and bytes(m.data) == b'\xAA\x55'
        finally:
            close_bus(a)
            close_bus(b)
            j.close()


def test_server_keeps_a_senders_recent_time_stamp_and_stamps_the_rest():
    """A frame with its own recent stamp keeps it (the simulated vehicle's catch-up steps);
    none (0), an old one (a replay) or one ahead of the server's clock gets the relay time."""
    with start_remote_server(port=0) as srv:
        s = BusSettings(interface='remote', remote_url=srv.url)
        a, b = open_bus(s), open_bus(s)
        try:
            assert wait_until(lambda: srv.clients == 2, 3)
            now = time.time()
            stamps = {0x10: now - 0.8, 0x11: 0.0, 0x12: now - 3600.0, 0x13: now + 60.0}
            for fid, ts in stamps.items():
                a.send(can.Message(arbitration_id=fid, data=b'\x01', is_extended_id=False,
                                   timestamp=ts))
            got = {m.arbitration_id: m.timestamp for m in (b.recv(2.0) for _ in stamps)}
            assert got[0x10] == pytest.approx(now - 0.8, abs=1e-6)
            for fid in (0x11, 0x12, 0x13):
                assert now <= got[fid] <= time.time(), (hex(fid), got[fid] - now)
        finally:
            close_bus(a)
            close_bus(b)


def test_buffered_websocket_reads_frames_split_and_batched_across_recv_calls():
    """Frames arriving in pieces, or many in one read, come out whole and in order."""
    import socket
    import threading

    from can_remote.websocket import WebSocket

    from road2track_core.can.remote import buffered, ws_frame

    x, y = socket.socketpair()
    try:
        ws = buffered(WebSocket(None, 'can.binary+json.v1', sock=y))
        payloads = [bytes(i % 251 for i in range(n)) for n in (1, 8, 64, 125, 126, 300, 70000)]
        wire = b''.join(ws_frame(2, p, masked=True) for p in payloads)
        x.sendall(wire[:3])                                   # a header cut in two
        assert ws.wait(1.0)
        t = threading.Thread(target=lambda: [x.sendall(wire[i:i + 7])
                                             for i in range(3, len(wire), 7)])
        t.start()
        assert [bytes(ws.read()) for _ in payloads] == payloads
        t.join()
        assert not ws.wait(0.05)                              # nothing left over
        ws.send(bytearray(b'\x01\x02'))                       # a server's frame: not masked
        assert x.recv(16) == b'\x82\x02\x01\x02'
    finally:
        x.close()
        y.close()


def test_server_hands_the_interpreter_over_quickly():
    import sys

    before = sys.getswitchinterval()
    try:
        sys.setswitchinterval(0.005)                          # CPython's default
        with start_remote_server(port=0):
            assert sys.getswitchinterval() <= 0.0005
        sys.setswitchinterval(0.0001)
        with start_remote_server(port=0):
            assert sys.getswitchinterval() < 0.0002               # never raised
    finally:
        sys.setswitchinterval(before)


def test_server_drops_vanished_clients():
    with start_remote_server(port=0) as srv:
        a = open_bus(BusSettings(interface='remote', remote_url=srv.url))
        assert wait_until(lambda: srv.clients == 1, 2)
        a.socket.close()                                      # the client process died
        assert wait_until(lambda: srv.clients == 0, 3)
        close_bus(a)


def test_road2track_can_serve_serves_until_terminated():
    import os
    import signal
    import socket
    import subprocess
    import sys

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    exe = os.path.join(os.path.dirname(sys.executable), 'road2track')
    p = subprocess.Popen([exe, 'can', 'serve', '--port', str(port)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert f'ws://127.0.0.1:{port}/' in p.stdout.readline()
        s = BusSettings(interface='remote', remote_url=f'ws://127.0.0.1:{port}/')
        a, b = open_bus(s), open_bus(s)
        time.sleep(0.2)
        a.send(can.Message(arbitration_id=0x42, data=b'\x07', is_extended_id=False))
        assert b.recv(3.0).arbitration_id == 0x42
        close_bus(a)
        close_bus(b)
        # the port is taken now: a second server says so and exits 2
        r = subprocess.run([exe, 'can', 'serve', '--port', str(port)], capture_output=True,
                           text=True, timeout=30)
        assert r.returncode == 2 and 'cannot serve' in r.stderr
    finally:
        p.send_signal(signal.SIGINT)
        assert p.wait(10) == 0


@pytest.mark.ros
@pytest.mark.parametrize('args, message', [
    (['-p', 'bus.interface:=pcan'], 'bus.interface: expected one of'),
    (['-p', 'plan.expected_sha256:=abc'], 'expected 64 hex digits'),
    (['-p', 'mapping.file:=/nonexistent.yaml'], 'no such file'),
    (['-p', 'plan.expected_file:=/nonexistent.mcap'], 'plan.expected_file'),
])
def test_bridge_node_config_errors_exit_2_with_the_reason(args, message):
    import os
    import subprocess
    import sys

    exe = os.path.join(os.path.dirname(sys.executable), 'can_bridge_node')
    r = subprocess.run([exe, '--ros-args', *args], capture_output=True, text=True, timeout=60,
                       env=os.environ)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr
