"""Replay a recording's CAN frames onto vcan0 and decode them with the bridge's decoder.

Runs where ``vcan0`` exists: natively, or in the ``shared/tools/vcanvm`` guest (no ROS there:
rclpy in the TCG guest is too slow for a 50 Hz loop). ``recorder_node.replay`` sends the recorded
``can/rx`` frames at recorded timing on one SocketCAN socket; the bridge's ``BusDecoder``
(the core of ``can_bridge_node``) decodes what arrives on another. Writes the decoded states
as JSON to OUT (the guest sees the host's files; its console cuts long lines) and prints
``RESULT OUT``, or ``RESULT {"error": ...}``.

Usage: ``python vcan_replay_scenario.py BAG.mcap OUT.json [RATE]``
"""

import json
import sys
import threading
import time

import can

from can_bridge_node.decoder import BusDecoder, DecodedState
from can_bridge_node.mapping import load_mapping
from recorder_node.replay import can_frames, replay_frames

FIELDS = ('ax_mps2', 'ay_mps2', 'az_mps2', 'roll_rate_radps', 'pitch_rate_radps',
          'yaw_rate_radps', 'speed_mps', 'steering_angle_rad', 'x_m', 'y_m', 'heading_rad')


def main() -> int:
    bag, out = sys.argv[1], sys.argv[2]
    rate = float(sys.argv[3]) if len(sys.argv) > 3 else 1.0
    try:
        frames = list(can_frames(bag))
        rx = can.Bus(interface='socketcan', channel='vcan0', ignore_config=True)
        tx = can.Bus(interface='socketcan', channel='vcan0', ignore_config=True)
    except Exception as e:  # noqa: BLE001 - reported to the host test
        print('RESULT ' + json.dumps({'error': f'{type(e).__name__}: {e}'}))
        return 1
    dec = BusDecoder(load_mapping('mapping_road2track.yaml'))
    states = []
    received = [0]
    stop = threading.Event()

    def receive() -> None:
        while not stop.is_set():
            m = rx.recv(0.2)
            if m is None:
                continue
            received[0] += 1
            r = dec.feed(m.arbitration_id, bytes(m.data), m.timestamp)
            if isinstance(r, DecodedState):
                states.append([r.values[k] for k in FIELDS])

    th = threading.Thread(target=receive, daemon=True)
    th.start()
    time.sleep(0.5)
    stats = replay_frames(frames, tx, rate=rate)
    deadline = time.monotonic() + 10.0
    while received[0] < stats.sent and time.monotonic() < deadline:
        time.sleep(0.1)
    stop.set()
    th.join(5)
    rx.shutdown()
    tx.shutdown()
    with open(out, 'w') as f:
        json.dump({
            'frames': len(frames), 'sent': stats.sent, 'send_errors': stats.errors,
            'received': received[0], 'recorded_s': stats.recorded_s, 'wall_s': stats.wall_s,
            'max_lateness_s': stats.max_lateness_s, 'states': states,
            'decoder_counts': {k: v for k, v in dec.counts.items()}}, f, allow_nan=True)
    print(f'RESULT {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
