"""CAN bridge benchmark: decode throughput and frame-to-topic latency on the default bus.

The default bus is a python-can-remote server over a virtual bus on loopback (``--interface
socketcan --channel vcan0`` measures an existing SocketCAN interface instead).  Processes:
server (``road2track can serve``-equivalent), a sender that plays the 50 Hz vehicle bus, and
the bridge — in this process (throughput) or as the ROS node (latency, measured by a
``vehicle/state`` subscriber here).  Targets (docs/DESIGN.md): >= 10,000 frames/s decoded with
zero loss; frame-to-topic latency p99 < 5 ms.

Each latency run measures every path from the same frames, in the same run: a bare python-can
client on the same bus (the transport alone, its in-process receipt); a bare DDS relay (a
python-can client that publishes each trigger frame's stamp as a ``VehicleState``, the least any
bridge can do) received by a subscriber process; and the bridge node's ``vehicle/state``
received by an identical subscriber process.  Meanwhile the bridge streams a plan (path
window, command and heartbeat frames, as in a run; ``--no-plan``: idle).  The bridge's own
cost is stated against the bare paths of the same run, which a noisy machine cannot hide the
way it can hide an absolute p99 (target <= 1 ms each):

- through DDS: ``p99(bridge -> subscriber) - p99(bare relay -> subscriber)``;
- in-process: ``p99(stamp -> state published, the bridge's /diagnostics) - p99(stamp ->
  published in the bare relay)``; the bare client's receipt is printed beside them.

An idle probe process that wakes every millisecond shows the machine alone (how late the
operating system, or on a virtual machine the host, lets a waiting process run); the late
states that coincide with a probe stall are counted next to the verdict.

Decode throughput is also measured for production DBCs (opendbc's Toyota, Honda, Hyundai/Kia
CAN FD, VW MQB with their bundled mappings and checksums; target >= 10,000 frames/s each).

    .venv/bin/python benchmarks/bench_can.py [--frames 40000] [--latency-s 10] [--runs 3]
        [--latency-only] [--no-plan] [--bridge-param NAME:=VALUE]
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


SUBSCRIBER = textwrap.dedent('''
    # The receiving end of a latency run: one subscriber process per measured path (the
    # bridge's vehicle/state, the bare DDS relay's topic), the same code for both, so neither
    # waits behind the other's callbacks.  Records (frame stamp, received), time.time().
    import json, sys, threading, time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from diagnostic_msgs.msg import DiagnosticArray
    from road2track_interfaces.msg import VehicleState
    from road2track_ros import names, qos
    from road2track_ros.stamps import from_stamp
    topic = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node('bench_can_sub')
    if len(sys.argv) > 2 and sys.argv[2] == 'plan':
        # the bridge's plan (latched, published once): with it the bridge streams as in a run
        from road2track_interfaces.msg import Plan, PlanPoint
        from road2track_core.plan import plan_to_msg_dict
        from road2track_core.testing import circle_plan
        d = plan_to_msg_dict(circle_plan(n=600))
        plan_pub = node.create_publisher(Plan, names.PLAN, qos.LATCHED)
        plan_pub.publish(Plan(plan_id=d['plan_id'], sha256=d['sha256'], ts_s=d['ts_s'],
                              points=[PlanPoint(**q) for q in d['points']]))
    ex = SingleThreadedExecutor()   # one executor for the run (spin_once(node) rebuilds it)
    ex.add_node(node)
    seen, inside = [], {}
    def on_state(m):
        seen.append((from_stamp(m.header.stamp), time.time()))
    stream = {}
    def on_diag(arr):
        for st in arr.status:
            if st.name == 'can_bridge: vehicle state':
                inside.update({kv.key: kv.value for kv in st.values})
            elif st.name == 'can_bridge: plan stream':
                v = {kv.key: kv.value for kv in st.values}
                if v.get('plan_id') and v['state'] not in stream.setdefault('states', []):
                    stream['states'].append(v['state'])
            elif st.name == 'can_bridge: bus':
                stream['tx_frames'] = {kv.key: kv.value for kv in st.values}.get('tx_frames')
    node.create_subscription(VehicleState, topic, on_state, qos.STREAM)
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag, qos.STATUS)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
    end = time.monotonic() + 30
    while time.monotonic() < end and node.count_publishers(topic) == 0:
        ex.spin_once(timeout_sec=0.1)
    end = time.monotonic() + 2
    while time.monotonic() < end:                              # let discovery settle
        ex.spin_once(timeout_sec=0.05)
    print("ready", flush=True)
    while not stop.is_set():
        ex.spin_once(timeout_sec=0.01)
    print(json.dumps({"seen": seen, "inside": inside, "stream": stream}), flush=True)
''')

RELAY = textwrap.dedent('''
    # The bare DDS hop: a python-can client that republishes the trigger frame's stamp as a
    # VehicleState (no decode, no checks, no executor): the transport + one rclpy publish, the
    # least any bridge can do.  Its subscriber is the same code as the bridge's.
    import json, sys, threading, time
    import rclpy
    from road2track_core.can.transport import BusSettings, open_bus, close_bus
    from road2track_interfaces.msg import VehicleState
    from road2track_ros import qos
    from road2track_ros.stamps import to_stamp
    rclpy.init()
    node = rclpy.create_node('bench_can_relay')
    pub = node.create_publisher(VehicleState, sys.argv[2], qos.STREAM)
    bus = open_bus(BusSettings(**json.loads(sys.argv[1])))
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
    print("ready", flush=True)
    rx, published = [], []
    while not stop.is_set():
        m = bus.recv(0.1)
        if m is not None and m.arbitration_id == 0x300:
            rx.append(time.time() - m.timestamp)          # its own receipt
            s = VehicleState()
            s.header.stamp = to_stamp(m.timestamp)
            s.header.frame_id = 'base_link'
            pub.publish(s)
            published.append(time.time() - m.timestamp)   # published, as the bridge's stamp
    close_bus(bus)
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps([rx, published]), flush=True)
''')

RELAY_TOPIC = 'bench_can/relay_state'


def _spawn(code: str, *args: str, wait: bool = True, **kw) -> subprocess.Popen:
    """Start a helper script in its own Python process; wait for its ``ready`` line."""
    p = subprocess.Popen([sys.executable, '-c', code, *args], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, **kw)
    if wait and p.stdout.readline().strip() != 'ready':
        raise SystemExit(f'bench_can: a helper process did not start ({args})')
    return p


def _finish(p: subprocess.Popen) -> str:
    """Tell a helper to stop (a line on its stdin) and return what it printed."""
    return p.communicate('stop\n', timeout=30)[0]


def _ms(seen: list) -> np.ndarray:
    """Latencies [ms] of (stamp, received) pairs, the first 5 (counter resync) left out."""
    sv = np.array(seen[5:]).reshape(-1, 2)
    return (sv[:, 1] - sv[:, 0]) * 1e3


def _stall_summary(sv: np.ndarray, stalls: np.ndarray) -> dict:
    """Count the late states that coincide with a stall of the machine (attribution only).

    A state coincides when its way to the subscriber overlaps a moment the idle probe itself
    was woken > 2 ms late.
    """
    a = (sv[:, 1] - sv[:, 0]) * 1e3
    t0, t1 = sv[:, 0], sv[:, 1]
    in_stall = ((stalls[:, 0][None, :] < t1[:, None]) & (stalls[:, 1][None, :] > t0[:, None])
                ).any(axis=1) if len(stalls) else np.zeros(len(sv), bool)
    late = a > 5.0
    o = a[~in_stall]
    w = (stalls[:, 1] - stalls[:, 0]) * 1e3 if len(stalls) else np.zeros(1)
    return {'late': int(late.sum()), 'late_in_stall': int((late & in_stall).sum()),
            'outside_p99_ms': float(np.percentile(o, 99)) if o.size else float('nan'),
            'outside_n': int(o.size), 'stalls_5ms': int((w > 5).sum()),
            'stall_max_ms': float(w.max()),
            'stall_lost_ms': float(w.sum()) if len(stalls) else 0.0}


def _pct(a: np.ndarray, name: str) -> dict:
    return {f'{name}_p50_ms': float(np.percentile(a, 50)),
            f'{name}_p99_ms': float(np.percentile(a, 99)), f'{name}_max_ms': float(a.max()),
            f'{name}_n': int(a.size)}


#: the bridge streams the bench's plan: any self-consistent plan, engaged without a planner
#: and without a MISC logger
STREAM_ARGS = ['plan.allow_unverified:=true', 'engage.require_planner_target:=false',
               'engage.require_misc_logger:=false']


def _start_receivers(bus: dict, bridge_args: list[str], rt: dict, plan: bool) -> dict:
    """Start the bridge node, the bare DDS relay and one subscriber for each.

    :param plan: the bridge's subscriber publishes a plan the bridge streams (as in a run).
    """
    params = [a for k, v in bus.items() for a in ('-p', f'bus.{k}:={v}')]
    bridge_args = (STREAM_ARGS if plan else []) + bridge_args
    procs = {'bridge': subprocess.Popen(
        [sys.executable, '-m', 'can_bridge_node.node', '--ros-args', *params,
         '-p', 'publish.frames:=true', *[a for b in bridge_args for a in ('-p', b)]],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **rt)}
    procs['relay'] = _spawn(RELAY, json.dumps(bus), RELAY_TOPIC, **rt)
    procs['sub_relay'] = _spawn(SUBSCRIBER, RELAY_TOPIC, wait=False, **rt)
    procs['sub_bridge'] = _spawn(SUBSCRIBER, 'vehicle/state', *(['plan'] if plan else []),
                                 wait=False, **rt)
    for k in ('sub_relay', 'sub_bridge'):
        if procs[k].stdout.readline().strip() != 'ready':
            raise SystemExit(f'bench_can: {k}: no publisher matched; is {bus} reachable?')
    return procs


def latency(bus: dict, seconds: float, rt_priority: int = 0,
            bridge_args: list[str] = (), plan: bool = True) -> dict:
    """Play the 50 Hz bus; measure frame stamp -> receipt on every path, in the same run.

    Paths: a bare python-can client (in-process receipt); a bare DDS relay (a python-can
    client publishing the frame's stamp, received by a subscriber process); the bridge node
    (``vehicle/state``, received by an identical subscriber process).  An idle probe process
    shows the machine.

    :param rt_priority: > 0: everything but the probe runs under SCHED_FIFO at this priority.
    :param bridge_args: extra ``name:=value`` parameters of the bridge node.
    :param plan: the bridge streams a plan meanwhile (path window, command, heartbeat frames).
    """
    rt = {'preexec_fn': lambda: realtime(rt_priority)} if rt_priority > 0 else {}
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    cycles = int(seconds * 50)
    procs: dict[str, subprocess.Popen] = {}
    try:
        procs = _start_receivers(bus, list(bridge_args), rt, plan)
        procs['base'] = _spawn(BASELINE, json.dumps(bus), str(seconds + 1), **rt)
        procs['probe'] = _spawn(PROBE, str(seconds + 3))
        procs['snd'] = _spawn(SENDER, json.dumps(bus), str(cycles), '50', wait=False, **rt)
        assert procs['snd'].stdout.readline().strip() == 'go'
        cpu0, wall0 = _cpu_s(procs['bridge'].pid), time.monotonic()
        procs['snd'].wait(seconds + 30)
        time.sleep(0.5)
        cpu = (_cpu_s(procs['bridge'].pid) - cpu0) / (time.monotonic() - wall0)
        out = {k: _finish(procs[k])
               for k in ('base', 'probe', 'sub_bridge', 'sub_relay', 'relay')}
    finally:
        for k, p in procs.items():
            if p.poll() is None:
                p.terminate() if k == 'bridge' else p.kill()
            p.wait(10)
    r = _latency_result(out, cycles, seconds, bus, cpu)
    stream = json.loads(out['sub_bridge'])['stream']
    r['streaming'] = (f'{" -> ".join(stream.get("states", ["no plan"]))}, '
                      f'{stream.get("tx_frames", "?")} frames sent')
    return r


def _latency_result(out: dict, cycles: int, seconds: float, bus: dict, cpu: float) -> dict:
    """The numbers of one latency run from its helpers' outputs."""
    bridge, relay = json.loads(out['sub_bridge']), json.loads(out['sub_relay'])
    relay_in = json.loads(out['relay'])
    if len(bridge['seen']) < 10:
        raise SystemExit(f'bench_can: the bridge node published {len(bridge["seen"])} vehicle '
                         f'states in {seconds:g} s of bus (expected {cycles - 1}); is {bus} '
                         f'reachable?')
    base = [float(x) for x in out['base'].split()]
    stalls = np.array(json.loads(out['probe']) or np.zeros((0, 2)))
    a = _ms(bridge['seen'])
    inside = bridge['inside']
    r = {'states': len(bridge['seen']), 'expected': cycles - 1, **_pct(a, 'bridge'),
         **_pct(_ms(relay['seen']), 'relay'),
         **_pct(np.array(relay_in[0][5:]) * 1e3, 'relay_rx'),
         **_pct(np.array(relay_in[1][5:]) * 1e3, 'relay_pub'),
         'raw_p50_ms': base[0], 'raw_p99_ms': base[1], 'raw_max_ms': base[2],
         **_stall_summary(np.array(bridge['seen'][5:]), stalls), 'cpu_percent': 100 * cpu}
    for k in ('latency_p50_ms', 'latency_p99_ms', 'processing_p50_ms', 'processing_p99_ms'):
        r['in_' + k] = float(inside.get(k) or 'nan')
    r['added_dds_ms'] = r['bridge_p99_ms'] - r['relay_p99_ms']
    r['added_inproc_ms'] = r['in_latency_p99_ms'] - r['relay_pub_p99_ms']
    return r


def _verdict(ok: bool) -> str:
    return 'MET' if ok else 'NOT MET'


def _print_decode() -> None:
    """Decode throughput of the decoder alone: the suite DBC and the production DBCs."""
    suite, bare = pure_decode_rate()
    print(f'decoder alone, suite DBC: {suite:,.0f} frames/s per CPU-second; a bare cantools '
          f'decode of the same frames (no check, no state) {bare:,.0f}: the decoder is '
          f'{suite / bare:.2f} x a bare cantools decode  [target >= 10,000 frames/s: '
          f'{_verdict(suite >= 10000)}]')
    for make, (rate, n, states) in foreign_decode_rates().items():
        print(f'decoder alone, {make} (opendbc DBC, bundled mapping, checksums): {rate:,.0f} '
              f'frames/s over {n} frames -> {states} states ({rate / suite:.2f} x the suite '
              f'DBC in this run)  [target >= 10,000 frames/s: {_verdict(rate >= 10000)}]')


def _print_throughput(bus: dict, frames: int, where: str) -> None:
    t = throughput(bus, frames)
    ok = t['received'] == t['sent'] and t['lost'] == 0 and t['rejected'] == 0
    print(f'throughput ({where}, bridge core): {t["frames_per_s"]:,.0f} frames/s wall '
          f'clock (load average {t["load"]:.1f} on {os.cpu_count()} CPUs), '
          f'{t["received"]}/{t["sent"]} received, {t["lost"]} lost, {t["rejected"]} rejected'
          f', {t["states"]} states  [target >= 10,000 frames/s, zero loss: '
          f'{_verdict(ok and t["frames_per_s"] >= 10000)}]')
    print(f'  the bridge\'s capacity: {t["frames_per_cpu_s"]:,.0f} frames per CPU-second of '
          f'its receive thread (transport, decode, supervision), the rate one free core '
          f'would carry  [>= 10,000 frames/s, zero loss: '
          f'{_verdict(ok and t["frames_per_cpu_s"] >= 10000)}]')


def _print_run(run: int, runs: int, lt: dict, where: str) -> None:
    """The breakdown of one latency run: every path's p50 / p99 measured in the same run."""
    print(f'frame-to-topic latency, run {run}/{runs} ({where} -> can_bridge_node -> '
          f'vehicle/state -> a subscriber process; the bridge {lt["streaming"]}): p50 '
          f'{lt["bridge_p50_ms"]:.2f} ms, p99 {lt["bridge_p99_ms"]:.2f} ms, max '
          f'{lt["bridge_max_ms"]:.2f} ms over '
          f'{lt["states"]}/{lt["expected"]} states  [target p99 < 5 ms: '
          f'{_verdict(lt["bridge_p99_ms"] < 5)}]')
    print('  same run, frame stamp -> ...            p50 ms   p99 ms   max ms')
    for label, key in (('bare python-can client, its receipt', 'raw'),
                       ('bare DDS relay, its own receipt', 'relay_rx'),
                       ('bare DDS relay, published', 'relay_pub'),
                       ('bare DDS relay -> subscriber process', 'relay'),
                       ('bridge -> subscriber process', 'bridge')):
        print(f'    {label:<38} {lt[key + "_p50_ms"]:7.2f}  {lt[key + "_p99_ms"]:7.2f}  '
              f'{lt[key + "_max_ms"]:7.2f}')
    print(f'    {"inside the bridge: state published":<38} {lt["in_latency_p50_ms"]:7.2f}  '
          f'{lt["in_latency_p99_ms"]:7.2f}      (its /diagnostics; its own decode + publish: '
          f'p50 {lt["in_processing_p50_ms"]:.2f}, p99 {lt["in_processing_p99_ms"]:.2f})')
    print(f'  bridge-added p99 through DDS = p99(bridge -> subscriber) - p99(bare relay -> '
          f'subscriber) = {lt["bridge_p99_ms"]:.2f} - {lt["relay_p99_ms"]:.2f} = '
          f'{lt["added_dds_ms"]:.2f} ms  [target <= 1 ms: {_verdict(lt["added_dds_ms"] <= 1)}]')
    print(f'  bridge-added p99 in-process = p99(stamp -> state published in the bridge) - '
          f'p99(stamp -> published in the bare relay) = {lt["in_latency_p99_ms"]:.2f} - '
          f'{lt["relay_pub_p99_ms"]:.2f} = {lt["added_inproc_ms"]:.2f} ms  [target <= 1 ms: '
          f'{_verdict(lt["added_inproc_ms"] <= 1)}]')
    print(f'  (end to end over the bare client, the DDS hop counted as the bridge\'s: '
          f'{lt["bridge_p99_ms"] - lt["raw_p99_ms"]:.2f} ms; the DDS hop alone: '
          f'{lt["relay_p99_ms"] - lt["relay_rx_p99_ms"]:.2f} ms at p99)')
    print(f'  the machine: an idle process waking every 1 ms was > 5 ms late '
          f'{lt["stalls_5ms"]} times (worst {lt["stall_max_ms"]:.1f} ms, '
          f'{lt["stall_lost_ms"]:.0f} ms lost in all); {lt["late"]} states were later '
          f'than 5 ms, {lt["late_in_stall"]} of them during such a stall; the states '
          f'clear of the stalls it saw: p99 {lt["outside_p99_ms"]:.2f} ms (n={lt["outside_n"]})')
    print(f'  bridge node CPU at the 50 Hz bus (4 frames/cycle, can/rx + can/tx '
          f'published): {lt["cpu_percent"]:.0f} % of one core; load average '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs')


def _print_summary(results: list[dict]) -> None:
    n = len(results)
    for key, what, target in (
            ('bridge_p99_ms', 'frame-to-topic latency p99', 'target p99 < 5 ms'),
            ('added_dds_ms', 'bridge-added p99 through DDS (over the bare relay)',
             'target <= 1 ms'),
            ('added_inproc_ms', 'bridge-added p99 in-process (over the bare relay)',
             'target <= 1 ms')):
        v = [r[key] for r in results]
        met = sum(x < 5 if key == 'bridge_p99_ms' else x <= 1.0 for x in v)
        print(f'{what} over {n} runs: {", ".join(f"{x:.2f}" for x in v)} ms (median '
              f'{np.median(v):.2f}); {target} met in {met} of {n} [{_verdict(met == n)}]')


def _arguments() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--frames', type=int, default=40000, help='frames for the throughput run')
    ap.add_argument('--latency-s', type=float, default=10.0, help='seconds of 50 Hz bus')
    ap.add_argument('--runs', type=int, default=3, help='latency runs (each its own bridge)')
    ap.add_argument('--no-plan', action='store_true',
                    help='latency runs: the bridge streams no plan (by default it streams one, '
                         'as in a run: path window, command and heartbeat frames)')
    ap.add_argument('--latency-only', action='store_true',
                    help='skip the decode and throughput measurements')
    ap.add_argument('--interface', choices=['remote', 'socketcan'], default='remote',
                    help='remote: a python-can-remote server started here (the default bus); '
                         'socketcan: an existing interface, e.g. vcan0 or can0 on a bench')
    ap.add_argument('--channel', default='vcan0', help='SocketCAN channel (--interface socketcan)')
    ap.add_argument('--bridge-param', action='append', default=[], metavar='NAME:=VALUE',
                    help='latency runs: a parameter of the bridge node (repeatable), e.g. '
                         'publish.odometry_imu:=false to compare without vehicle/odometry '
                         'and vehicle/imu')
    ap.add_argument('--rt-priority', type=int, default=0,
                    help='latency runs: the server, sender, bare client, relay, bridge node '
                         'and subscribers under SCHED_FIFO at this priority (needs root or '
                         'CAP_SYS_NICE; 0: off), so other load on the machine takes no part')
    return ap.parse_args()


def main() -> int:
    """Run the measurements and print the numbers against the targets."""
    args = _arguments()
    if not args.latency_only:
        _print_decode()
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
        if not args.latency_only:
            _print_throughput(bus, args.frames, where)
        if args.rt_priority > 0 and srv is not None:
            realtime(args.rt_priority, srv.pid)
            print(f'latency runs under SCHED_FIFO priority {args.rt_priority}')
        results = []
        for run in range(1, args.runs + 1):
            results.append(latency(bus, args.latency_s, args.rt_priority,
                                   bridge_args=args.bridge_param, plan=not args.no_plan))
            _print_run(run, args.runs, results[-1], where)
        _print_summary(results)
    finally:
        if srv is not None:
            srv.terminate()
            srv.wait(10)
    return 0


if __name__ == '__main__':
    sys.exit(main())
