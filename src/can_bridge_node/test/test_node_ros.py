"""The bridge and simulated-vehicle nodes over DDS on the default (remote) bus.

One run checks the node end to end: plan verification (a wrong plan is rejected and reported),
closed loop behind ``plan/target``, topics that match the frames an independent python-can
client captures on the bus, the keypad, and an ``abort`` turning into stop-request frames.
"""

import math
import os
import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')


def spin_until(node, cond, timeout):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return cond()


def spin_for(node, seconds, every=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        if every:
            every()


def stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.stdout.read() if proc.stdout else ''


class Capture(threading.Thread):
    """An independent client of the remote bus recording every frame."""

    def __init__(self, url):
        super().__init__(daemon=True)
        from road2track_core.can.transport import BusSettings, open_bus

        self.bus = open_bus(BusSettings(interface='remote', remote_url=url))
        self.frames = []
        self.running = True

    def run(self):
        while self.running:
            m = self.bus.recv(0.1)
            if m is not None:
                self.frames.append(m)


def align(wire, topic, n=40):
    """Return where ``topic`` starts in ``wire`` (frames repeat with a 4-bit counter, so
    match a run of ``n`` frames, not one)."""
    for i in range(len(wire) - n + 1):
        if wire[i:i + n] == topic[:n]:
            return i
    raise AssertionError('the topic frames do not appear on the wire')


def plan_msg(plan):
    from road2track_interfaces.msg import Plan, PlanPoint

    m = Plan(plan_id=plan.plan_id, sha256=plan.sha256, ts_s=plan.ts_s)
    m.header.frame_id = 'track'
    m.points = [PlanPoint(**plan.point(i)) for i in range(len(plan))]
    return m


def relaxed_mapping(tmp_path):
    """The suite's mapping with 1 s timeouts: this test is about function, and the shared CI
    machine can stall a process for a few hundred ms (timeouts are tested in
    test/integration/test_bridge_closed_loop.py)."""
    import yaml

    from can_bridge_node.mapping import bundled
    from road2track_core.can.codec import data_path

    doc = yaml.safe_load(bundled('mapping_road2track.yaml').read_text())
    for m in doc['messages'].values():
        m['timeout_s'] = 1.0
    doc['dbc'] = str(data_path('road2track.dbc'))
    p = tmp_path / 'mapping.yaml'
    p.write_text(yaml.safe_dump(doc))
    return p


def test_bridge_node_end_to_end_on_the_remote_bus(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from can_bridge_node.logs import decode_frames
    from can_bridge_node.mapping import load_mapping
    from road2track_core.can.codec import suite_codec
    from road2track_core.can.transport import start_remote_server
    from road2track_core.testing import circle_plan, with_changes
    from road2track_interfaces.msg import (
        Abort,
        CanFrame,
        MiscRating,
        PlanTarget,
        SessionInfo,
        VehicleState,
    )
    from road2track_ros import names, qos
    from road2track_ros.stamps import from_stamp

    plan = circle_plan(n=900, v_mps=3.0, plan_id='ros-circle')
    wrong = with_changes(plan, v_mps=plan.v_mps * 0.5)
    srv = start_remote_server(port=0)
    exe = os.path.dirname(sys.executable)
    bridge = subprocess.Popen(
        [os.path.join(exe, 'can_bridge_node'), '--ros-args', '-p', f'bus.remote_url:={srv.url}',
         '-p', f'plan.expected_sha256:={plan.sha256}', '-p', 'publish.diagnostics_rate_hz:=4.0',
         '-p', f'mapping.file:={relaxed_mapping(tmp_path)}',
         '-p', 'supervision.bus_silence_s:=1.0', '-p', 'engage.target_timeout_s:=1.0'],
        env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim = subprocess.Popen(
        [os.path.join(exe, 'vehicle_sim_node'), '--ros-args', '-p', f'bus.remote_url:={srv.url}',
         '-p', f'sim.x0_m:={plan.x_m[0]}', '-p', f'sim.y0_m:={plan.y_m[0]}'],
        env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    cap = Capture(srv.url)
    cap.start()
    rclpy.init()
    node = rclpy.create_node('can_bridge_test')
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    got = {'state': [], 'tx': [], 'rx': [], 'diag': [], 'keypad': [], 'abort': [], 'odom': [],
           'imu': []}
    node.create_subscription(VehicleState, names.VEHICLE_STATE, got['state'].append, qos.STREAM)
    node.create_subscription(Odometry, names.VEHICLE_ODOMETRY, got['odom'].append, qos.STREAM)
    node.create_subscription(Imu, names.VEHICLE_IMU, got['imu'].append, qos.STREAM)
    node.create_subscription(CanFrame, names.CAN_TX, got['tx'].append, qos.STREAM)
    node.create_subscription(CanFrame, names.CAN_RX, got['rx'].append, qos.STREAM)
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, got['diag'].append, qos.STATUS)
    node.create_subscription(MiscRating, names.MISC_KEYPAD, got['keypad'].append, qos.EVENTS)
    node.create_subscription(Abort, names.ABORT, got['abort'].append, qos.EVENTS)
    pub_plan = node.create_publisher(type(plan_msg(plan)), names.PLAN, qos.LATCHED)
    pub_target = node.create_publisher(PlanTarget, names.PLAN_TARGET, qos.STREAM)
    pub_abort = node.create_publisher(Abort, names.ABORT, qos.EVENTS)
    # this test is the MISC logger too: the bridge drives only while one beats
    pub_heartbeat = node.create_publisher(SessionInfo, names.MISC_HEARTBEAT, qos.STATUS)
    C = suite_codec()

    def status(name):
        for arr in reversed(got['diag']):
            for s in arr.status:
                if s.name == name:
                    return s
        return None

    t_start = [None]

    def target():
        if t_start[0] is None:
            t_start[0] = time.monotonic()
        i = min(int((time.monotonic() - t_start[0]) / plan.ts_s), len(plan) - 1)
        pub_target.publish(PlanTarget(plan_id=plan.plan_id, index=i))
        pub_heartbeat.publish(SessionInfo(run_id='P01-s1-test-track-ros', state='running'))

    try:
        assert spin_until(node, lambda: len(got['state']) > 20, 40), stop(bridge) + stop(sim)
        # a plan with another hash is rejected, counted and reported
        pub_plan.publish(plan_msg(wrong))
        assert spin_until(node, lambda: (status('can_bridge: plan stream') is not None and
                                         'expected' in status('can_bridge: plan stream')
                                         .message), 15)
        vals = {kv.key: kv.value for kv in status('can_bridge: plan stream').values}
        assert vals['plans_rejected'] == '1' and vals['plan_id'] == ''
        # the expected plan, then the planner's targets: the vehicle drives
        pub_plan.publish(plan_msg(plan))
        spin_for(node, 1.0)
        last_target = [0.0]

        def targets():
            if time.monotonic() - last_target[0] >= 0.1:
                last_target[0] = time.monotonic()
                target()

        spin_for(node, 10.0, targets)
        st = got['state'][-1]
        ps = status('can_bridge: plan stream')
        why = f'{ps.message} {[(kv.key, kv.value) for kv in ps.values]}'
        assert st.has_pose and 0 < st.x_m < 175 and 0 < st.y_m < 70
        assert abs(st.speed_mps - 3.0) < 0.4, why + stop(bridge)
        d = math.hypot(st.x_m - 60.0, st.y_m - 40.0)
        assert abs(d - 20.0) < 0.8                          # on the planned circle
        ps = {kv.key: kv.value for kv in status('can_bridge: plan stream').values}
        assert ps['state'] == 'streaming' and int(ps['progress_index']) > 40
        # keypad frame from the bus -> misc/keypad
        cap.bus.send(__import__('can').Message(
            arbitration_id=0x320, data=C.encode('R2T_Keypad', {'MiscValue': 4}, counter=1),
            is_extended_id=False))
        assert spin_until(node, lambda: got['keypad'], 5)
        k = got['keypad'][0]
        assert k.value == 4 and k.source == MiscRating.SOURCE_KEYPAD
        # an abort -> stop request frames on the wire, the vehicle stops
        pub_abort.publish(Abort(source=Abort.SOURCE_MISC, reason='MISC 6'))
        spin_for(node, 4.0, targets)
        assert got['state'][-1].speed_mps < 0.1
    finally:
        out_b, out_s = stop(bridge), stop(sim)
        cap.running = False
        cap.join(2)
        from road2track_core.can.transport import close_bus

        close_bus(cap.bus)
        node.destroy_node()
        rclpy.try_shutdown()
        srv.close()
    # the bridge's own stop is not echoed for an abort, but it is on the wire
    wire = cap.frames
    cmds = [C.decode(m.arbitration_id, m.data)[1] for m in wire if m.arbitration_id == 0x200]
    assert cmds[-1]['StopRequest'] == 1 and cmds[-1]['StopReason'] == 1, out_b
    assert any(c['EngageRequest'] == 1 for c in cmds)
    assert all(a.source != Abort.SOURCE_BRIDGE for a in got['abort'])
    # can/tx carries exactly the frames on the wire (order and bytes), can/rx what was received
    tx_ids = {0x200, 0x201, 0x202, 0x210, 0x211}
    wire_tx = [(m.arbitration_id, bytes(m.data)) for m in wire if m.arbitration_id in tx_ids]
    topic_tx = [(f.id, bytes(f.data)) for f in got['tx']]
    assert len(topic_tx) > 200 and not any(f.is_rx for f in got['tx'])
    i = align(wire_tx, topic_tx)
    assert wire_tx[i:i + len(topic_tx)] == topic_tx
    wire_rx = [(m.arbitration_id, bytes(m.data)) for m in wire if m.arbitration_id >= 0x300]
    topic_rx = [(f.id, bytes(f.data)) for f in got['rx'] if f.id != 0x320]
    assert [f.id for f in got['rx']].count(0x320) == 1 and all(f.is_rx for f in got['rx'])
    # (the capture client sent the keypad frame itself, so it is not in its capture)
    j = align(wire_rx, topic_rx)
    n = min(len(topic_rx), len(wire_rx) - j)
    assert n > 1000 and wire_rx[j:j + n] == topic_rx[:n]
    # vehicle/state == the captured vehicle frames decoded offline, stamped with frame time
    veh = [m for m in wire if 0x300 <= m.arbitration_id <= 0x303]
    offline = decode_frames(veh, load_mapping('mapping_road2track.yaml')).states
    by_stamp = {round(s.stamp_s, 6): s for s in offline}
    matched = 0
    for st in got['state'][-200:]:
        o = by_stamp.get(round(from_stamp(st.header.stamp), 6))
        if o is None:
            continue
        matched += 1
        assert st.ax_mps2 == pytest.approx(o.values['ax_mps2'])
        assert st.yaw_rate_radps == pytest.approx(o.values['yaw_rate_radps'])
        assert st.x_m == pytest.approx(o.values['x_m'])
    assert matched > 150
    # the same states as nav_msgs/Odometry and sensor_msgs/Imu, stamped alike (REP 103/105/145);
    # a field the state leaves NaN (its message was stale: one CI run had such a yaw rate) is 0
    # there with the unmeasured variance (can_bridge_node.motion)
    from can_bridge_node.motion import UNMEASURED_VARIANCE

    def reported(v):
        return 0.0 if math.isnan(v) else v

    def variance(v, measured):
        return UNMEASURED_VARIANCE if math.isnan(v) else measured

    assert all(s.header.frame_id == 'track' for s in got['state'])   # the pose's frame
    stale = sum(math.isnan(s.yaw_rate_radps) for s in got['state'])
    assert stale <= 0.05 * len(got['state']), (stale, len(got['state']))
    states = {(s.header.stamp.sec, s.header.stamp.nanosec): s for s in got['state']}
    pairs = [(states[(m.header.stamp.sec, m.header.stamp.nanosec)], m) for m in got['odom']
             if (m.header.stamp.sec, m.header.stamp.nanosec) in states]
    assert len(pairs) > 0.9 * len(got['state']) > 100
    for s, m in pairs:
        assert (m.header.frame_id, m.child_frame_id) == ('track', 'base_link')
        p, q = m.pose.pose.position, m.pose.pose.orientation
        assert (p.x, p.y) == pytest.approx((s.x_m, s.y_m))
        assert math.remainder(2 * math.atan2(q.z, q.w) - s.heading_rad, 2 * math.pi) == \
            pytest.approx(0.0, abs=1e-9)
        assert m.twist.twist.linear.x == pytest.approx(reported(s.speed_mps))
        assert m.twist.twist.angular.z == pytest.approx(reported(s.yaw_rate_radps))
        assert m.twist.covariance[35] == pytest.approx(variance(s.yaw_rate_radps, 0.002 ** 2))
        assert m.pose.covariance[0] == pytest.approx(0.02 ** 2)      # noise.position_m
    imu = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in got['imu']}
    # the last 100 states up to the last imu received (it follows its state on the wire, so the
    # subscriber may stop between the two)
    for key, s in [kv for kv in states.items() if kv[0] <= max(imu)][-100:]:
        m = imu[key]
        assert m.header.frame_id == 'base_link' and m.orientation_covariance[0] == -1.0
        assert m.linear_acceleration.x == pytest.approx(reported(s.ax_mps2))
        assert m.linear_acceleration.y == pytest.approx(reported(s.ay_mps2))
        assert m.linear_acceleration.z == pytest.approx(reported(s.az_mps2) + 9.80665)
        assert m.angular_velocity.z == pytest.approx(reported(s.yaw_rate_radps))
        assert m.linear_acceleration_covariance[0] == pytest.approx(variance(s.ax_mps2,
                                                                             0.05 ** 2))
    assert 'configuration error' not in out_b + out_s


def test_bridge_node_reads_a_vw_mqb_bus_by_configuration():
    """The node with mapping_vw_mqb.yaml: frames built by cantools from opendbc's DBC."""
    import can
    import cantools
    from opendbc.car.volkswagen.mqbcan import volkswagen_mqb_meb_checksum

    from road2track_core.can.codec import resolve_dbc
    from road2track_core.can.transport import BusSettings, close_bus, open_bus, start_remote_server
    from road2track_interfaces.msg import VehicleState
    from road2track_ros import names, qos

    db = cantools.database.load_file(str(resolve_dbc('opendbc:vw_mqb.dbc')), strict=False)

    def frame(name, counter, values):
        m = db.get_message_by_name(name)
        full = {s.name: 0 for s in m.signals}
        full.update(values, COUNTER=counter)
        data = bytearray(m.encode(full, strict=True))
        data[0] = volkswagen_mqb_meb_checksum(m.frame_id, None, data)
        return can.Message(arbitration_id=m.frame_id, data=bytes(data), is_extended_id=False)

    srv = start_remote_server(port=0)
    exe = os.path.join(os.path.dirname(sys.executable), 'can_bridge_node')
    bridge = subprocess.Popen([exe, '--ros-args', '-p', f'bus.remote_url:={srv.url}',
                               '-p', 'mapping.file:=mapping_vw_mqb.yaml'],
                              env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    car = open_bus(BusSettings(interface='remote', remote_url=srv.url))
    rclpy.init()
    node = rclpy.create_node('can_bridge_mqb_test')
    got = []
    node.create_subscription(VehicleState, names.VEHICLE_STATE, got.append, qos.STREAM)
    k = [0]

    def send_cycle():
        c = k[0] % 16
        k[0] += 1
        car.send(frame('ESP_21', c, {'ESP_v_Signal': 54.0}))            # 15 m/s
        car.send(frame('LWI_01', c, {'LWI_Lenkradwinkel': 30.0, 'LWI_VZ_Lenkradwinkel': 0}))
        car.send(frame('ESP_02', c, {'ESP_Laengsbeschl': 1.25, 'ESP_Querbeschleunigung': -0.1,
                                     'ESP_Gierrate': 5.73, 'ESP_VZ_Gierrate': 1}))

    try:
        end = time.monotonic() + 30
        last = 0.0
        while time.monotonic() < end and len(got) < 20:
            if time.monotonic() - last >= 0.02:
                last = time.monotonic()
                send_cycle()
            rclpy.spin_once(node, timeout_sec=0.005)
    finally:
        out = stop(bridge)
        close_bus(car)
        node.destroy_node()
        rclpy.try_shutdown()
        srv.close()
    assert len(got) >= 20, out
    s = got[-1]
    assert s.speed_mps == pytest.approx(15.0, abs=0.01)
    assert s.ax_mps2 == pytest.approx(1.25, abs=0.02)
    assert s.ay_mps2 == pytest.approx(-0.1 * 9.80665, abs=0.1)
    assert s.yaw_rate_radps == pytest.approx(-math.radians(5.73), abs=2e-4)
    assert s.steering_angle_rad == pytest.approx(math.radians(30.0) * 0.0641, rel=1e-3)
    assert not s.has_pose and math.isnan(s.x_m) and math.isnan(s.az_mps2)
