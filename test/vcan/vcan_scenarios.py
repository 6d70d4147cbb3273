"""vcan scenarios, run on a machine (or qemu guest) with SocketCAN ``vcan0``; no ROS.

Prints one line ``RESULT {json}`` with what it measured; ``test_vcan.py`` runs this script
natively or through the vcanvm harness and asserts on the result.  Independent tools do the
capturing and replaying: ``candump -L`` records the wire, ``canplayer`` replays a log, and the
captured frames are decoded with cantools straight from the DBC file.

1. closed loop: bridge core + simulated vehicle on vcan0 for a few seconds;
2. wire check: every frame the bridge meant to send is on the wire, byte for byte, and decodes
   (cantools) to the plan's points; the bridge's vehicle states equal the offline decode of the
   captured vehicle frames;
3. interface down mid-run (``ip link set vcan0 down``): diagnosed, stop request after it is up;
4. replay: a recorded log replayed onto vcan0 with canplayer gives the same vehicle states as
   decoding the log offline;
5. natively (or with ``ROAD2TRACK_VCAN_ROS=1``): the ROS nodes on vcan0, ``can/tx`` against
   the candump capture and the vehicle driving.
"""

from __future__ import annotations

from collections import Counter
import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import can
import cantools

from can_bridge_node.bridge import BridgeCore, BridgeSettings, StreamSettings
from can_bridge_node.logs import decode_frames, read_log, write_candump_log
from can_bridge_node.mapping import load_mapping, mapping_from_dict
from road2track_core.can.codec import resolve_dbc
from road2track_core.can.transport import BusSettings
from road2track_core.testing import circle_plan, wait_until
from vehicle_sim_node.runner import SimRunner
from vehicle_sim_node.sim import SimSettings

CH = os.environ.get('ROAD2TRACK_VCAN', 'vcan0')
SLOW = float(os.environ.get('ROAD2TRACK_VCAN_SLOW', '1'))   # time scale (the VM is slower)
TX_IDS = {0x200, 0x201, 0x202, 0x210, 0x211}
VEH_IDS = {0x300, 0x301, 0x302, 0x303}


def start_candump(path):
    f = open(path, 'w')  # noqa: SIM115 - closed by stop_candump
    p = subprocess.Popen(['candump', '-L', f'{CH},0:0,#FFFFFFFF'], stdout=f,
                         stderr=subprocess.PIPE)
    time.sleep(0.3 * SLOW)
    return p, f


def stop_candump(p, f):
    time.sleep(0.2 * SLOW)
    p.terminate()
    p.wait(5)
    f.close()


def scaled_mapping():
    """The suite's mapping with timeouts stretched by SLOW (the guest runs ~15x slower)."""
    import yaml

    from can_bridge_node.mapping import bundled
    from road2track_core.can.codec import data_path

    doc = yaml.safe_load(bundled('mapping_road2track.yaml').read_text())
    for m in doc['messages'].values():
        m['period_s'] = 0.02 * SLOW
        m['timeout_s'] = m['timeout_s'] * 2 * SLOW      # margin: the guest stalls
    return mapping_from_dict(doc, where='mapping_road2track.yaml (scaled)',
                             base_dir=data_path('road2track.dbc').parent)


def closed_loop(tmp: Path) -> dict:
    out: dict = {}
    plan = circle_plan(n=600, v_mps=3.0)
    bus = BusSettings(interface='socketcan', channel=CH)
    sim_settings = SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0]),
                               psi0_rad=float(plan.psi_rad[0]), rate_hz=50.0 / SLOW)
    states, events = [], []
    settings = BridgeSettings(bus=bus, allow_unverified_plan=True, require_planner_target=False,
                              stream=StreamSettings(rate_hz=10.0, lookahead_s=6.0),
                              bus_silence_s=0.5 * SLOW, reconnect_min_s=0.05,
                              reconnect_max_s=0.4)
    mapping = scaled_mapping()
    core = BridgeCore(settings, on_state=states.append,
                      on_event=lambda lvl, text: events.append(text), mapping=mapping)
    core.sent_log = []
    cap = tmp / 'wire.log'
    dump = start_candump(cap)
    runner = SimRunner(bus, sim_settings).start()
    core.start()
    t_stream = 6.0 * SLOW
    try:
        if not wait_until(lambda: core.decoder.healthy_trigger(), 5 * SLOW):
            out['error'] = f'no vehicle state from the simulated vehicle; events: {events[-5:]}'
            return out
        out['plan_accepted'] = core.offer_plan(plan)[0]
        # stream for t_stream of the simulated vehicle's own time: a guest the host starves
        # steps the vehicle less often than its rate (overruns), and the test is about the
        # car following the plan, not about the host's speed (at most 4 x t_stream of wall)
        t0, sim_t0 = time.monotonic(), runner.sim.t
        while (runner.sim.t - sim_t0 < t_stream and time.monotonic() - t0 < 4 * t_stream):
            core.tick()
            time.sleep(0.1)
        out['stream_sim_s'] = runner.sim.t - sim_t0
        out['stream_wall_s'] = time.monotonic() - t0
        with runner.lock:
            sim = runner.sim
            out['sim_x_m'], out['sim_y_m'], out['sim_v_mps'] = map(float, sim.x[:3])
            out['max_cross_track_m'] = sim.max_cross_track_m
            out['sim_path_points'] = len(sim.path)
            out['sim_rx_errors'] = {k: v for k, v in sim.rx_counts.items() if k != 'frames'}
        out['progress'] = core.progress
        out['engaged'] = core.engaged
        out['states'] = len(states)
        out['sim_overruns'] = runner.overruns
        out['decoder'] = dict(core.decoder.counts)
        # interface goes away mid-run, comes back: diagnosed, stop request afterwards
        n_sent = len(core.sent_log)
        if os.geteuid() != 0:   # taking vcan0 down needs root (always so in the guest)
            out['down_skipped'] = 'not root: cannot take the interface down'
            stop_candump(*dump)
            dump = None
            (tmp / 'after.log').write_text('')
        else:
            stop_candump(*dump)      # candump exits when the interface goes down
            dump = None
            subprocess.run(['ip', 'link', 'set', CH, 'down'], check=True)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.5 * SLOW:
                core.tick()
                time.sleep(0.1)
            out['down_diag'] = {d.name: (d.level, d.message) for d in core.diagnostics()}
            out['stop_reason_down'] = core.stop_reason
            subprocess.run(['ip', 'link', 'set', CH, 'up'], check=True)
            dump = start_candump(tmp / 'after.log')
            wait_until(lambda: core.connected and len(core.sent_log) > n_sent + 3, 5 * SLOW)
            # keep sending long enough for the new candump (slow to start in the VM) to see
            # several command frames
            for _ in range(max(5, int(20 * SLOW))):
                core.tick()
                time.sleep(0.1)
        out['reconnected'] = core.connected
        out['counts'] = dict(core.counts)
        out['stop_reason'] = core.stop_reason
        out['events_tail'] = events[-8:]
    finally:
        core.close()
        runner.close()
        if dump is not None:
            stop_candump(*dump)
    # --- wire check: what the bridge meant to send is what candump saw -------------------
    wire = [m for m in read_log(cap)]
    wire_tx = [(m.arbitration_id, bytes(m.data)) for m in wire if m.arbitration_id in TX_IDS]
    meant = [(f, d) for f, d in core.sent_log[:n_sent]]
    out['tx_meant'] = len(meant)
    out['tx_on_wire'] = len(wire_tx)
    out['tx_identical'] = wire_tx == meant
    db = cantools.database.load_file(str(resolve_dbc('road2track.dbc')))
    worst = 0.0
    n_pts = 0
    for fid, data in wire_tx:
        if fid == 0x210:
            v = db.decode_message(fid, data)
            i = int(v['PointIndex'])
            worst = max(worst, abs(v['PosX'] - plan.x_m[i]), abs(v['PosY'] - plan.y_m[i]))
            n_pts += 1
    out['wire_points'] = n_pts
    out['wire_point_max_err_m'] = worst
    after = [m for m in read_log(tmp / 'after.log') if m.arbitration_id == 0x200]
    cmd = [db.decode_message(m.arbitration_id, m.data, decode_choices=False) for m in after]
    out['cmds_after_up'] = len(cmd)
    out['last_cmd_stop'] = int(cmd[-1]['StopRequest']) if cmd else None
    out['last_cmd_reason'] = int(cmd[-1]['StopReason']) if cmd else None
    # the bridge's states == offline decode of the captured vehicle frames (during streaming)
    veh = [m for m in wire if m.arbitration_id in VEH_IDS]
    offline = decode_frames(veh, mapping).states
    by_seq_off = {round(s.stamp_s, 6): s for s in offline}
    matched = mism = 0
    for s in states:
        o = by_seq_off.get(round(s.stamp_s, 6))
        if o is None:
            continue
        matched += 1
        if any(not (math.isnan(a) and math.isnan(o.values[k])) and a != o.values[k]
               for k, a in s.values.items()):
            mism += 1
    out['states_matched_offline'] = matched
    out['states_mismatched'] = mism
    write_candump_log(veh[:400], tmp / 'vehicle.log', channel=CH)
    return out


def replay(tmp: Path) -> dict:
    log = tmp / 'vehicle.log'
    offline = decode_frames(read_log(log), load_mapping('mapping_road2track.yaml')).states
    from can_bridge_node.decoder import BusDecoder, DecodedState

    dec = BusDecoder(load_mapping('mapping_road2track.yaml'))
    bus = can.Bus(interface='socketcan', channel=CH, ignore_config=True)
    live = []
    try:
        player = subprocess.Popen(['canplayer', '-I', str(log), f'{CH}={CH}'],
                                  stderr=subprocess.PIPE)
        t_end = time.monotonic() + 20 * SLOW
        while time.monotonic() < t_end:
            m = bus.recv(0.5 * SLOW)
            if m is None:
                if player.poll() is not None:
                    break
                continue
            r = dec.feed(m.arbitration_id, m.data, m.timestamp)
            if isinstance(r, DecodedState):
                live.append(r)
        player.wait(5)
    finally:
        bus.shutdown()
    same = len(live) == len(offline) and all(
        all((math.isnan(a) and math.isnan(b.values[k])) or a == b.values[k]
            for k, a in s.values.items()) for s, b in zip(live, offline, strict=False))
    return {'replay_offline_states': len(offline), 'replay_live_states': len(live),
            'replay_same_values': same,
            'replay_lost_or_errors': {k: v for k, v in dec.counts.items()
                                      if k.endswith('errors') or k == 'frames_lost'}}


#: The ROS scenario's simulated time: /clock steps (two bridge streaming cycles), the drive
#: after the plan, and the rate factor (0: lock-step only, as fast as the slowest node).
ROS_STEP_S = float(os.environ.get('ROAD2TRACK_VCAN_ROS_STEP_S', '0.2'))
ROS_DRIVE_S = float(os.environ.get('ROAD2TRACK_VCAN_ROS_DRIVE_S', '6'))
ROS_SPEED = float(os.environ.get('ROAD2TRACK_VCAN_ROS_SPEED', '0'))
ROS_START_S = 1_000_000.0


def _ros_node_procs(tmp: Path, plan) -> tuple[list, list]:
    """Start clock_node, can_bridge_node and vehicle_sim_node on vcan0 in simulated time."""
    exe = Path(sys.executable).parent
    sim = ['-p', 'use_sim_time:=true', '-p', 'bus.interface:=socketcan',
           '-p', f'bus.channel:={CH}']
    logs = [open(tmp / f'{n}.out', 'w') for n in ('clock', 'bridge', 'sim')]  # noqa: SIM115
    cmds = [
        [str(exe / 'clock_node'), '--ros-args', '-p', f'clock.speed:={ROS_SPEED}',
         '-p', f'clock.step_s:={ROS_STEP_S}', '-p', f'clock.start_s:={ROS_START_S}',
         '-p', "lockstep.participants:=['vehicle_sim_node', 'can_bridge_node']"],
        [str(exe / 'can_bridge_node'), '--ros-args', *sim, '-p', 'plan.allow_unverified:=true',
         '-p', 'engage.require_planner_target:=false', '-p', 'stream.rate_hz:=10.0',
         '-p', 'engage.require_misc_logger:=false'],  # no MISC logger on this bus test
        [str(exe / 'vehicle_sim_node'), '--ros-args', *sim, '-p', f'sim.x0_m:={plan.x_m[0]}',
         '-p', f'sim.y0_m:={plan.y_m[0]}', '-p', f'sim.psi0_rad:={plan.psi_rad[0]}']]
    procs = [subprocess.Popen(c, stdout=f, stderr=subprocess.STDOUT)
             for c, f in zip(cmds, logs, strict=True)]
    return procs, logs


def _cpu_s(pid: int) -> float:
    """CPU time (user + system) a process has used so far [s], from /proc (0 if gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _cpu_all(procs) -> list[float]:
    """CPU time of clock, bridge, vehicle and this process [s]."""
    return [_cpu_s(p.pid) for p in procs] + [time.process_time()]


def _stop_procs(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def round_timing(clocks, progress) -> dict:
    """Where the wall time of a lock-step round goes (medians over the rounds) [s].

    :param clocks: ``(wall_s, t_ns)`` of every /clock sample heard (repeats included).
    :param progress: ``(wall_s, participant, t_ns)`` of every sim/progress report heard.
    """
    first_clock: dict[int, float] = {}
    for w, t in clocks:
        first_clock.setdefault(t, w)
    first_done: dict[tuple[str, int], float] = {}
    for w, name, t in progress:
        first_done.setdefault((name, t), w)
    veh, bri, clk = [], [], []
    ts = sorted(first_clock)
    for t, t_next in zip(ts, ts[1:], strict=False):
        wv = first_done.get(('vehicle_sim_node', t))
        wb = first_done.get(('can_bridge_node', t))
        if wv is None or wb is None:
            continue
        veh.append(wv - first_clock[t])
        bri.append(wb - wv)
        clk.append(first_clock[t_next] - max(wv, wb))
    if not veh:
        return {'rounds': 0}
    med = lambda xs: round(sorted(xs)[len(xs) // 2], 4)  # noqa: E731
    # samples heard per round: 1 /clock and 2 reports without repeats (the clock re-publishes
    # while it waits; each repeat makes the vehicle and the bridge report again)
    n_clock, n_rep = Counter(t for _, t in clocks), Counter(t for _, _, t in progress)
    rounds = [t for t in ts[:-1] if ('vehicle_sim_node', t) in first_done
              and ('can_bridge_node', t) in first_done]
    per_round = {'clock_samples_per_round': med([n_clock[t] for t in rounds]),
                 'reports_per_round': med([n_rep[t] for t in rounds])}
    return {'rounds': len(veh), 'clock_to_vehicle_s': med(veh),
            'vehicle_to_bridge_s': med(bri), 'bridge_to_next_clock_s': med(clk),
            'round_s': med([a + b + c for a, b, c in zip(veh, bri, clk, strict=True)]),
            'round_max_s': round(max(a + b + c for a, b, c in zip(veh, bri, clk,
                                                                    strict=True)), 3),
            **per_round}  # medians: the start-up round waits with many repeats


def ros_closed_loop(tmp: Path) -> dict:
    """The ROS nodes on vcan0 in simulated time: clock_node + can_bridge_node +
    vehicle_sim_node in lock-step, ``can/tx`` against the candump capture."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header

    from road2track_interfaces.msg import CanFrame, Plan, PlanPoint, VehicleState
    from road2track_ros import names, qos
    from road2track_ros.clock import CLOCK, SIM_PROGRESS, parse_progress, to_ns

    out: dict = {}
    plan = circle_plan(n=900, v_mps=3.0, plan_id='vcan-ros')
    dump = start_candump(tmp / 'ros_wire.log')
    procs, logs = _ros_node_procs(tmp, plan)
    rclpy.init()
    node = rclpy.create_node('vcan_ros_scenario')
    ex = SingleThreadedExecutor()   # one executor for the run: rclpy.spin_once(node) adds and
    ex.add_node(node)               # removes the node each call (CPU the guest's nodes need)
    tx, states, clocks, progress = [], [], [], []
    wall = time.monotonic
    # raw (serialized) while driving, decoded afterwards: the scenario's own CPU is the
    # guest's, which the nodes in lock-step need
    node.create_subscription(CanFrame, names.CAN_TX, tx.append, qos.STREAM, raw=True)
    node.create_subscription(VehicleState, names.VEHICLE_STATE, states.append, qos.STREAM,
                             raw=True)
    node.create_subscription(Clock, CLOCK, lambda m: clocks.append((wall(), to_ns(m.clock))),
                             qos.STATUS)
    node.create_subscription(Header, SIM_PROGRESS, lambda m: progress.append(
        (wall(), parse_progress(m.frame_id)[0], to_ns(m.stamp))), qos.STREAM)
    pub = node.create_publisher(Plan, names.PLAN, qos.LATCHED)
    msg = Plan(plan_id=plan.plan_id, sha256=plan.sha256, ts_s=plan.ts_s,
               points=[PlanPoint(**plan.point(i)) for i in range(len(plan))])
    t0 = wall()
    out['ros_start_epoch_s'] = time.time()
    try:
        while wall() < t0 + 300 and len(states) < 10:
            ex.spin_once(timeout_sec=0.1)
        out['ros_states_before_plan'] = len(states)
        out['ros_startup_wall_s'] = round(wall() - t0, 1)
        pub.publish(msg)
        t1, sim1, cpu1 = wall(), (clocks[-1][1] if clocks else 0), _cpu_all(procs)
        while wall() < t1 + 240 and (clocks[-1][1] if clocks else 0) - sim1 < ROS_DRIVE_S * 1e9:
            ex.spin_once(timeout_sec=0.1)
        out['ros_drive_wall_s'] = round(wall() - t1, 1)
        # CPU used while driving, per node: near the wall time in all, the round is CPU-bound
        out['ros_drive_cpu_s'] = dict(zip(('clock', 'bridge', 'vehicle', 'scenario'), (
            round(b - a, 2) for a, b in zip(cpu1, _cpu_all(procs), strict=True)), strict=True))
        out['ros_drive_sim_s'] = round(((clocks[-1][1] if clocks else 0) - sim1) * 1e-9, 2)
        out['ros_states'] = len(states)
        out['ros_alive'] = [p.poll() is None for p in procs]
    finally:
        t2 = wall()
        _stop_procs(procs)
        out['ros_stop_wall_s'] = round(wall() - t2, 1)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        stop_candump(*dump)
        for f in logs:
            f.close()
    out['ros_round_timing'] = round_timing(clocks, progress)
    out['ros_speed_achieved'] = round(out.get('ros_drive_sim_s', 0) /
                                      max(out.get('ros_drive_wall_s', 0), 1e-3), 3)
    states = [deserialize_message(b, VehicleState) for b in states]
    tx = [deserialize_message(b, CanFrame) for b in tx]
    last = states[-1] if states else None
    out['ros_last_pose'] = [last.x_m, last.y_m, last.speed_mps] if last else None
    out.update(_ros_on_the_circle(states))
    st = [to_ns(s.header.stamp) for s in states]
    out['ros_state_stamps_sim'] = bool(st) and abs(st[0] * 1e-9 - ROS_START_S) < 600
    out['ros_state_steps_ns'] = sorted({b - a for a, b in zip(st[10:], st[11:], strict=False)})
    out.update(_ros_wire_check(tmp, tx))
    return out


def _ros_on_the_circle(states, cx=60.0, cy=40.0, r=20.0) -> dict:
    """How the car followed the circle plan (``circle_plan`` defaults: centre, radius):
    the largest distance from the circle of any reported pose, and the arc driven [m]."""
    pts = [(s.x_m, s.y_m) for s in states if s.has_pose]
    if not pts:
        return {'ros_max_cross_track_m': None, 'ros_arc_m': None}
    x, y = pts[-1]
    arc = r * ((math.atan2(y - cy, x - cx) + math.pi / 2) % (2 * math.pi))
    return {'ros_max_cross_track_m': round(max(abs(math.hypot(px - cx, py - cy) - r)
                                               for px, py in pts), 3),
            'ros_arc_m': round(arc, 2)}


def _ros_wire_check(tmp: Path, tx) -> dict:
    """can/tx against the candump capture; the logs' tails for the test's messages."""
    out: dict = {}
    wire = [(m.arbitration_id, bytes(m.data)) for m in read_log(tmp / 'ros_wire.log')
            if m.arbitration_id in TX_IDS]
    topic = [(f.id, bytes(f.data)) for f in tx]
    out['ros_tx_topic'] = len(topic)
    out['ros_tx_wire'] = len(wire)
    start = next((i for i in range(len(wire) - 20) if wire[i:i + 20] == topic[:20]), None)
    out['ros_tx_match'] = start is not None and wire[start:start + len(topic)] == topic
    out['ros_path_frames'] = sum(1 for f, _ in topic if f == 0x210)
    for n, k in (('clock', 600), ('bridge', 1500), ('sim', 600)):
        text = (tmp / f'{n}.out').read_text()
        out[f'ros_{n}_log_tail'] = text[-k:]
        first = re.search(r'\[(\d+\.\d+)\]', text)   # the node's first log line: it is up
        out[f'ros_{n}_up_epoch_s'] = float(first.group(1)) if first else None
    return out


def main() -> int:
    tmp = Path(tempfile.mkdtemp(prefix='r2t-vcan-'))
    res = {'channel': CH, 'in_vm': os.environ.get('VCANVM') == '1'}
    t0 = time.monotonic()
    try:
        res.update(closed_loop(tmp))
        if 'error' not in res:
            res.update(replay(tmp))
        # the ROS nodes on vcan0, in simulated time (lock-step, so the guest's speed does not
        # change the drive; ROAD2TRACK_VCAN_ROS=0 leaves them out)
        if 'error' not in res and os.environ.get('ROAD2TRACK_VCAN_ROS', '1') == '1':
            t1 = time.monotonic()
            res.update(ros_closed_loop(tmp))
            res['ros_wall_s'] = round(time.monotonic() - t1, 1)
    except Exception as e:  # report, do not hide: the test prints it
        import traceback

        res['error'] = f'{type(e).__name__}: {e}\n{traceback.format_exc()}'
    res['wall_s'] = round(time.monotonic() - t0, 1)
    print('RESULT ' + json.dumps(res, default=str), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
