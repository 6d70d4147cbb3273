"""CAN bridge benchmark: decode throughput and frame-to-topic latency on the default bus.

The default bus is a python-can-remote server over a virtual bus on loopback (``--interface
socketcan --channel vcan0`` measures an existing SocketCAN interface instead).  Processes:
server (``road2track can serve``-equivalent), a sender that plays the 50 Hz vehicle bus, and
the bridge — in this process (throughput) or as the ROS node (latency, measured by a
``vehicle/state`` subscriber here).  Targets (docs/DESIGN.md): >= 10,000 frames/s decoded with
zero loss; frame-to-topic latency p99 < 5 ms.

Each latency run also runs a bare python-can client on the same bus (the transport alone) and
an idle probe process that wakes every millisecond (the machine alone: how late the operating
system, or on a virtual machine the host, lets a waiting process run).  The late states that
coincide with a probe stall are counted: an explanation printed next to the verdict, which is
the p99 of every state.  The bridge's own cost is stated against the bare client measured in the
same run: ``bridge-added p99 = p99(bridge) - p99(bare)`` (target <= 1 ms), which a noisy machine
cannot hide the way it can hide an absolute p99.

Decode throughput is also measured for production DBCs (opendbc's Toyota, Honda, Hyundai/Kia
CAN FD, VW MQB with their bundled mappings and checksums; target >= 10,000 frames/s each).

    .venv/bin/python benchmarks/bench_can.py [--frames 40000] [--latency-s 10] [--runs 3]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import textwrap
import time

import numpy as np

SERVER = textwrap.dedent('''
    import sys
    from road2track_core.can.transport import start_remote_server
    s = start_remote_server(port=int(sys.argv[1]))
    print("ready", flush=True)
    s.serve_forever()
''')

BASELINE = textwrap.dedent('''
    import json, sys, time
    import numpy as np
    from road2track_core.can.transport import BusSettings, open_bus, close_bus
    bus = open_bus(BusSettings(**json.loads(sys.argv[1])))
    print("ready", flush=True)
    # listen for as long as the sender plays (argv[2] s from its first frame), at most 60 s
    lat, end = [], time.monotonic() + 60
    while time.monotonic() < end:
        m = bus.recv(0.1)
        if m is not None and m.arbitration_id == 0x300:
            if not lat:
                end = min(end, time.monotonic() + float(sys.argv[2]))
            lat.append(time.time() - m.timestamp)
    close_bus(bus)
    a = np.array(lat[5:]) * 1e3
    if a.size:
        print(f"{np.percentile(a, 50):.3f} {np.percentile(a, 99):.3f} {a.max():.3f} {len(a)}")
    else:
        print("nan nan nan 0")
''')

PROBE = textwrap.dedent('''
    # A process with no work that wakes every millisecond: how late it wakes is the machine's
    # own scheduling latency (on a virtual machine, also the host taking the CPU away).
    import json, sys, time
    end, late = time.time() + float(sys.argv[1]), []
    print("ready", flush=True)
    while True:
        t0 = time.time()
        time.sleep(0.001)
        t1 = time.time()
        if t1 - t0 > 0.003:                    # woken more than 2 ms late
            late.append((t0 + 0.001, t1))
        if t1 > end:
            break
    print(json.dumps(late))
''')

SENDER = textwrap.dedent('''
    import json, sys, time, can
    from road2track_core.can.codec import suite_codec
    from road2track_core.can.transport import BusSettings, open_bus, close_bus, ws_frame
    from can_remote.protocol import BINARY_MSG_STRUCT
    bus, cycles, rate = json.loads(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    C = suite_codec()
    names = ['VEH_Speed', 'VEH_Rates', 'VEH_Pose', 'VEH_Accel']
    ids = [C.message(n).frame_id for n in names]
    sig = [{'Speed': 3.0}, {'YawRate': 0.1}, {'PosX': 20.0, 'PosY': 30.0}, {'AccelX': 0.5}]
    # pre-encode one cycle per counter value: the sender must not be the bottleneck
    table = [[can.Message(arbitration_id=i, data=C.encode(n, s, counter=k), is_extended_id=False)
              for i, n, s in zip(ids, names, sig)] for k in range(16)]
    remote = bus['interface'] == 'remote'
    bus = open_bus(BusSettings(**bus))
    if remote:
        # the remote protocol's binary frames, built once (the server stamps each frame when it
        # relays it) and written a cycle at a time, as a CAN controller puts them on the bus
        wire = [b''.join(ws_frame(2, bytes([1]) + BINARY_MSG_STRUCT.pack(0.0, m.arbitration_id,
                                                                         m.dlc, 0) + m.data,
                                  masked=True) for m in cycle) for cycle in table]
        sock = bus.remote_protocol._ws.socket
    time.sleep(0.5)
    print("go", flush=True)
    t0 = time.monotonic()
    for c in range(cycles):
        if remote:
            sock.sendall(wire[c % 16])
        else:
            for m in table[c % 16]:
                bus.send(m, timeout=1.0)    # SocketCAN: wait for room in the queue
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


def pure_decode_rate(n: int = 40000) -> tuple[float, float]:
    """Frames/s of the decoder alone (DLC, CRC, ranges, counter, state assembly).

    :returns: (frames per CPU-second of the decoder, of a bare cantools decode of the same
        frames: ``Message.decode`` per frame and nothing else, the machine's yardstick).
    """
    from can_bridge_node.decoder import BusDecoder
    from can_bridge_node.mapping import load_mapping
    from road2track_core.can.codec import suite_codec

    c = suite_codec()
    dec = BusDecoder(load_mapping('mapping_road2track.yaml'))
    names = ['VEH_Speed', 'VEH_Rates', 'VEH_Pose', 'VEH_Accel']
    frames = [(c.message(nm).frame_id, c.encode(nm, {}, counter=k)) for k in range(16)
              for nm in names]
    t0 = time.process_time()
    for i in range(n):
        fid, data = frames[i % len(frames)]
        dec.feed(fid, data, i * 0.005, rx_time=i * 0.005)
    dt = time.process_time() - t0
    assert dec.counts['frames_accepted'] >= n - 4
    db = {m.frame_id: m for m in c.db.messages}
    t0 = time.process_time()
    for i in range(n):
        fid, data = frames[i % len(frames)]
        db[fid].decode(data)
    return n / dt, n / (time.process_time() - t0)


def foreign_decode_rates(seconds: float = 40.0) -> dict[str, tuple[float, int, int]]:
    """Frames per CPU-second of the decoder alone on each production car's bus (:mod:`real_cars`).

    :returns: make -> (frames/s, frames, states).
    """
    from can_bridge_node.decoder import BusDecoder
    from can_bridge_node.mapping import load_mapping
    from can_bridge_node.real_cars import CARS, car_frames

    out = {}
    for make, car in CARS.items():
        frames = [(f.arbitration_id, bytes(f.data), f.timestamp, f.is_extended_id)
                  for f in car_frames(make, seconds=seconds).frames]
        dec = BusDecoder(load_mapping(car.mapping))
        t0 = time.process_time()
        for fid, data, stamp, ext in frames:
            dec.feed(fid, data, stamp, rx_time=stamp, is_extended=ext)
        dt = time.process_time() - t0
        c = dec.counts
        bad = sum(c[k] for k in c if k.endswith('_errors'))
        if bad:
            raise SystemExit(f'bench_can: {make}: {bad} frames rejected ({dec.last_error})')
        out[make] = (len(frames) / dt, len(frames), c['states'])
    return out


def throughput(bus: dict, frames: int) -> dict:
    """Blast ``frames`` vehicle frames through the server into the bridge core; count them.

    Besides the wall-clock rate (which the machine's other load limits) the bridge's capacity:
    frames per CPU-second its receive thread spent on them (Linux ``/proc``).
    """
    from can_bridge_node.bridge import BridgeCore, BridgeSettings
    from road2track_core.can.transport import BusSettings

    cycles = frames // 4
    stamps: list[float] = []
    core = BridgeCore(BridgeSettings(bus=BusSettings(**bus),
                                     bus_silence_s=5.0),
                      on_state=lambda s: stamps.append(time.monotonic()))
    core.start()
    try:
        time.sleep(0.5)
        tid = core._thread.native_id
        snd = subprocess.Popen([sys.executable, '-c', SENDER, json.dumps(bus), str(cycles), '0'],
                               stdout=subprocess.PIPE, text=True)
        assert snd.stdout.readline().strip() == 'go'
        cpu0 = _cpu_s(os.getpid(), tid)
        end = time.monotonic() + 120
        while core.decoder.counts['frames_rx'] < frames and time.monotonic() < end:
            time.sleep(0.05)
        cpu = _cpu_s(os.getpid(), tid) - cpu0
        snd.wait(60)
        time.sleep(0.3)
    finally:
        core.close()
    c = core.decoder.counts
    span = stamps[-1] - stamps[0] if len(stamps) > 1 else float('nan')
    return {'sent': frames, 'received': c['frames_rx'], 'accepted': c['frames_accepted'],
            'states': c['states'], 'lost': c['frames_lost'],
            'rejected': sum(c[k] for k in c if k.endswith('_errors')),
            'frames_per_s': (len(stamps) - 1) * 4 / span if span > 0 else float('nan'),
            'frames_per_cpu_s': c['frames_rx'] / cpu if cpu > 0 else float('nan'),
            'load': os.getloadavg()[0]}


def _cpu_s(pid: int, tid: int | None = None) -> float:
    """CPU time (user + system) of process ``pid`` (or its thread ``tid``) so far [s]."""
    path = f'/proc/{pid}/stat' if tid is None else f'/proc/{pid}/task/{tid}/stat'
    fields = open(path).read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def realtime(priority: int, pid: int = 0) -> None:
    """Run every thread of process ``pid`` (0: this one) under SCHED_FIFO ``priority``.

    Threads created afterwards inherit it.  For ``--rt-priority``: the whole chain (server,
    sender, bare client, bridge node, the subscriber here) alike, so the machine's other load
    takes no part in the comparison.
    """
    if priority <= 0:
        return
    param = os.sched_param(priority)
    tasks = os.listdir(f'/proc/{pid or os.getpid()}/task')
    for tid in tasks:
        os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)


def latency(bus: dict, seconds: float, rt_priority: int = 0) -> dict:
    """Play the 50 Hz bus into the bridge node; measure frame stamp -> vehicle/state receipt.

    :param rt_priority: > 0: the bridge, the bare client, the sender and this subscriber run
        under SCHED_FIFO at this priority (the idle probe does not: it shows the machine).
    """
    rt = {'preexec_fn': lambda: realtime(rt_priority)} if rt_priority > 0 else {}
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy

    from road2track_interfaces.msg import VehicleState
    from road2track_ros import names, qos
    from road2track_ros.stamps import from_stamp

    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    params = [a for k, v in bus.items() for a in ('-p', f'bus.{k}:={v}')]
    bridge = subprocess.Popen([sys.executable, '-m', 'can_bridge_node.node', '--ros-args',
                               *params,
                               '-p', 'publish.frames:=true'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **rt)
    from rclpy.executors import SingleThreadedExecutor

    realtime(rt_priority)
    rclpy.init()
    node = rclpy.create_node('bench_can_latency')
    # one executor for the whole run: rclpy.spin_once(node) adds and removes the node (and
    # rebuilds its wait set) on every call, which would be counted as the bridge's latency
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    seen: list[tuple[float, float]] = []      # (frame stamp, received here), time.time()
    inside: dict[str, str] = {}

    def on_state(m: VehicleState) -> None:
        seen.append((from_stamp(m.header.stamp), time.time()))

    def on_diag(arr: DiagnosticArray) -> None:
        for st in arr.status:
            if st.name == 'can_bridge: vehicle state':
                inside.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(VehicleState, names.VEHICLE_STATE, on_state, qos.STREAM)
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag, qos.STATUS)
    cycles = int(seconds * 50)
    snd = base = probe = None
    try:
        warm = time.monotonic() + 20
        while time.monotonic() < warm and node.count_publishers(names.VEHICLE_STATE) == 0:
            ex.spin_once(timeout_sec=0.1)
        t_end = time.monotonic() + 3
        while time.monotonic() < t_end:                       # let discovery settle
            ex.spin_once(timeout_sec=0.05)
        base = subprocess.Popen([sys.executable, '-c', BASELINE, json.dumps(bus),
                                 str(seconds + 1)],
                                stdout=subprocess.PIPE, text=True, **rt)
        assert base.stdout.readline().strip() == 'ready'
        probe = subprocess.Popen([sys.executable, '-c', PROBE, str(seconds + 3)],
                                 stdout=subprocess.PIPE, text=True)
        assert probe.stdout.readline().strip() == 'ready'
        snd = subprocess.Popen([sys.executable, '-c', SENDER, json.dumps(bus), str(cycles),
                                '50'],
                               stdout=subprocess.PIPE, text=True)
        assert snd.stdout.readline().strip() == 'go'
        cpu0, wall0 = _cpu_s(bridge.pid), time.monotonic()
        end = time.monotonic() + seconds + 10
        while snd.poll() is None and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        for _ in range(150):
            ex.spin_once(timeout_sec=0.01)
        cpu = (_cpu_s(bridge.pid) - cpu0) / (time.monotonic() - wall0)
        b50, b99, bmax, _ = (float(x) for x in base.communicate(timeout=30)[0].split())
        stalls = np.array(json.loads(probe.communicate(timeout=30)[0]) or np.zeros((0, 2)))
    finally:
        for p in (snd, base, probe):
            if p is not None and p.poll() is None:
                p.kill()
        bridge.terminate()
        bridge.wait(10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    if len(seen) < 10:
        raise SystemExit(f'bench_can: the bridge node published {len(seen)} vehicle states in '
                         f'{seconds:g} s of bus (expected {cycles - 1}); is {bus} reachable?')
    sv = np.array(seen[5:])                                   # skip the counter resync
    a = (sv[:, 1] - sv[:, 0]) * 1e3
    # attribution only (not the verdict): the late states whose way from the bus to this
    # subscriber overlaps a moment the idle probe process was itself woken > 2 ms late
    t0, t1 = sv[:, 0], sv[:, 1]
    in_stall = ((stalls[:, 0][None, :] < t1[:, None]) & (stalls[:, 1][None, :] > t0[:, None])
                ).any(axis=1) if len(stalls) else np.zeros(len(sv), bool)
    late = a > 5.0
    o = a[~in_stall]
    w = (stalls[:, 1] - stalls[:, 0]) * 1e3 if len(stalls) else np.zeros(1)
    return {'states': len(seen), 'expected': cycles - 1, 'p50_ms': float(np.percentile(a, 50)),
            'p99_ms': float(np.percentile(a, 99)), 'max_ms': float(a.max()),
            'late': int(late.sum()), 'late_in_stall': int((late & in_stall).sum()),
            'outside_p99_ms': float(np.percentile(o, 99)) if o.size else float('nan'),
            'outside_n': int(o.size),
            'stalls_5ms': int((w > 5).sum()), 'stall_max_ms': float(w.max()),
            'stall_lost_ms': float(w.sum()) if len(stalls) else 0.0,
            'raw_p50_ms': b50, 'raw_p99_ms': b99, 'raw_max_ms': bmax,
            'cpu_percent': 100 * cpu,
            'in_p50_ms': inside.get('latency_p50_ms', 'nan'),
            'in_p99_ms': inside.get('latency_p99_ms', 'nan'),
            'own_p50_ms': inside.get('processing_p50_ms', 'nan'),
            'own_p99_ms': inside.get('processing_p99_ms', 'nan')}


def main() -> int:
    """Run both measurements and print the numbers against the targets."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--frames', type=int, default=40000, help='frames for the throughput run')
    ap.add_argument('--latency-s', type=float, default=10.0, help='seconds of 50 Hz bus')
    ap.add_argument('--runs', type=int, default=3, help='latency runs (each its own bridge)')
    ap.add_argument('--interface', choices=['remote', 'socketcan'], default='remote',
                    help='remote: a python-can-remote server started here (the default bus); '
                         'socketcan: an existing interface, e.g. vcan0 or can0 on a bench')
    ap.add_argument('--channel', default='vcan0', help='SocketCAN channel (--interface socketcan)')
    ap.add_argument('--rt-priority', type=int, default=0,
                    help='latency runs: the server, sender, bare client, bridge node and '
                         'subscriber under SCHED_FIFO at this priority (needs root or '
                         'CAP_SYS_NICE; 0: off), so other load on the machine takes no part')
    args = ap.parse_args()
    suite, bare = pure_decode_rate()
    print(f'decoder alone, suite DBC: {suite:,.0f} frames/s per CPU-second; a bare cantools '
          f'decode of the same frames (no check, no state) {bare:,.0f}: the decoder is '
          f'{suite / bare:.2f} x a bare cantools decode  [target >= 10,000 frames/s: '
          f'{"MET" if suite >= 10000 else "NOT MET"}]')
    for make, (rate, n, states) in foreign_decode_rates().items():
        print(f'decoder alone, {make} (opendbc DBC, bundled mapping, checksums): {rate:,.0f} '
              f'frames/s over {n} frames -> {states} states ({rate / suite:.2f} x the suite '
              f'DBC in this run)  [target >= 10,000 frames/s: '
              f'{"MET" if rate >= 10000 else "NOT MET"}]')
    srv = None
    if args.interface == 'remote':
        port = free_port()
        srv = start_server(port)
        bus = {'interface': 'remote', 'remote_url': f'ws://127.0.0.1:{port}/'}
        where = 'remote bus'
    else:
        bus = {'interface': 'socketcan', 'channel': args.channel}
        where = f'socketcan {args.channel}'
    try:
        t = throughput(bus, args.frames)
        ok = t['received'] == t['sent'] and t['lost'] == 0 and t['rejected'] == 0
        print(f'throughput ({where}, bridge core): {t["frames_per_s"]:,.0f} frames/s wall '
              f'clock (load average {t["load"]:.1f} on {os.cpu_count()} CPUs), '
              f'{t["received"]}/{t["sent"]} received, {t["lost"]} lost, {t["rejected"]} rejected'
              f', {t["states"]} states  [target >= 10,000 frames/s, zero loss: '
              f'{"MET" if ok and t["frames_per_s"] >= 10000 else "NOT MET"}]')
        print(f'  the bridge\'s capacity: {t["frames_per_cpu_s"]:,.0f} frames per CPU-second of '
              f'its receive thread (transport, decode, supervision), the rate one free core '
              f'would carry  [>= 10,000 frames/s, zero loss: '
              f'{"MET" if ok and t["frames_per_cpu_s"] >= 10000 else "NOT MET"}]')
        p99s, added = [], []
        if args.rt_priority > 0 and srv is not None:
            realtime(args.rt_priority, srv.pid)
            print(f'latency runs under SCHED_FIFO priority {args.rt_priority} (server, sender, '
                  f'bare client, bridge node, subscriber)')
        for run in range(1, args.runs + 1):
            lt = latency(bus, args.latency_s, args.rt_priority)
            p99s.append(lt['p99_ms'])
            added.append(lt['p99_ms'] - lt['raw_p99_ms'])
            print(f'frame-to-topic latency, run {run}/{args.runs} ({where} -> can_bridge_node '
                  f'-> vehicle/state): p50 {lt["p50_ms"]:.2f} ms, p99 {lt["p99_ms"]:.2f} ms, max '
                  f'{lt["max_ms"]:.2f} ms over {lt["states"]}/{lt["expected"]} states  '
                  f'[target p99 < 5 ms: {"MET" if lt["p99_ms"] < 5 else "NOT MET"}]')
            print(f'  inside the bridge (from its /diagnostics): frame stamp -> published p50 '
                  f'{lt["in_p50_ms"]} ms, p99 {lt["in_p99_ms"]} ms; its own share (decode + '
                  f'publish) p50 {lt["own_p50_ms"]} ms, p99 {lt["own_p99_ms"]} ms')
            print(f'  a bare python-can client on the same bus (no decode, no ROS): p50 '
                  f'{lt["raw_p50_ms"]:.2f} ms, p99 {lt["raw_p99_ms"]:.2f} ms, max '
                  f'{lt["raw_max_ms"]:.2f} ms')
            print(f'  bridge-added p99 = p99(bridge) - p99(bare) = {lt["p99_ms"]:.2f} - '
                  f'{lt["raw_p99_ms"]:.2f} = {added[-1]:.2f} ms  [target <= 1 ms: '
                  f'{"MET" if added[-1] <= 1.0 else "NOT MET"}]')
            print(f'  the machine: an idle process waking every 1 ms was > 5 ms late '
                  f'{lt["stalls_5ms"]} times (worst {lt["stall_max_ms"]:.1f} ms, '
                  f'{lt["stall_lost_ms"]:.0f} ms lost in all); {lt["late"]} states were later '
                  f'than 5 ms, {lt["late_in_stall"]} of them during such a stall; the states '
                  f'clear of the stalls it saw: p99 {lt["outside_p99_ms"]:.2f} ms '
                  f'(n={lt["outside_n"]})')
            print(f'  bridge node CPU at the 50 Hz bus (4 frames/cycle, can/rx + can/tx '
                  f'published): {lt["cpu_percent"]:.0f} % of one core; load average '
                  f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs')
        met = sum(p < 5 for p in p99s)
        print(f'frame-to-topic latency p99 over {args.runs} runs: '
              f'{", ".join(f"{p:.2f}" for p in p99s)} ms; target p99 < 5 ms met in {met} of '
              f'{args.runs} [{"MET" if met == args.runs else "NOT MET"}]')
        met = sum(a <= 1.0 for a in added)
        print(f'bridge-added p99 = p99(bridge) - p99(bare) over {args.runs} runs: '
              f'{", ".join(f"{a:.2f}" for a in added)} ms (median {np.median(added):.2f} ms); '
              f'target <= 1 ms met in {met} of {args.runs} '
              f'[{"MET" if met == args.runs else "NOT MET"}]')
    finally:
        if srv is not None:
            srv.terminate()
            srv.wait(10)
    return 0


if __name__ == '__main__':
    sys.exit(main())
