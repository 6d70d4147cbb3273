"""The bridge core in lock-step with the simulated vehicle on a virtual bus (no ROS, no thread).

Across packages (the bridge core, ``vehicle_sim_node``'s vehicle and, for one test, the
planner), so it lives here, not in either package's tests.

Time is simulated: every 20 ms the vehicle steps and sends its 50 Hz frames, every 50 ms the
bridge ticks; frames travel through python-can virtual buses, so the loop is deterministic.
"""

import itertools

import can
import numpy as np
import pytest

from can_bridge_node.bridge import STOP_REASONS, BridgeCore, BridgeSettings, StreamSettings
from can_bridge_node.safety import SafetyLimits
from road2track_core.can.codec import suite_codec
from road2track_core.testing import circle_plan, with_changes
from vehicle_sim_node.sim import SimSettings, VehicleSim

_ids = itertools.count()
C = suite_codec()


class Loop:
    def __init__(self, plan=None, require_target=False, sim=None, **kw):
        ch = f'bridge-test-{next(_ids)}'
        self.car_bus = can.Bus(interface='virtual', channel=ch, ignore_config=True,
                               preserve_timestamps=True)
        self.core_bus = can.Bus(interface='virtual', channel=ch, ignore_config=True,
                                preserve_timestamps=True)
        # an independent reader on the same bus: what actually went over the wire
        self.tap = can.Bus(interface='virtual', channel=ch, ignore_config=True,
                           preserve_timestamps=True)
        self._wire = []
        self.plan = plan
        self.events, self.stops = [], []
        kw.setdefault('allow_unverified_plan', True)
        self.core = BridgeCore(BridgeSettings(require_planner_target=require_target, **kw),
                               on_event=lambda lvl, text: self.events.append((lvl, text)),
                               on_stop=lambda r, text: self.stops.append(r))
        self.core.sent_log = []
        self.core.attach(self.core_bus)
        if sim is None and plan is not None:
            sim = SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0]),
                              psi0_rad=float(plan.psi_rad[0]))
        self.sim = VehicleSim(sim or SimSettings())
        self.t = 0.0
        self.k = 0
        self.silent = False
        self.corrupt = None
        self.states = []
        self.core.on_state = self.states.append
        self.speeds = []
        self.xy = []

    def run(self, seconds, target=None):
        for _ in range(int(round(seconds * 50))):
            self.k += 1
            self.t = self.k * 0.02
            for m in iter(lambda: self.car_bus.recv(0.0), None):
                self.sim.on_frame(m.arbitration_id, m.data)
            self.sim.step()
            self.speeds.append(self.sim.x[2])
            self.xy.append((self.sim.x[0], self.sim.x[1]))
            if not self.silent:
                for fid, data in self.sim.frames():
                    if self.corrupt is not None:
                        data = self.corrupt(fid, data)
                    self.car_bus.send(can.Message(arbitration_id=fid, data=data,
                                                  is_extended_id=False, timestamp=self.t))
            self.core.poll(self.t)
            if target is not None:
                self.core.on_target(target(self.t), self.t)
            if self.k % 2 == 0 and self.k % 5 in (0, 2):   # ~20 Hz: at 40 ms / 60 ms steps
                self.core.tick(self.t)
        return self

    def sent(self, name):
        fid = C.message(name).frame_id
        return [C.decode(f, d)[1] for f, d in self.core.sent_log if f == fid]

    def wire(self, name):
        """Decoded frames named ``name`` that the independent reader saw on the bus."""
        self._wire.extend(iter(lambda: self.tap.recv(0.0), None))
        fid = C.message(name).frame_id
        return [C.decode(m.arbitration_id, bytes(m.data))[1] for m in self._wire
                if m.arbitration_id == fid]

    def close(self):
        self.core.close()
        self.car_bus.shutdown()
        self.tap.shutdown()


@pytest.fixture()
def loop_factory():
    loops = []

    def make(*a, **kw):
        loops.append(Loop(*a, **kw))
        return loops[-1]

    yield make
    for lp in loops:
        lp.close()


def test_closed_loop_follows_the_plan_inside_the_track(loop_factory):
    plan = circle_plan(n=400, v_mps=3.0)
    lp = loop_factory(plan)
    assert lp.core.offer_plan(plan)[0]
    lp.run(25.0)
    sim = lp.sim
    assert lp.core.state == 'streaming' and lp.core.engaged
    assert lp.core.progress > 150                      # ~20 s of plan driven
    diag = {d.name: d for d in lp.core.diagnostics()}['can_bridge: plan stream']
    assert diag.level == 0 and diag.values['progress_source'] == 'follower'
    assert sim.max_cross_track_m < 0.6
    x, y = sim.x[0], sim.x[1]
    assert 0 < x < 175 and 0 < y < 70
    v = np.array(lp.speeds[200:])                      # after the start from standstill
    assert v.min() >= 1.0 and abs(np.median(v) - 3.0) < 0.2
    # the follower got every point of the window before it needed it
    assert max(sim.path) >= lp.core.progress + 60
    # the decoded states are the simulated vehicle (within the sensor noise)
    st = lp.states[-1]
    assert st.values['x_m'] == pytest.approx(sim.x[0], abs=0.2)
    assert st.values['speed_mps'] == pytest.approx(sim.x[2], abs=0.1)
    assert st.values['ay_mps2'] == pytest.approx(9.0 / 20.0, abs=0.25)
    assert lp.core.decoder.counts['crc_errors'] == 0


def test_a_real_planner_plan_is_followed_to_its_end_inside_the_track(loop_factory):
    """90 s of the planner's urban drive (standstills included), streamed and driven."""
    from can_bridge_node.plan import plan_from_msg
    from mpc_planner_node.config import PlannerConfig
    from mpc_planner_node.planner import plan_reference
    from mpc_planner_node.reference import Reference, preprocess
    from mpc_planner_node.urban import urban_drive
    from road2track_core.testing import FakePlanMsg

    d = urban_drive(90.0, seed=2)
    ref = preprocess(Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps,
                               sources=('urban',)), 0.1)
    plan = plan_from_msg(FakePlanMsg(plan_reference(ref, PlannerConfig()).plan))
    blocks = int(np.sum(np.diff(plan.stop.astype(int)) == 1))
    assert blocks >= 1                                          # the drive has standstills
    lp = loop_factory(plan)
    assert lp.core.offer_plan(plan)[0]
    lp.run(float(plan.t_s[-1]) + 15.0)
    assert lp.core.stop_reason == 'plan_end' and lp.stops == []
    assert lp.sim.holds == blocks                               # every standstill held
    # held as long as planned: the standstill runs in the middle of the drive
    still = (np.array(lp.speeds) < 0.01).astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, still, 0])).reshape(-1, 2)
    inner = [(b - a) / 50 for a, b in edges if a > 0 and b < len(still)]
    planned = sorted(np.diff(np.flatnonzero(np.diff(np.r_[0, (plan.stop | (plan.v_mps < 0.05))
                                                            .astype(int), 0]))
                             .reshape(-1, 2)).ravel() * plan.ts_s)
    assert len(inner) == len(planned)
    assert np.allclose(sorted(inner), planned, atol=0.5)
    xy = np.array(lp.xy)
    assert xy[:, 0].min() > 0 and xy[:, 0].max() < 175
    assert xy[:, 1].min() > 0 and xy[:, 1].max() < 70
    assert lp.sim.max_cross_track_m < 1.0
    assert lp.sim.x[2] < 0.05                                   # stopped at the end
    assert lp.core.decoder.counts['crc_errors'] == 0


def test_window_streams_ahead_of_progress_with_refresh(loop_factory):
    plan = circle_plan(n=400, ts_s=0.1)
    lp = loop_factory(plan, stream=StreamSettings(lookahead_s=3.0, max_new_points_per_tick=10,
                                                  refresh_points_per_tick=2))
    lp.core.offer_plan(plan)
    lp.run(6.0)
    pos = lp.sent('R2T_PathPos')
    vel = lp.sent('R2T_PathVel')
    idx = [int(p['PointIndex']) for p in pos]
    assert idx == [int(v['PointIndex']) for v in vel]          # both halves of every point
    cmd = lp.sent('R2T_Command')[-1]
    prog, end = int(cmd['ProgressIndex']), int(cmd['WindowEndIndex'])
    assert end == prog + 30                                    # 3 s at 0.1 s
    assert max(idx) == end and min(idx[-4:]) >= prog            # nothing behind is sent
    i = idx.index(42)
    assert pos[i]['PosX'] == pytest.approx(plan.x_m[42], abs=0.003)
    assert vel[i]['Heading'] == pytest.approx(plan.psi_rad[42], abs=1e-4)
    assert len(idx) > len(set(idx))                            # refreshed points re-sent
    # every sent frame carries a running alive counter and a valid CRC (C.decode checked it)
    counters = [C.decode(f, d)[2] for f, d in lp.core.sent_log if f == 0x210]
    assert all((b - a) % 16 == 1 for a, b in zip(counters, counters[1:], strict=False))


def test_plan_with_wrong_hash_is_rejected_counted_and_reported(loop_factory):
    plan = circle_plan()
    other = with_changes(plan, v_mps=plan.v_mps * 0.9)
    lp = loop_factory(plan, allow_unverified_plan=False, expected_sha256=plan.sha256)
    ok, why = lp.core.offer_plan(other)
    assert not ok and 'expected' in why
    assert lp.core.counts['plans_rejected'] == 1 and lp.core.plan is None
    diag = {d.name: d for d in lp.core.diagnostics()}['can_bridge: plan stream']
    assert diag.level == 1 and diag.values['plans_rejected'] == '1'
    assert 'SHA-256' in diag.values['last_rejection']
    lp.run(1.0)
    assert lp.sent('R2T_PathPos') == []                       # nothing streamed
    assert lp.core.offer_plan(plan)[0]                        # the expected one is accepted
    # a message whose sha256 field lies about its points is caught too
    forged = with_changes(plan, x_m=plan.x_m + 1.0)
    object.__setattr__(forged, 'declared_sha256', plan.sha256)
    lp2 = loop_factory(plan, allow_unverified_plan=False, expected_sha256=plan.sha256)
    ok, why = lp2.core.offer_plan(forged)
    assert not ok and 'does not match its points' in why


def test_without_expected_hash_nothing_is_streamed_by_default(loop_factory):
    plan = circle_plan()
    lp = loop_factory(plan, allow_unverified_plan=False)
    ok, why = lp.core.offer_plan(plan)
    assert not ok and 'plan.expected_sha256' in why


def test_point_beyond_track_is_never_sent_and_stops_the_vehicle(loop_factory):
    plan = circle_plan(n=400)
    x = plan.x_m.copy()
    x[120] = 176.0                                            # off the 175 m track
    bad = with_changes(plan, x_m=x)
    lp = loop_factory(bad)
    ok, why = lp.core.offer_plan(bad)                         # refused up front
    assert not ok and 'X = 176.000' in why
    lp.run(2.0)
    assert lp.wire('R2T_PathPos') == [], 'a path point of the refused plan is on the wire'
    # a plan that is fine against its own limits but not the bridge's, checked frame by frame
    lp2 = loop_factory(plan, safety=SafetyLimits(max_speed_mps=2.5))
    ok, why = lp2.core.offer_plan(plan)
    assert not ok and 'speed 3.000 m/s' in why


def test_frame_check_stops_instead_of_sending(loop_factory):
    plan = circle_plan(n=400)
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(2.0)
    # the limits tighten under the running stream (e.g. a bug elsewhere): next frame refused
    object.__setattr__(lp.core.settings, 'safety', SafetyLimits(max_speed_mps=2.0))
    n_pos = len(lp.sent('R2T_PathPos'))
    n_wire = len(lp.wire('R2T_PathPos'))
    assert n_wire == n_pos > 0                                # the log is what was on the wire
    lp.run(1.0)
    assert lp.core.stop_reason == 'safety_limit' and lp.stops == ['safety_limit']
    assert len(lp.sent('R2T_PathPos')) == n_pos               # no further path frame
    assert len(lp.wire('R2T_PathPos')) == n_wire              # none on the wire either
    wire_cmds = lp.wire('R2T_Command')
    assert wire_cmds[-1]['StopRequest'] == 1 and wire_cmds[-1]['SpeedRequest'] == 0
    cmds = lp.sent('R2T_Command')
    assert cmds[-1]['StopRequest'] == 1 and cmds[-1]['SpeedRequest'] == 0
    assert all(c['SpeedRequest'] <= 2.0 + 1e-9 for c in cmds[-10:])


def test_bus_off_and_error_frames_are_counted_and_diagnosed(loop_factory):
    from can_bridge_node.decoder import CAN_ERR_BUSOFF, CAN_ERR_CRTL

    plan = circle_plan(n=600)
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(2.0)
    lp.core.diagnostics()                                       # reset the "since last" window
    for cls in (CAN_ERR_CRTL, CAN_ERR_BUSOFF):
        lp.car_bus.send(can.Message(arbitration_id=cls, is_error_frame=True, data=bytes(8),
                                    is_extended_id=False, timestamp=lp.t))
    lp.run(0.1)
    bus = {d.name: d for d in lp.core.diagnostics()}['can_bridge: bus']
    assert bus.level == 2 and 'bus-off' in bus.message
    assert bus.values['error_frames'] == '2' and bus.values['bus_off'] == '1'
    lp.run(0.5)
    assert {d.name: d for d in lp.core.diagnostics()}['can_bridge: bus'].level == 0
    assert lp.core.stop_reason == 'none'           # the controller recovered; frames flow on


def test_end_of_plan_stops_the_vehicle_without_an_abort(loop_factory):
    plan = circle_plan(n=120, v_mps=3.0)
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(20.0)
    assert lp.core.stop_reason == 'plan_end' and lp.stops == []
    assert lp.sent('R2T_Command')[-1]['StopReason'] == STOP_REASONS['plan_end']
    assert lp.sim.x[2] < 0.05
    diag = {d.name: d for d in lp.core.diagnostics()}['can_bridge: plan stream']
    assert diag.level == 0 and 'completed' in diag.message


def test_vehicle_leaving_the_track_stops_it(loop_factory):
    # a plan along the lower edge; the simulated vehicle is put 1.5 m outside the track
    plan = circle_plan(n=600, cy_m=21.0, radius_m=20.0)          # lowest point at Y = 1 m
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(3.0)
    assert lp.core.engaged
    lp.sim.x[1] = -1.5
    lp.run(0.2)
    assert lp.core.stop_reason == 'safety_limit' and 'outside the track' in lp.core.stop_text
    assert lp.sent('R2T_Command')[-1]['StopRequest'] == 1


def test_abort_latches_a_stop_request_and_the_vehicle_stops(loop_factory):
    plan = circle_plan(n=600)
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(6.0)
    assert lp.sim.x[2] > 2.5
    lp.core.on_abort('MISC 6 reached')
    lp.run(3.0)
    cmd = lp.sent('R2T_Command')[-1]
    assert cmd['StopRequest'] == 1 and cmd['EngageRequest'] == 0
    assert cmd['StopReason'] == STOP_REASONS['abort']
    assert lp.sim.x[2] < 0.05 and lp.stops == []              # an abort is not echoed
    lp.run(1.0)
    assert lp.core.stop_reason == 'abort'                     # latched until rearm
    stopped_at = lp.core.progress
    n_pos = len(lp.sent('R2T_PathPos'))
    lp.core.rearm()
    lp.run(3.0)
    cmd = lp.sent('R2T_Command')[-1]
    assert cmd['EngageRequest'] == 1 and cmd['StopRequest'] == 0
    assert int(cmd['ProgressIndex']) >= stopped_at                 # resumes, not from 0
    resent = [int(p['PointIndex']) for p in lp.sent('R2T_PathPos')[n_pos:]]
    assert min(resent) >= stopped_at and lp.sim.x[2] > 1.0


def test_planner_target_arms_and_its_loss_stops(loop_factory):
    plan = circle_plan(n=600)
    lp = loop_factory(plan, require_target=True)
    lp.core.offer_plan(plan)
    lp.run(1.0)
    assert not lp.core.engaged                                # no plan/target yet
    lp.run(4.0, target=lambda t: int(t * 10) % 600)
    assert lp.core.engaged
    lp.run(1.0)                                               # the planner went quiet
    assert lp.core.stop_reason == 'plan_lost' and lp.stops == ['plan_lost']
    assert lp.sent('R2T_Command')[-1]['StopReason'] == STOP_REASONS['plan_lost']


def test_a_stalled_bridge_keeps_its_progress_instead_of_jumping_to_the_planners_time(
        loop_factory):
    """The bridge resumes after a stall (no state for 0.6 s) with the planner's time ahead.

    The planner's target index is plan time since the start; a car behind the plan is behind
    it.  Before the fix the bridge took the target index as its progress while the state was
    stale, and kept it (progress never goes back): the command's progress and speed request
    and the streamed window ran ahead of the car for the rest of the drive.
    """
    plan = circle_plan(n=600)
    lp = loop_factory(plan, require_target=True)
    lp.core.offer_plan(plan)
    ahead = 40                                               # the car 4 s behind plan time
    lp.run(8.0, target=lambda t: min(int(t * 10) + ahead, 599))
    before = lp.core.progress
    assert lp.core.progress_source == 'follower' and before > 20
    t = lp.t + 0.6                                           # the stall: no frame read
    lp.core.on_target(int(t * 10) + ahead, t)
    lp.core.tick(t)
    assert lp.core.progress == before and lp.core.progress_source == 'held'
    assert lp.sent('R2T_Command')[-1]['ProgressIndex'] == before
    lp.k += 30                                               # the loop's clock resumes at t
    lp.run(1.0, target=lambda t: min(int(t * 10) + ahead, 599))
    assert lp.core.progress_source == 'follower'
    assert abs(lp.core.progress - lp.sim.follow_index) <= 2  # the car's, not the planner's
    assert lp.core.progress < int(lp.t * 10) + ahead - 20
    assert lp.core.engaged and lp.core.stop_reason == 'none'


def test_silent_bus_gives_diagnostic_and_stop_request(loop_factory):
    plan = circle_plan(n=600)
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(4.0)
    lp.silent = True
    lp.run(1.0)
    assert lp.core.stop_reason == 'bus_lost' and lp.stops == ['bus_lost']
    diags = {d.name: d for d in lp.core.diagnostics()}
    assert diags['can_bridge: bus'].level == 2 and 'silent' in diags['can_bridge: bus'].message
    assert diags['can_bridge: vehicle state'].level == 2
    assert any('silent' in t for _, t in lp.events)
    assert lp.sent('R2T_Command')[-1]['StopRequest'] == 1
    lp.run(3.0)
    assert lp.sim.x[2] < 0.05                                 # the vehicle heard it and stopped


@pytest.mark.parametrize('fault, counter_key', [
    (lambda fid, d: bytes([d[0] ^ 0x5A]) + d[1:], 'crc_errors'),
    (lambda fid, d: d[:6], 'dlc_errors'),
    (lambda fid, d: d[:1] + bytes([d[1] & 0xF0]) + d[2:], 'counter_errors'),  # frozen counter
])
def test_corrupted_frames_are_counted_and_persistent_corruption_stops(loop_factory, fault,
                                                                      counter_key):
    plan = circle_plan(n=600)
    lp = loop_factory(plan)
    lp.core.offer_plan(plan)
    lp.run(4.0)
    n_states = len(lp.states)
    if counter_key == 'counter_errors':
        # a frozen counter must keep a valid CRC: recompute it like a faulty ECU would
        from road2track_core.can.crc import frame_crc

        def fault(fid, d, _f=fault):  # noqa: F811
            d = bytearray(_f(fid, d))
            d[0] = frame_crc(d, 0, d[1] & 0x0F, [fid & 0xFF])
            return bytes(d)
    # one corrupted trigger frame: counted, reported, no stop
    lp.corrupt = lambda fid, d: fault(fid, d) if fid == 0x300 and lp.k == 201 else d
    lp.run(0.2)
    assert lp.core.decoder.counts[counter_key] >= 1
    assert lp.core.stop_reason == 'none'
    diag = {d.name: d for d in lp.core.diagnostics()}['can_bridge: vehicle state']
    assert diag.level == 1 and counter_key in diag.message
    # every frame corrupted: no state comes through, the vehicle state times out -> stop
    lp.corrupt = fault
    before = len(lp.states)
    lp.run(1.0)
    assert len(lp.states) - before <= 1                       # malformed frames give no state
    assert lp.core.stop_reason == 'bus_lost' and lp.stops == ['bus_lost']
    assert 'VEH_Accel' in lp.core.stop_text
    assert n_states > 150


def test_latency_and_the_bridges_own_share_are_in_the_diagnostics(loop_factory):
    lp = loop_factory()
    vals = {d.name: d for d in lp.core.diagnostics()}['can_bridge: vehicle state'].values
    assert vals['latency_p99_ms'] == vals['processing_p99_ms'] == ''    # no state yet
    lp.run(1.0)
    vals = {d.name: d for d in lp.core.diagnostics()}['can_bridge: vehicle state'].values
    n_states = len(lp.states)
    assert n_states >= 45
    p50, p99 = float(vals['processing_p50_ms']), float(vals['processing_p99_ms'])
    # decoding and handing on one frame: well under a millisecond, and never negative
    assert 0 < p50 <= p99 < 50
    assert vals['latency_p50_ms'] != ''
