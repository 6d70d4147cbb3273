"""CAN bridge benchmark: decode throughput and frame-to-topic latency on the default bus.

The default bus is a python-can-remote server over a virtual bus on loopback.  Processes:
server (``road2track can serve``-equivalent), a sender that plays the 50 Hz vehicle bus, and
the bridge — in this process (throughput) or as the ROS node (latency, measured by a
``vehicle/state`` subscriber here).  Targets (shared/DESIGN.md): >= 10,000 frames/s decoded with
zero loss; frame-to-topic latency p99 < 5 ms.

    .venv/bin/python benchmarks/bench_can.py [--frames 40000] [--latency-s 10]
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import textwrap
import time

import numpy as np

SERVER = textwrap.dedent('''
    import sys
    from can_bridge_node.transport import start_remote_server
    s = start_remote_server(port=int(sys.argv[1]))
    print("ready", flush=True)
    s.serve_forever()
''')

BASELINE = textwrap.dedent('''
    import sys, time
    import numpy as np
    from can_bridge_node.transport import BusSettings, open_bus, close_bus
    bus = open_bus(BusSettings(interface='remote', remote_url=sys.argv[1]))
    print("ready", flush=True)
    lat, end = [], time.monotonic() + float(sys.argv[2])
    while time.monotonic() < end:
        m = bus.recv(0.1)
        if m is not None and m.arbitration_id == 0x300:
            lat.append(time.time() - m.timestamp)
    close_bus(bus)
    a = np.array(lat[5:]) * 1e3
    print(f"{np.percentile(a, 50):.3f} {np.percentile(a, 99):.3f} {a.max():.3f} {len(a)}")
''')

SENDER = textwrap.dedent('''
    import sys, time, can
    from can_bridge_node.codec import suite_codec
    from can_bridge_node.transport import BusSettings, open_bus, close_bus
    url, cycles, rate = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    C = suite_codec()
    names = ['VEH_Speed', 'VEH_Rates', 'VEH_Pose', 'VEH_Accel']
    ids = [C.message(n).frame_id for n in names]
    sig = [{'Speed': 3.0}, {'YawRate': 0.1}, {'PosX': 20.0, 'PosY': 30.0}, {'AccelX': 0.5}]
    # pre-encode one cycle per counter value: the sender must not be the bottleneck
    table = [[can.Message(arbitration_id=i, data=C.encode(n, s, counter=k), is_extended_id=False)
              for i, n, s in zip(ids, names, sig)] for k in range(16)]
    bus = open_bus(BusSettings(interface='remote', remote_url=url))
    time.sleep(0.5)
    print("go", flush=True)
    t0 = time.monotonic()
    for c in range(cycles):
        for m in table[c % 16]:
            bus.send(m)
        if rate > 0:
            delay = t0 + (c + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    time.sleep(0.5)
    close_bus(bus)
''')


def free_port() -> int:
    """Return a free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def start_server(port: int) -> subprocess.Popen:
    """Start the remote CAN server in its own process and wait until it listens."""
    p = subprocess.Popen([sys.executable, '-c', SERVER, str(port)], stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == 'ready'
    return p


def pure_decode_rate(n: int = 40000) -> float:
    """Frames/s of the decoder alone (DLC, CRC, ranges, counter, state assembly)."""
    from can_bridge_node.codec import suite_codec
    from can_bridge_node.decoder import BusDecoder
    from can_bridge_node.mapping import load_mapping

    c = suite_codec()
    dec = BusDecoder(load_mapping('mapping_road2track.yaml'))
    names = ['VEH_Speed', 'VEH_Rates', 'VEH_Pose', 'VEH_Accel']
    frames = [(c.message(nm).frame_id, c.encode(nm, {}, counter=k)) for k in range(16)
              for nm in names]
    t0 = time.perf_counter()
    for i in range(n):
        fid, data = frames[i % len(frames)]
        dec.feed(fid, data, i * 0.005, rx_time=i * 0.005)
    dt = time.perf_counter() - t0
    assert dec.counts['frames_accepted'] >= n - 4
    return n / dt


def throughput(url: str, frames: int) -> dict:
    """Blast ``frames`` vehicle frames through the server into the bridge core; count them."""
    from can_bridge_node.bridge import BridgeCore, BridgeSettings
    from can_bridge_node.transport import BusSettings

    cycles = frames // 4
    stamps: list[float] = []
    core = BridgeCore(BridgeSettings(bus=BusSettings(interface='remote', remote_url=url),
                                     bus_silence_s=5.0),
                      on_state=lambda s: stamps.append(time.monotonic()))
    core.start()
    try:
        time.sleep(0.5)
        snd = subprocess.Popen([sys.executable, '-c', SENDER, url, str(cycles), '0'],
                               stdout=subprocess.PIPE, text=True)
        assert snd.stdout.readline().strip() == 'go'
        end = time.monotonic() + 120
        while core.decoder.counts['frames_rx'] < frames and time.monotonic() < end:
            time.sleep(0.05)
        snd.wait(60)
        time.sleep(0.3)
    finally:
        core.close()
    c = core.decoder.counts
    span = stamps[-1] - stamps[0] if len(stamps) > 1 else float('nan')
    return {'sent': frames, 'received': c['frames_rx'], 'accepted': c['frames_accepted'],
            'states': c['states'], 'lost': c['frames_lost'],
            'rejected': sum(c[k] for k in c if k.endswith('_errors')),
            'frames_per_s': (len(stamps) - 1) * 4 / span if span > 0 else float('nan')}


def _cpu_s(pid: int) -> float:
    """CPU time (user + system) of process ``pid`` so far [s] (Linux /proc)."""
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def latency(url: str, seconds: float) -> dict:
    """Play the 50 Hz bus into the bridge node; measure frame stamp -> vehicle/state receipt."""
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy

    from road2track_interfaces.msg import VehicleState
    from road2track_ros import names, qos
    from road2track_ros.stamps import from_stamp

    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    exe = os.path.join(os.path.dirname(sys.executable), 'can_bridge_node')
    bridge = subprocess.Popen([exe, '--ros-args', '-p', f'bus.remote_url:={url}',
                               '-p', 'publish.frames:=true'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_can_latency')
    lat: list[float] = []
    inside: dict[str, str] = {}

    def on_state(m: VehicleState) -> None:
        lat.append(time.time() - from_stamp(m.header.stamp))

    def on_diag(arr: DiagnosticArray) -> None:
        for st in arr.status:
            if st.name == 'can_bridge: vehicle state':
                inside.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(VehicleState, names.VEHICLE_STATE, on_state, qos.STREAM)
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag, qos.STATUS)
    cycles = int(seconds * 50)
    try:
        snd = None
        warm = time.monotonic() + 20
        while time.monotonic() < warm and node.count_publishers(names.VEHICLE_STATE) == 0:
            rclpy.spin_once(node, timeout_sec=0.1)
        t_end = time.monotonic() + 3
        while time.monotonic() < t_end:                       # let discovery settle
            rclpy.spin_once(node, timeout_sec=0.05)
        base = subprocess.Popen([sys.executable, '-c', BASELINE, url, str(seconds + 4)],
                                stdout=subprocess.PIPE, text=True)
        assert base.stdout.readline().strip() == 'ready'
        snd = subprocess.Popen([sys.executable, '-c', SENDER, url, str(cycles), '50'],
                               stdout=subprocess.PIPE, text=True)
        assert snd.stdout.readline().strip() == 'go'
        cpu0, wall0 = _cpu_s(bridge.pid), time.monotonic()
        end = time.monotonic() + seconds + 10
        while snd.poll() is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        for _ in range(150):
            rclpy.spin_once(node, timeout_sec=0.01)
        cpu = (_cpu_s(bridge.pid) - cpu0) / (time.monotonic() - wall0)
        b50, b99, bmax, _ = (float(x) for x in base.communicate(timeout=30)[0].split())
    finally:
        if snd is not None and snd.poll() is None:
            snd.kill()
        bridge.terminate()
        bridge.wait(10)
        node.destroy_node()
        rclpy.try_shutdown()
    a = np.array(lat[5:]) * 1e3                               # skip the counter resync
    return {'states': len(lat), 'expected': cycles - 1, 'p50_ms': float(np.percentile(a, 50)),
            'p99_ms': float(np.percentile(a, 99)), 'max_ms': float(a.max()),
            'raw_p50_ms': b50, 'raw_p99_ms': b99, 'raw_max_ms': bmax,
            'cpu_percent': 100 * cpu,
            'in_p50_ms': inside.get('latency_p50_ms', 'nan'),
            'in_p99_ms': inside.get('latency_p99_ms', 'nan')}


def main() -> int:
    """Run both measurements and print the numbers against the targets."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--frames', type=int, default=40000, help='frames for the throughput run')
    ap.add_argument('--latency-s', type=float, default=10.0, help='seconds of 50 Hz bus')
    args = ap.parse_args()
    print(f'decoder alone: {pure_decode_rate():,.0f} frames/s')
    port = free_port()
    srv = start_server(port)
    url = f'ws://127.0.0.1:{port}/'
    try:
        t = throughput(url, args.frames)
        ok = t['received'] == t['sent'] and t['lost'] == 0 and t['rejected'] == 0
        print(f'throughput (remote bus, bridge core): {t["frames_per_s"]:,.0f} frames/s, '
              f'{t["received"]}/{t["sent"]} received, {t["lost"]} lost, {t["rejected"]} rejected'
              f', {t["states"]} states  [target >= 10,000 frames/s, zero loss: '
              f'{"MET" if ok and t["frames_per_s"] >= 10000 else "NOT MET"}]')
        lt = latency(url, args.latency_s)
        print(f'frame-to-topic latency (remote bus -> can_bridge_node -> vehicle/state): '
              f'p50 {lt["p50_ms"]:.2f} ms, p99 {lt["p99_ms"]:.2f} ms, max {lt["max_ms"]:.2f} ms '
              f'over {lt["states"]}/{lt["expected"]} states  [target p99 < 5 ms: '
              f'{"MET" if lt["p99_ms"] < 5 else "NOT MET"}]')
        print(f'  bridge node CPU at the 50 Hz bus (4 frames/cycle, can/rx + can/tx published): '
              f'{lt["cpu_percent"]:.0f} % of one core')
        print(f'  inside the bridge (frame stamp -> published, from its /diagnostics): p50 '
              f'{lt["in_p50_ms"]} ms, p99 {lt["in_p99_ms"]} ms')
        print(f'  for comparison, a bare python-can client on the same bus (no decode, no ROS): '
              f'p50 {lt["raw_p50_ms"]:.2f} ms, p99 {lt["raw_p99_ms"]:.2f} ms, max '
              f'{lt["raw_max_ms"]:.2f} ms')
        print(f'  (machine load average now: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)')
    finally:
        srv.terminate()
        srv.wait(10)
    return 0


if __name__ == '__main__':
    sys.exit(main())
