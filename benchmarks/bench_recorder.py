#!/usr/bin/env python3
"""Recorder throughput: messages/s written to MCAP with zero loss (target >= 20,000).

Two measurements, both counting the messages actually readable from the finished file:

1. ``writer``: :class:`recorder_node.recorder.McapRecorder` alone (queue -> MCAP, zstd, fsync
   every 0.5 s), fed CanFrame CDR bytes as fast as one thread can.
2. ``dds``: a publisher -> the recorder node over DDS (Fast DDS, loopback), at stepped rates;
   each step publishes a fixed number of ``CanFrame`` messages on ``can/rx`` (reliable, depth
   ``--depth``, default 5000) and checks that every one is in the file. ``--in-process`` puts the
   publisher in the recorder's process (one GIL), otherwise it is a separate process.

Usage: ``.venv/bin/python benchmarks/bench_recorder.py [--messages N] [--rates 10000,20000,...]``
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import textwrap
import time

PUB = textwrap.dedent('''
    import sys, time, rclpy
    from road2track_interfaces.msg import CanFrame
    from road2track_ros import qos
    from rclpy.qos import QoSProfile
    rate, n, depth = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('bench_pub')
    profile = QoSProfile(depth=depth, reliability=qos.STREAM.reliability,
                         history=qos.STREAM.history, durability=qos.STREAM.durability)
    pub = node.create_publisher(CanFrame, 'bench/can', profile)
    print('ready', flush=True)
    sys.stdin.readline()  # go
    t_wait = time.monotonic() + 20
    while pub.get_subscription_count() < 1 and time.monotonic() < t_wait:
        time.sleep(0.05)  # reliable delivery starts once the recorder is matched
    time.sleep(0.5)
    m = CanFrame(id=0x101, is_rx=True, dlc=8, data=bytes(8))
    t0 = time.perf_counter()
    for i in range(n):
        m.id = i & 0x7FF
        m.data = i.to_bytes(8, 'little')
        pub.publish(m)
        if i % 50 == 49:
            d = t0 + (i + 1) / rate - time.perf_counter()
            if d > 0:
                time.sleep(d)
    dt = time.perf_counter() - t0
    print(f'sent {n} {n / dt:.0f}', flush=True)
    time.sleep(3.0)
''')


def bench_writer(n: int, folder: Path) -> tuple[float, int]:
    """Return (messages/s, messages read back) for the writer alone."""
    from recorder_node.recorder import McapRecorder, RecorderSettings
    from road2track_core import io as mcap_io

    t = 'road2track_interfaces/msg/CanFrame'
    enc = mcap_io.type_encoder(t)
    data = [enc({'header': {'stamp': {'sec': i, 'nanosec': 0}, 'frame_id': 'can0'},
                 'id': i & 0x7FF, 'is_extended_id': False, 'is_fd': False,
                 'is_error_frame': False, 'is_remote_frame': False, 'is_rx': True, 'dlc': 8,
                 'data': bytes([i & 255] * 8)}) for i in range(256)]
    path = folder / 'writer.mcap'
    r = McapRecorder(RecorderSettings(output=str(path)))
    r.add_topic('/can/rx', t)
    t0 = time.perf_counter()
    base = time.time_ns()
    for i in range(n):
        r.put('/can/rx', data[i & 255], base + i * 1000)
    stats = r.close()
    dt = time.perf_counter() - t0
    read = sum(1 for _ in mcap_io.read_messages(path))
    if stats.dropped:
        print(f'  writer: {stats.dropped} dropped', file=sys.stderr)
    return n / dt, read


def bench_dds(rate: float, n: int, folder: Path, in_process: bool,
              depth: int) -> dict[str, float]:
    """Publish ``n`` messages at ``rate``; return sent rate, recorded count and loss."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from recorder_node.node import RecorderNode
    from road2track_core import io as mcap_io

    path = folder / f'dds_{int(rate)}.mcap'
    if not rclpy.ok():
        rclpy.init()
    node = RecorderNode({'output.path': str(path), 'topics': ['/bench/can'],
                         'discovery.interval_s': 0.1, 'parameters.collect': False,
                         'qos.depth': int(os.environ.get('BENCH_SUB_DEPTH', '10000'))},
                        node_name=f'bench_recorder_{int(rate)}')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    publish = _publish_in_process if in_process else _publish_separate
    sent_rate, cpu = publish(ex, node, rate, n, depth)
    stats = node.close()
    node.destroy_node()
    seqs = [int.from_bytes(bytes(m.data), 'little')
            for t, m, _ in mcap_io.read_messages(path) if t == '/bench/can']
    recorded = len(seqs)
    if os.environ.get('BENCH_GAPS'):
        have = set(seqs)
        missing = [i for i in range(n) if i not in have]
        print('  missing:', missing[:5], '...', missing[-5:], file=sys.stderr)
    return {'rate': rate, 'sent_rate': sent_rate, 'recorded': recorded, 'lost': n - recorded,
            'queue_high_water': stats.queue_high_water, 'lost_reported': stats.lost_upstream,
            'cpu_us': cpu / max(recorded, 1) * 1e6}


def _publish_in_process(ex, node, rate: float, n: int, depth: int) -> tuple[float, float]:
    """Publish from a thread of this process while ``ex`` spins the recorder ``node``.

    :returns: (the rate actually sent [messages/s], this process's CPU time [s]).
    """
    import threading

    import rclpy
    from rclpy.qos import QoSProfile

    from road2track_interfaces.msg import CanFrame
    from road2track_ros import qos

    pub_node = rclpy.create_node(f'bench_pub_{int(rate)}')
    pub = pub_node.create_publisher(CanFrame, 'bench/can', QoSProfile(
        depth=depth, reliability=qos.STREAM.reliability, history=qos.STREAM.history,
        durability=qos.STREAM.durability))
    sent_rate = [0.0]

    def publish() -> None:
        m = CanFrame(id=0x101, is_rx=True, dlc=8, data=bytes(8))
        t0 = time.perf_counter()
        for i in range(n):
            m.id = i & 0x7FF
            pub.publish(m)
            if i % 50 == 49:
                d = t0 + (i + 1) / rate - time.perf_counter()
                if d > 0:
                    time.sleep(d)
        sent_rate[0] = n / (time.perf_counter() - t0)

    while not node._subs:  # noqa: SLF001 - wait for the recorder to subscribe
        ex.spin_once(timeout_sec=0.05)
    time.sleep(0.5)
    cpu0 = time.process_time()
    th = threading.Thread(target=publish)
    th.start()
    while th.is_alive():
        ex.spin_once(timeout_sec=0.05)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    cpu = time.process_time() - cpu0
    pub_node.destroy_node()
    return sent_rate[0], cpu


def _publish_separate(ex, node, rate: float, n: int, depth: int) -> tuple[float, float]:
    """Publish from a separate process (:data:`PUB`) while ``ex`` spins the recorder ``node``.

    :returns: (the rate actually sent [messages/s], this process's CPU time [s]).
    """
    proc = subprocess.Popen([sys.executable, '-c', PUB, str(rate), str(n), str(depth)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=os.environ)
    assert proc.stdout.readline().strip() == 'ready'
    deadline = time.monotonic() + 20
    while not node._subs and time.monotonic() < deadline:  # noqa: SLF001
        ex.spin_once(timeout_sec=0.05)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # let the subscription match
        ex.spin_once(timeout_sec=0.05)
    cpu0 = time.process_time()
    proc.stdin.write('go\n')
    proc.stdin.flush()
    while proc.poll() is None:
        ex.spin_once(timeout_sec=0.05)
    cpu = time.process_time() - cpu0
    out = proc.stdout.read().split()
    return (float(out[out.index('sent') + 2]) if 'sent' in out else 0.0), cpu


def main() -> int:
    """Run both benchmarks and print the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--messages', type=int, default=60_000, help='messages per DDS step')
    ap.add_argument('--writer-messages', type=int, default=200_000)
    ap.add_argument('--rates', default='10000,20000,25000,30000',
                    help='publish rates to step through [messages/s]')
    ap.add_argument('--depth', type=int, default=5000,
                    help='publisher history depth (reliable keep-last). At 20 kHz a depth '
                         'of 200 (the suite\'s STREAM QoS, 4 s of the 50 Hz bus) holds only '
                         '10 ms, too little for DDS to repair a sample the receiver missed '
                         'on a busy machine; 5000 holds 0.25 s')
    ap.add_argument('--in-process', action='store_true',
                    help='publisher in the recorder\'s process')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_recorder_') as tmp:
        folder = Path(tmp)
        rate, read = bench_writer(args.writer_messages, folder)
        print(f'writer alone: {rate:,.0f} messages/s to MCAP (zstd, fsync every 0.5 s), '
              f'{read}/{args.writer_messages} read back')
        best = best_sent = 0.0
        mode = 'in-process' if args.in_process else 'separate-process'
        for r in [float(x) for x in args.rates.split(',') if x]:
            res = bench_dds(r, args.messages, folder, args.in_process, args.depth)
            ok = res['lost'] == 0
            print(f'DDS ({mode} publisher, depth {args.depth}) target {r:,.0f}/s: '
                  f'sent at {res["sent_rate"]:,.0f}/s, recorded {res["recorded"]}/{args.messages} '
                  f'({"zero loss" if ok else str(res["lost"]) + " lost"}), '
                  f'queue high water {res["queue_high_water"]}, middleware-reported loss '
                  f'{res["lost_reported"]}, recorder process CPU '
                  f'{res["cpu_us"]:.1f} us/message')
            if ok and res['sent_rate'] >= 0.98 * r:
                best = max(best, r)
            if ok:
                best_sent = max(best_sent, res['sent_rate'])
        print(f'highest target rate recorded with zero loss: {best:,.0f} messages/s '
              f'(target >= 20,000: {"met" if best >= 20000 else "NOT met"}); highest rate '
              f'actually sent and recorded with zero loss: {best_sent:,.0f} messages/s '
              f'(one Python publisher saturates near there)')
    import rclpy

    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
